//! The iceoryx2 node every servod process creates, and the service's own
//! iceoryx2 root.
//!
//! By default iceoryx2 keeps its node and service files under
//! `/tmp/iceoryx2/` and names its shared memory `/dev/shm/iox2_*`, shared by
//! every user of the machine; its node counter `iox2_*.global_mgmt` is
//! world-writable on purpose, so another user who overwrites or truncates
//! it makes every new servod, viper-sim and servoctl fail or wait at start.
//!
//! With `SERVOD_IOX2_ROOT=DIR` (the packaged service sets it; every binary
//! reads it) the three processes use a root of their own instead:
//!
//! - iceoryx2's root path is `DIR` (its node and service files live there),
//!   which must be a directory no other user can write;
//! - the shared-memory prefix is `iox2_<secret>_`, the secret read from
//!   `DIR/shm-prefix` (created at first use from 8 random bytes, 0640): a
//!   user who cannot read `DIR` cannot name the segments before they exist;
//! - once the node exists, its node counter under that prefix is made
//!   0600: other users can no longer write it. A counter of that prefix
//!   owned by another user, or of the wrong size, is refused with a clear
//!   error instead of a wait.
//!
//! What remains for a by-hand run without the variable is iceoryx2's shared
//! default: see `packaging/README.md`.

use iceoryx2::prelude::{
    ipc, Config, FileName, Node, NodeBuilder, NodeName, Path as IoxPath, SemanticString,
    SignalHandlingMode,
};
use std::io::{Read, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// The variable naming the service's own iceoryx2 root.
pub const IOX2_ROOT_ENV: &str = "SERVOD_IOX2_ROOT";

/// Size of iceoryx2 0.10's node counter segment, bytes (a valid one is
/// never shorter: a truncated one makes node creation wait).
pub const GLOBAL_MGMT_MIN_BYTES: u64 = 8;

/// Why the node or the root cannot be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Iox2Error(pub String);

impl core::fmt::Display for Iox2Error {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Iox2Error {}

fn err(msg: impl Into<String>) -> Iox2Error {
    Iox2Error(msg.into())
}

fn euid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// The node of this process: iceoryx2's own signal handling off (the
/// binaries handle SIGINT/SIGTERM), under `SERVOD_IOX2_ROOT` when set.
pub fn create_node() -> Result<Node<ipc::Service>, Iox2Error> {
    create_named_node(None)
}

/// [`create_node`] with a node name (shown by iceoryx2's node listing).
pub fn create_named_node(name: Option<&NodeName>) -> Result<Node<ipc::Service>, Iox2Error> {
    let root = std::env::var_os(IOX2_ROOT_ENV)
        .filter(|d| !d.is_empty())
        .map(PathBuf::from);
    let mut builder = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled);
    if let Some(n) = name {
        builder = builder.name(n);
    }
    let prefix = match &root {
        Some(dir) => {
            let (config, prefix) = private_config(dir)?;
            check_global_mgmt(&prefix)?;
            builder = builder.config(&config);
            Some(prefix)
        }
        None => None,
    };
    let node = builder
        .create::<ipc::Service>()
        .map_err(|e| err(format!("cannot create the iceoryx2 node: {e:?}")))?;
    if let Some(prefix) = prefix {
        tighten_global_mgmt(&prefix)?;
    }
    Ok(node)
}

/// iceoryx2's configuration for the root `dir`, and its shm prefix.
pub fn private_config(dir: &Path) -> Result<(Config, String), Iox2Error> {
    let key = IOX2_ROOT_ENV;
    if !dir.is_absolute() {
        return Err(err(format!(
            "{key}={}: must be an absolute path",
            dir.display()
        )));
    }
    let m =
        std::fs::symlink_metadata(dir).map_err(|e| err(format!("{key}={}: {e}", dir.display())))?;
    if !m.file_type().is_dir() {
        return Err(err(format!(
            "{key}={}: not a directory (or a symlink)",
            dir.display()
        )));
    }
    if m.mode() & 0o002 != 0 || (m.uid() != euid() && m.uid() != 0) {
        return Err(err(format!(
            "{key}={}: other users can write it (owner uid {}, mode {:o}); \
             use a directory of the service user, mode 0750 or stricter",
            dir.display(),
            m.uid(),
            m.mode() & 0o777
        )));
    }
    let prefix = prefix_of(dir)?;
    let mut config = Config::global_config().clone();
    let mut root = dir
        .to_str()
        .ok_or_else(|| err(format!("{key}: not UTF-8")))?
        .to_string();
    if !root.ends_with('/') {
        root.push('/');
    }
    let path = IoxPath::new(root.as_bytes())
        .map_err(|e| err(format!("{key}={root}: not a path iceoryx2 accepts ({e:?})")))?;
    config.global.set_root_path(&path);
    config.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(|e| err(format!("{key}: shm prefix {prefix:?}: {e:?}")))?;
    Ok((config, prefix))
}

/// `iox2_<secret>_`, the secret from `dir/shm-prefix` (created if absent).
fn prefix_of(dir: &Path) -> Result<String, Iox2Error> {
    let path = dir.join("shm-prefix");
    let text = match read_no_follow(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => create_secret(&path)?,
        Err(e) => return Err(err(format!("{}: {e}", path.display()))),
    };
    let secret = text.trim();
    let ok = (8..=32).contains(&secret.len()) && secret.chars().all(|c| c.is_ascii_hexdigit());
    if !ok {
        return Err(err(format!(
            "{}: expected 8 to 32 hex digits; remove the file to get a new one",
            path.display()
        )));
    }
    Ok(format!("iox2_{secret}_"))
}

fn read_no_follow(path: &Path) -> std::io::Result<String> {
    let mut s = String::new();
    std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path)?
        .read_to_string(&mut s)?;
    Ok(s)
}

/// Writes 8 random bytes as hex to a new file (another process creating it
/// at the same time wins, and its secret is read).
fn create_secret(path: &Path) -> Result<String, Iox2Error> {
    let mut bytes = [0u8; 8];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| f.read_exact(&mut bytes))
        .map_err(|e| err(format!("/dev/urandom: {e}")))?;
    let secret: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    let created = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o640)
        .custom_flags(libc::O_NOFOLLOW)
        .open(path);
    match created {
        Ok(mut f) => {
            f.write_all(secret.as_bytes())
                .map_err(|e| err(format!("{}: {e}", path.display())))?;
            Ok(secret)
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            read_no_follow(path).map_err(|e| err(format!("{}: {e}", path.display())))
        }
        Err(e) => Err(err(format!("{}: {e}", path.display()))),
    }
}

/// The node counters of `prefix` in /dev/shm.
fn global_mgmt_files(prefix: &str) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir("/dev/shm") else {
        return Vec::new();
    };
    entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with(prefix) && n.ends_with(".global_mgmt"))
        })
        .collect()
}

/// Refuses a node counter of our prefix that another user owns or that was
/// truncated: node creation would fail later or wait.
fn check_global_mgmt(prefix: &str) -> Result<(), Iox2Error> {
    for f in global_mgmt_files(prefix) {
        let Ok(m) = std::fs::symlink_metadata(&f) else {
            continue;
        };
        if m.uid() != euid() || !m.file_type().is_file() {
            return Err(err(format!(
                "{}: iceoryx2's node counter is owned by uid {}, not by us; \
                 remove it, or remove {IOX2_ROOT_ENV}/shm-prefix for a new prefix",
                f.display(),
                m.uid()
            )));
        }
        if m.len() < GLOBAL_MGMT_MIN_BYTES {
            return Err(err(format!(
                "{}: iceoryx2's node counter is truncated ({} bytes); remove it",
                f.display(),
                m.len()
            )));
        }
    }
    Ok(())
}

/// Takes the write permission of other users off our node counters.
fn tighten_global_mgmt(prefix: &str) -> Result<(), Iox2Error> {
    for f in global_mgmt_files(prefix) {
        let Ok(m) = std::fs::symlink_metadata(&f) else {
            continue;
        };
        if m.uid() == euid() && m.mode() & 0o077 != 0 {
            std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o600))
                .map_err(|e| err(format!("{}: {e}", f.display())))?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_private_root_gets_a_secret_prefix_once_and_an_open_directory_is_refused() {
        let d = std::env::temp_dir().join(format!("servod-iox2-root-{}", std::process::id()));
        std::fs::create_dir_all(&d).expect("dir");
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o750)).expect("chmod");
        let (config, a) = private_config(&d).expect("private root");
        let (_, b) = private_config(&d).expect("again");
        assert_eq!(a, b, "the secret is kept");
        assert!(
            a.starts_with("iox2_") && a.len() == 5 + 16 + 1,
            "prefix {a}"
        );
        assert_eq!(
            config.global.root_path().to_string(),
            format!("{}/", d.display()),
            "iceoryx2's root is the directory"
        );
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o777)).expect("chmod");
        let e = private_config(&d).expect_err("world-writable");
        let _ = std::fs::remove_dir_all(&d);
        assert!(e.0.contains("other users can write"), "{e}");
        assert!(
            private_config(Path::new("relative")).is_err(),
            "relative path"
        );
    }
}
