//! The plant contract derived from `shm_types`: a process in any language
//! speaks to servod only through these payloads and services, so their
//! description is generated from the compiled Rust types, never copied.
//!
//! - [`layout`]: sizes, alignments, field offsets, iceoryx2 type names,
//!   constants, codes, services (`include/servod/plant_layout.json`);
//! - [`header`]: the C header (`include/servod/plant.h`, cbindgen);
//! - [`python`]: the ctypes module (`python/servod/wire.py`);
//! - [`tables`]: the Markdown tables (`docs/plant-layout.md`).
//!
//! `contract-gen write` regenerates them all; the crate's tests fail when a
//! committed file differs from what the current `shm_types` generates.

pub mod header;
pub mod layout;
pub mod python;
pub mod tables;

use std::path::{Path, PathBuf};

/// Path of the layout JSON in the repository.
pub const LAYOUT_PATH: &str = "include/servod/plant_layout.json";

/// The workspace root (parent of this crate).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the contract crate lives in the workspace")
        .to_path_buf()
}

/// Every generated file: (path relative to the workspace root, contents).
pub fn generated_files(root: &Path) -> Result<Vec<(&'static str, String)>, String> {
    let l = layout::layout();
    let json = serde_json::to_string_pretty(&l).map_err(|e| e.to_string())? + "\n";
    let header = header::generate(&root.join("shm_types"), &l).map_err(|e| e.to_string())?;
    Ok(vec![
        (LAYOUT_PATH, json),
        (header::HEADER_PATH, header),
        (python::PYTHON_PATH, python::generate(&l)?),
        (tables::TABLES_PATH, tables::generate(&l)),
    ])
}
