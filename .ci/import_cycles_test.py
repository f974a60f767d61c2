#!/usr/bin/env python3
"""Self-test of import_cycles.py: a crate with a circle is reported (exit 1),
the same crate with the shared type moved down is not (exit 0)."""

import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))


def write(root, files):
    for path, text in files.items():
        full = os.path.join(root, path)
        os.makedirs(os.path.dirname(full), exist_ok=True)
        with open(full, "w", encoding="utf-8") as f:
            f.write(text)


def check(files):
    with tempfile.TemporaryDirectory() as root:
        write(root, files)
        run = subprocess.run([sys.executable, os.path.join(HERE, "import_cycles.py"), root],
                             capture_output=True, text=True)
        return run.returncode, run.stdout


CIRCLE = {
    "c/Cargo.toml": "[package]\nname = \"c\"\n",
    "c/src/lib.rs": "pub mod a;\npub mod b;\npub mod rt;\n",
    "c/src/a.rs": "use crate::b::B;\npub struct A;\n// use crate::b::Nothing (a comment)\n",
    "c/src/b.rs": "pub struct B;\nfn f() { let s = \"crate::a::A\"; crate::a::A; }\n",
    "c/src/rt/mod.rs": "mod locked;\npub use locked::run;\npub struct Config;\n",
    "c/src/rt/locked.rs": "use super::Config;\npub fn run() {}\n",
}

if __name__ == "__main__":
    code, out = check(CIRCLE)
    assert code == 1 and "c/src/a.rs, c/src/b.rs" in out, out
    assert "rt/" not in out, "a re-export is not a dependency: " + out
    fixed = dict(CIRCLE)
    fixed["c/src/b.rs"] = "pub struct B;\nfn f() { let s = \"crate::a::A\"; }\n"
    fixed["c/src/rt/mod.rs"] = "mod locked;\npub struct Config;\nfn g() { locked::run(); }\n"
    code, out = check(fixed)
    assert code == 1 and "rt/locked.rs, c/src/rt/mod.rs" in out, "a call into a child is: " + out
    fixed["c/src/rt/locked.rs"] = "pub fn run() {}\n"
    code, out = check(fixed)
    assert code == 0, out
    print("import_cycles.py: circles found, strings, comments and re-exports ignored")
