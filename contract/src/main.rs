//! `contract-gen`: writes or checks the files generated from `shm_types`.
//!
//! - `contract-gen write`: regenerate every file;
//! - `contract-gen check`: exit 1 listing the stale files;
//! - `contract-gen layout`: print the layout JSON.

use anyhow::{anyhow, bail, Context, Result};

fn main() -> Result<()> {
    let root = contract::workspace_root();
    let files = contract::generated_files(&root).map_err(|e| anyhow!(e))?;
    match std::env::args().nth(1).as_deref() {
        Some("write") => {
            for (rel, text) in &files {
                let path = root.join(rel);
                if let Some(dir) = path.parent() {
                    std::fs::create_dir_all(dir).with_context(|| dir.display().to_string())?;
                }
                std::fs::write(&path, text).with_context(|| path.display().to_string())?;
                println!("wrote {rel}");
            }
        }
        Some("check") => {
            let stale: Vec<&str> = files
                .iter()
                .filter(|(rel, text)| {
                    std::fs::read_to_string(root.join(rel)).ok().as_ref() != Some(text)
                })
                .map(|(rel, _)| *rel)
                .collect();
            if !stale.is_empty() {
                bail!("stale: {} (run `contract-gen write`)", stale.join(", "));
            }
            println!("{} generated files are current", files.len());
        }
        Some("layout") => print!("{}", files[0].1),
        _ => bail!("usage: contract-gen write | check | layout"),
    }
    Ok(())
}
