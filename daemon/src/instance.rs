//! One daemon per namespace: an advisory `flock` on a per-namespace file.
//! The kernel releases it when the process dies, even by SIGKILL, so a
//! restarted daemon never finds a stale lock.

use std::fs::File;
use std::os::fd::AsRawFd;
use std::path::PathBuf;

/// Held for the daemon's lifetime.
pub struct InstanceLock {
    _file: File,
    pub path: PathBuf,
}

/// Where the lock files live: $XDG_RUNTIME_DIR, else /tmp.
fn lock_dir() -> PathBuf {
    std::env::var_os("XDG_RUNTIME_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp"))
}

impl InstanceLock {
    /// Takes the namespace's lock, or explains who holds it.
    pub fn acquire(namespace: &str) -> anyhow::Result<Self> {
        let path = lock_dir().join(format!("servod-{namespace}.lock"));
        let file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .read(true)
            .write(true)
            .open(&path)
            .map_err(|e| anyhow::anyhow!("cannot open lock file {}: {e}", path.display()))?;
        // SAFETY: a valid open descriptor.
        let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
        if rc != 0 {
            let holder = std::fs::read_to_string(&path).unwrap_or_default();
            anyhow::bail!(
                "another servod already runs on namespace {namespace:?} (pid {}); \
                 stop it or start this one with another --namespace",
                holder.trim()
            );
        }
        let _ = file.set_len(0);
        let _ = std::fs::write(&path, std::process::id().to_string());
        Ok(Self { _file: file, path })
    }
}
