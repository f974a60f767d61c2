//! The contract's fault table (docs/plant-interface.md §6) is the code's:
//! one row per bit of `shm_types::fault::NAMES`, in bit order, with its
//! bit value, and no row for a fault the code does not have.

use shm_types::fault;

/// The rows between the `fault-table` markers: (bit text, name).
fn rows(doc: &str) -> Vec<(String, String)> {
    let start = doc
        .find("<!-- fault-table")
        .expect("docs/plant-interface.md has a fault-table marker");
    let end = doc
        .find("<!-- /fault-table -->")
        .expect("and its end marker");
    doc[start..end]
        .lines()
        .filter(|l| l.starts_with("| 0x"))
        .map(|l| {
            let cells: Vec<&str> = l.split('|').map(str::trim).collect();
            (cells[1].to_string(), cells[2].trim_matches('`').to_string())
        })
        .collect()
}

#[test]
fn the_fault_table_of_the_contract_lists_every_fault_bit_once() {
    let path = contract::workspace_root().join("docs/plant-interface.md");
    let doc = std::fs::read_to_string(&path).expect("read docs/plant-interface.md");
    let table = rows(&doc);
    let code: Vec<(String, String)> = fault::NAMES
        .iter()
        .map(|(bit, name)| (format!("0x{bit:x}"), name.to_string()))
        .collect();
    assert_eq!(
        table, code,
        "docs/plant-interface.md §6 must list every shm_types::fault bit once, in bit order, \
         with its value (add the row of a new fault)"
    );
}

#[test]
fn every_fault_name_the_prose_mentions_is_a_real_fault() {
    let path = contract::workspace_root().join("docs/plant-interface.md");
    let doc = std::fs::read_to_string(&path).expect("read docs/plant-interface.md");
    let names: Vec<&str> = fault::NAMES.iter().map(|(_, n)| *n).collect();
    // Backticked words shaped like fault names (kebab-case with a known
    // fault's last part) must be faults: a renamed fault leaves no stale text.
    for word in doc.split('`').skip(1).step_by(2) {
        let kebab = word.contains('-')
            && word.chars().all(|c| c.is_ascii_lowercase() || c == '-')
            && [
                "-stale",
                "-input",
                "-ready",
                "-watchdog",
                "-command",
                "-future",
                "-plant",
            ]
            .iter()
            .any(|s| word.ends_with(s));
        if kebab {
            assert!(
                names.contains(&word),
                "`{word}` in the contract is not a fault name"
            );
        }
    }
}
