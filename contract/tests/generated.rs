//! The generated files of the contract are current, and the C header, used
//! on its own by a C compiler, gives every payload the layout Rust gives it.

use contract::layout::{layout, Layout};
use std::fmt::Write;
use std::path::PathBuf;
use std::process::Command;

#[test]
fn every_committed_generated_file_matches_what_shm_types_generates_now() {
    let root = contract::workspace_root();
    let files = contract::generated_files(&root).expect("generate");
    for (rel, text) in files {
        let committed = std::fs::read_to_string(root.join(rel)).unwrap_or_default();
        assert!(
            committed == text,
            "{rel} is stale: run `cargo run -p contract --bin contract-gen -- write` and commit it"
        );
    }
}

/// A C program printing, for every struct of the layout, its size and
/// alignment, and for every field its offset and size; and every constant.
fn c_probe(l: &Layout) -> String {
    let mut c = String::from(
        "#include \"servod/plant.h\"\n#include <stdio.h>\n#include <stddef.h>\n\nint main(void) {\n",
    );
    for p in &l.payloads {
        let t = format!("servod_{}", p.c_name);
        let _ = writeln!(
            c,
            "  printf(\"%s %zu %zu\\n\", \"{}\", sizeof({t}), _Alignof({t}));",
            p.c_name
        );
        for f in &p.fields {
            let _ = writeln!(
                c,
                "  printf(\"%s.%s %zu %zu\\n\", \"{}\", \"{}\", offsetof({t}, {}), sizeof((({t} *)0)->{}));",
                p.c_name, f.name, f.name, f.name
            );
        }
    }
    for k in &l.constants {
        let _ = writeln!(
            c,
            "  printf(\"%s %llu\\n\", \"{0}\", (unsigned long long)SERVOD_{0});",
            k.name
        );
    }
    c.push_str("  return 0;\n}\n");
    c
}

/// What the probe must print, from the Rust layout.
fn expected(l: &Layout) -> String {
    let mut s = String::new();
    for p in &l.payloads {
        let _ = writeln!(s, "{} {} {}", p.c_name, p.size, p.align);
        for f in &p.fields {
            let _ = writeln!(s, "{}.{} {} {}", p.c_name, f.name, f.offset, f.size);
        }
    }
    for k in &l.constants {
        let _ = writeln!(s, "{} {}", k.name, k.value);
    }
    s
}

fn scratch_dir() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servod-c-probe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

#[test]
fn the_c_header_compiles_alone_and_gives_every_field_the_rust_offset() {
    let root = contract::workspace_root();
    let l = layout();
    let dir = scratch_dir();
    let src = dir.join("probe.c");
    let exe = dir.join("probe");
    std::fs::write(&src, c_probe(&l)).expect("write probe");
    let cc = Command::new("cc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
        .arg(root.join("include"))
        .arg(&src)
        .arg("-o")
        .arg(&exe)
        .output()
        .expect("a C compiler (cc) on PATH");
    assert!(
        cc.status.success(),
        "the header does not compile (C11):\n{}",
        String::from_utf8_lossy(&cc.stderr)
    );
    let out = Command::new(&exe).output().expect("run the probe");
    let got = String::from_utf8_lossy(&out.stdout);
    let want = expected(&l);
    for (g, w) in got.lines().zip(want.lines()) {
        assert_eq!(g, w, "C layout (left) differs from Rust's (right)");
    }
    assert_eq!(
        got.lines().count(),
        want.lines().count(),
        "the probe printed every struct, field and constant"
    );
    for (compiler, std, lang) in [("cc", "-std=c99", "c"), ("c++", "-std=c++17", "c++")] {
        let alone = Command::new(compiler)
            .args([
                std,
                "-Wall",
                "-Wextra",
                "-Werror",
                "-pedantic",
                "-fsyntax-only",
                "-x",
                lang,
            ])
            .arg(root.join(contract::header::HEADER_PATH))
            .output()
            .unwrap_or_else(|e| panic!("{compiler}: {e}"));
        assert!(
            alone.status.success(),
            "the header alone does not compile with {compiler} {std}:\n{}",
            String::from_utf8_lossy(&alone.stderr)
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_header_includes_nothing_but_stdint() {
    let root = contract::workspace_root();
    let header =
        std::fs::read_to_string(root.join(contract::header::HEADER_PATH)).unwrap_or_default();
    let includes: Vec<&str> = header
        .lines()
        .filter(|l| l.starts_with("#include"))
        .collect();
    assert_eq!(
        includes,
        ["#include <stdint.h>"],
        "the header stands alone on stdint.h"
    );
}
