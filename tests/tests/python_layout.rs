//! The Python package's ctypes structures (`python/servod/wire.py`) have the
//! layout of the compiled Rust payloads: sizes, alignments, offsets, type
//! names, constants, codes and QoS, checked by the test interpreter against
//! `contract::layout` (not against a committed copy).

use std::process::Command;

#[test]
fn python_ctypes_structures_have_the_rust_layout_field_by_field() {
    let l = contract::layout::layout();
    let path = std::env::temp_dir().join(format!("servod-layout-{}.json", std::process::id()));
    std::fs::write(&path, serde_json::to_string(&l).expect("layout JSON")).expect("write layout");
    let root = tests::python::workspace_root();
    let out = Command::new(tests::python::venv())
        .arg(root.join("python/tests/layout_check.py"))
        .arg(&path)
        .output()
        .expect("run layout_check.py");
    let _ = std::fs::remove_file(&path);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "Python layout differs from Rust's:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let n_fields: usize = l.payloads.iter().map(|p| p.fields.len()).sum();
    assert!(
        stdout.contains(&format!("{} structs, {n_fields} fields", l.payloads.len())),
        "every struct and field was compared: {stdout}"
    );
}
