//! Who may touch what servod creates.
//!
//! iceoryx2 0.10 (built without its `dev_permissions` feature, as here)
//! creates every shared-memory segment, event socket and service file of a
//! node for its owner only: segments and sockets 0600, static service files
//! 0400, directories 0750 (`iceoryx2-cal` `FINAL_PERMISSIONS`, set with
//! `fchmod` after creation, so the umask does not loosen or tighten them).
//! The one exception is the machine-wide node counter
//! `/dev/shm/iox2_*_node.*.global_mgmt`: 16 bytes, 0666 on purpose, no
//! payload. A process of another user therefore cannot open the command
//! channel; iceoryx2 has no group-only mode (its `dev_permissions` opens
//! everything to everyone), so a group of operators is granted access by
//! running `servoctl` as the daemon's user (see `packaging/README.md`).
//!
//! What servod writes itself (the instance lock, recordings, logs to files)
//! follows the process umask: [`restrict_umask`] removes every permission
//! for other users, whatever umask the daemon inherited.

/// Permission bits servod never grants at creation: everything for "others".
pub const OTHERS_MASK: u32 = 0o007;

/// Adds [`OTHERS_MASK`] to the process umask (a stricter inherited umask is
/// kept) and returns the previous umask. The umask is process-wide: call it
/// first thing in `main`, before any thread starts or any file is created.
pub fn restrict_umask() -> u32 {
    // SAFETY: umask has no preconditions and cannot fail; the first call
    // only reads the current mask (it is restored at once, OR-ed with ours).
    let previous = unsafe { libc::umask(0o077) };
    // SAFETY: as above.
    unsafe { libc::umask(previous | OTHERS_MASK as libc::mode_t) };
    previous as u32
}

/// True when `mode` grants any permission to other users.
pub fn open_to_others(mode: u32) -> bool {
    mode & OTHERS_MASK != 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn a_restricted_umask_keeps_new_files_from_other_users_and_keeps_stricter_bits() {
        let previous = restrict_umask();
        let dir = std::env::temp_dir().join(format!("servod-umask-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        // `File::create` asks for 0666, as any program writing a file does.
        let path = dir.join("created.txt");
        std::fs::File::create(&path).expect("create");
        let mode = std::fs::metadata(&path).expect("stat").permissions().mode();
        // SAFETY: reads and restores the mask.
        let now = unsafe { libc::umask(previous as libc::mode_t) } as u32;
        let _ = std::fs::remove_dir_all(&dir);
        assert!(
            !open_to_others(mode),
            "a file created under the restricted umask is mode {:o}",
            mode & 0o777
        );
        assert_eq!(
            now & previous,
            previous,
            "the inherited bits ({previous:o}) are kept in {now:o}"
        );
        assert!(open_to_others(0o644), "0644 is readable by others");
        assert!(!open_to_others(0o660), "0660 is not");
    }
}
