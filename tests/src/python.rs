//! The Python interpreter of the tests that check servod against Python
//! tools nobody here wrote (the `mcap` package…): a virtual environment
//! `target/py-venv` created once from the pinned `requirements-test.txt`
//! at the repository root, under a file lock so parallel tests share it.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ sits in the repository root")
        .to_path_buf()
}

fn run(cmd: &mut Command, what: &str) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The python of `target/py-venv`, created (and filled from
/// `requirements-test.txt`) on first use.
pub fn venv() -> PathBuf {
    let root = repo_root();
    let target = root.join("target");
    std::fs::create_dir_all(&target).expect("target dir");
    let venv = target.join("py-venv");
    let python = venv.join("bin").join("python");
    let requirements = root.join("requirements-test.txt");
    let stamp = venv.join("requirements-test.txt");
    let lock = std::fs::File::create(target.join("py-venv.lock")).expect("lock file");
    use std::os::fd::AsRawFd;
    // SAFETY: flock on a file we hold open; released when `lock` is dropped.
    let locked = unsafe { libc::flock(lock.as_raw_fd(), libc::LOCK_EX) };
    assert_eq!(locked, 0, "cannot lock target/py-venv.lock");
    let wanted = std::fs::read(&requirements).expect("requirements-test.txt at the repo root");
    if std::fs::read(&stamp).ok().as_deref() != Some(&wanted[..]) || !python.exists() {
        run(
            Command::new("python3")
                .args(["-m", "venv", "--clear"])
                .arg(&venv),
            "python3 -m venv",
        );
        run(
            Command::new(&python)
                .args([
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    "-r",
                ])
                .arg(&requirements),
            "pip install -r requirements-test.txt",
        );
        std::fs::write(&stamp, &wanted).expect("venv stamp");
    }
    drop(lock);
    python
}
