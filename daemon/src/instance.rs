//! One daemon per namespace: an advisory `flock` on a per-namespace file.
//! The kernel releases it when the process dies, even by SIGKILL, so a
//! restarted daemon never finds a stale lock.
//!
//! The lock lives in a directory no other user can write
//! ([`lock_dir`]): `$XDG_RUNTIME_DIR` when it is ours and private, else
//! `/tmp/servod-<uid>`, created 0700 and checked (a real directory, owned by
//! us, writable by nobody else). The file is opened without following links
//! and only a regular file owned by us with a single link is used (and only
//! then emptied and given our pid); anything else found at its path (a
//! planted symlink, another user's file) is removed, never written through.
//! The file is removed on exit; a daemon that takes the lock checks that the
//! path still names the file it locked, so removal cannot race a starting
//! daemon into holding a lock nobody else can see.

use std::fs::File;
use std::io::Write;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

/// Held for the daemon's lifetime; removes its file when dropped.
pub struct InstanceLock {
    file: File,
    pub path: PathBuf,
}

/// Why the lock could not be taken.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error(
        "another servod already runs on namespace {namespace:?} (pid {pid}); \
         stop it or start this one with another --namespace"
    )]
    Held { namespace: String, pid: String },
    #[error("lock directory {dir}: {why}")]
    Directory { dir: PathBuf, why: String },
    #[error("lock file {path}: {error}")]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// Why `dir` is not a private directory of ours (`None`: it is).
fn not_private(dir: &Path) -> Option<String> {
    let m = match std::fs::symlink_metadata(dir) {
        Ok(m) => m,
        Err(e) => return Some(e.to_string()),
    };
    if !m.file_type().is_dir() {
        return Some("is not a directory (or is a symlink)".into());
    }
    if m.uid() != euid() {
        return Some(format!(
            "is owned by uid {}, not by us ({})",
            m.uid(),
            euid()
        ));
    }
    if m.mode() & 0o022 != 0 {
        return Some(format!(
            "is writable by other users (mode {:o})",
            m.mode() & 0o777
        ));
    }
    None
}

/// Where the lock files live: `$XDG_RUNTIME_DIR` if it is a private
/// directory of ours, else `/tmp/servod-<uid>` (created 0700).
pub fn lock_dir() -> Result<PathBuf, LockError> {
    if let Some(xdg) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from) {
        if not_private(&xdg).is_none() {
            return Ok(xdg);
        }
    }
    private_dir(&std::env::temp_dir().join(format!("servod-{}", euid())))
}

/// `dir`, created 0700 if absent, once checked private.
fn private_dir(dir: &Path) -> Result<PathBuf, LockError> {
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => {
            return Err(LockError::Directory {
                dir: dir.into(),
                why: e.to_string(),
            })
        }
    }
    match not_private(dir) {
        None => Ok(dir.into()),
        Some(why) => Err(LockError::Directory {
            dir: dir.into(),
            why: format!("{why}; remove it or set XDG_RUNTIME_DIR to a private directory"),
        }),
    }
}

impl InstanceLock {
    /// Takes the namespace's lock, or explains who holds it.
    pub fn acquire(namespace: &str) -> Result<Self, LockError> {
        Self::acquire_in(&lock_dir()?, namespace)
    }

    /// [`acquire`](Self::acquire) in `dir` (tests use their own).
    pub fn acquire_in(dir: &Path, namespace: &str) -> Result<Self, LockError> {
        let path = dir.join(format!("servod-{namespace}.lock"));
        let io = |error| LockError::Io {
            path: path.clone(),
            error,
        };
        // A few rounds: each removes one thing that is not our lock, or
        // loses a race with a daemon that removed the file on exit.
        for _ in 0..8 {
            let file = match open_no_follow(&path) {
                Ok(f) => f,
                Err(e) if e.raw_os_error() == Some(libc::ELOOP) => {
                    remove_foreign(&path).map_err(io)?;
                    continue;
                }
                Err(e) => return Err(io(e)),
            };
            let meta = file.metadata().map_err(io)?;
            if !meta.file_type().is_file() || meta.uid() != euid() || meta.nlink() != 1 {
                remove_foreign(&path).map_err(io)?;
                continue;
            }
            // SAFETY: a valid open descriptor.
            let rc = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) };
            if rc != 0 {
                let pid = std::fs::read_to_string(&path).unwrap_or_default();
                return Err(LockError::Held {
                    namespace: namespace.into(),
                    pid: pid.trim().to_string(),
                });
            }
            // The holder before us may have removed the file on exit after
            // we opened it: then our lock is on an unlinked file.
            let same = std::fs::symlink_metadata(&path)
                .is_ok_and(|m| m.ino() == meta.ino() && m.dev() == meta.dev());
            if !same {
                continue;
            }
            let mut file = file;
            file.set_len(0).map_err(io)?;
            write!(file, "{}", std::process::id()).map_err(io)?;
            return Ok(Self { file, path });
        }
        Err(io(std::io::Error::other(
            "something keeps replacing the lock file",
        )))
    }
}

fn open_no_follow(path: &Path) -> std::io::Result<File> {
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
}

/// Removes what is at `path` (a link or a file that is not our lock; the
/// directory is ours, so we may), never following it.
fn remove_foreign(path: &Path) -> std::io::Result<()> {
    tracing::warn!(path = %path.display(), "removing a lock file that is not ours");
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

impl Drop for InstanceLock {
    fn drop(&mut self) {
        // Only our own file: the path may have been replaced meanwhile.
        let ours = match (self.file.metadata(), std::fs::symlink_metadata(&self.path)) {
            (Ok(a), Ok(b)) => a.ino() == b.ino() && a.dev() == b.dev(),
            _ => false,
        };
        if ours {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn dir() -> tempfile::TempDir {
        tempfile::Builder::new()
            .prefix("servod-lock-test")
            .tempdir()
            .expect("temp dir")
    }

    #[test]
    fn a_symlink_planted_at_the_lock_path_is_never_written_through() {
        let d = dir();
        let victim = d.path().join("victim");
        std::fs::write(&victim, "precious").expect("victim");
        std::os::unix::fs::symlink(&victim, d.path().join("servod-ns.lock")).expect("symlink");
        let lock = InstanceLock::acquire_in(d.path(), "ns").expect("servod still starts");
        assert_eq!(
            std::fs::read_to_string(&victim).expect("victim"),
            "precious",
            "the link's target is untouched"
        );
        let m = std::fs::symlink_metadata(&lock.path).expect("lock");
        assert!(m.file_type().is_file(), "the lock is a plain file now");
    }

    #[test]
    fn a_second_lock_on_the_namespace_is_refused_and_the_file_goes_on_exit() {
        let d = dir();
        let lock = InstanceLock::acquire_in(d.path(), "ns").expect("first");
        let pid = std::fs::read_to_string(&lock.path).expect("pid");
        assert_eq!(
            pid,
            std::process::id().to_string(),
            "the file holds our pid"
        );
        match InstanceLock::acquire_in(d.path(), "ns") {
            Err(LockError::Held { pid: p, .. }) => assert_eq!(p, pid, "names the holder"),
            other => panic!("a second daemon must be refused: {:?}", other.err()),
        }
        let path = lock.path.clone();
        drop(lock);
        assert!(!path.exists(), "the lock file is removed on exit");
        InstanceLock::acquire_in(d.path(), "ns").expect("free again");
    }

    #[test]
    fn a_hard_link_or_another_users_file_at_the_lock_path_does_not_stop_servod() {
        let d = dir();
        let other = d.path().join("other");
        std::fs::write(&other, "not a lock").expect("other");
        std::fs::hard_link(&other, d.path().join("servod-ns.lock")).expect("link");
        let lock = InstanceLock::acquire_in(d.path(), "ns").expect("servod starts");
        assert_eq!(
            std::fs::read_to_string(&other).expect("other"),
            "not a lock",
            "a hard-linked file is not truncated"
        );
        drop(lock);
        if euid() == 0 {
            let planted = d.path().join("servod-ns.lock");
            std::fs::write(&planted, "1").expect("planted");
            std::os::unix::fs::chown(&planted, Some(65534), Some(65534)).expect("chown");
            InstanceLock::acquire_in(d.path(), "ns").expect("another user's file is replaced");
        }
    }

    #[test]
    fn the_fallback_lock_directory_is_private_and_a_foreign_one_is_a_clear_error() {
        let d = dir();
        let mine = private_dir(&d.path().join("mine")).expect("created");
        let mode = std::fs::metadata(&mine).expect("mode").permissions().mode();
        assert_eq!(mode & 0o777, 0o700, "created 0700");
        let open = d.path().join("open");
        std::fs::create_dir(&open).expect("dir");
        std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        let e = private_dir(&open).expect_err("a world-writable directory is refused");
        assert!(e.to_string().contains("writable by other users"), "{e}");
    }
}
