//! The child processes `servoctl demo` and `servoctl bench` start (`servod`,
//! `viper-sim`), and their supervision.
//!
//! Each child lives in its own process group, so a terminal Ctrl-C reaches
//! only `servoctl` (which then stops the children in order), and gets
//! SIGTERM if `servoctl` dies. Its stdout and stderr go to a log file, whose
//! end is quoted when the child exits early. Dropping `Children` stops what
//! still runs: SIGTERM, a grace time, then SIGKILL — on success, on error, on
//! Ctrl-C and on panic alike.

use anyhow::{anyhow, Context, Result};
use std::os::unix::fs::OpenOptionsExt;
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// How many lines of a log an early exit quotes.
const LOG_TAIL_LINES: usize = 15;

/// A started child process and its log file.
struct ChildProcess {
    name: &'static str,
    child: Child,
    log: PathBuf,
}

/// The started children, in start order.
pub struct Children {
    /// How long a child gets between SIGTERM and SIGKILL.
    grace: Duration,
    procs: Vec<ChildProcess>,
}

impl Children {
    /// No children yet; each will get `grace` between SIGTERM and SIGKILL.
    pub fn new(grace: Duration) -> Self {
        Self {
            grace,
            procs: Vec::new(),
        }
    }

    /// Starts `path args…` with stdout and stderr into `log`; returns its pid.
    pub fn spawn(
        &mut self,
        name: &'static str,
        path: &Path,
        args: &[String],
        log: PathBuf,
    ) -> Result<u32> {
        // Never through a link planted at the log's path.
        let out = std::fs::OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(true)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&log)
            .with_context(|| format!("cannot create {}", log.display()))?;
        let err = out.try_clone().context("cannot duplicate the log file")?;
        let mut command = Command::new(path);
        command
            .args(args)
            .stdin(Stdio::null())
            .stdout(out)
            .stderr(err)
            .process_group(0);
        // SAFETY: prctl is async-signal-safe and touches no memory of the parent.
        unsafe {
            command.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let child = command
            .spawn()
            .with_context(|| format!("cannot start {name} ({})", path.display()))?;
        let pid = child.id();
        tracing::info!(name, pid, log = %log.display(), "started");
        self.procs.push(ChildProcess { name, child, log });
        Ok(pid)
    }

    /// Fails when a child has exited, quoting the end of its log.
    pub fn check_alive(&mut self) -> Result<()> {
        for p in &mut self.procs {
            if let Some(status) = p.child.try_wait().context("cannot poll a child")? {
                return Err(anyhow!(
                    "{} exited early ({status}); end of {}:\n{}",
                    p.name,
                    p.log.display(),
                    log_tail(&p.log, LOG_TAIL_LINES)
                ));
            }
        }
        Ok(())
    }

    /// Sends `signal` to the child called `name`.
    pub fn signal(&self, name: &str, signal: libc::c_int) -> Result<()> {
        let p = self
            .procs
            .iter()
            .find(|p| p.name == name)
            .ok_or_else(|| anyhow!("no child called {name}"))?;
        // SAFETY: kill(2) on the pid of a child we have not reaped yet.
        if unsafe { libc::kill(p.child.id() as libc::pid_t, signal) } != 0 {
            return Err(anyhow!(
                "cannot signal {name}: {}",
                std::io::Error::last_os_error()
            ));
        }
        Ok(())
    }

    /// Stops the child called `name` (SIGTERM, the grace time, SIGKILL) and
    /// returns how it ended; `None` when there is no such child.
    pub fn stop(&mut self, name: &str) -> Option<ExitStatus> {
        let i = self.procs.iter().position(|p| p.name == name)?;
        let mut p = self.procs.remove(i);
        stop_one(&mut p, self.grace)
    }

    /// Stops every child still running, one by one in start order.
    pub fn stop_all(&mut self) {
        for mut p in self.procs.drain(..) {
            stop_one(&mut p, self.grace);
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        self.stop_all();
    }
}

/// SIGTERM, up to `grace` for the child to exit, then SIGKILL.
fn stop_one(p: &mut ChildProcess, grace: Duration) -> Option<ExitStatus> {
    if let Ok(Some(status)) = p.child.try_wait() {
        tracing::info!(name = p.name, %status, "stopped");
        return Some(status);
    }
    // SAFETY: kill(2) on the pid of a child we have not reaped yet.
    unsafe { libc::kill(p.child.id() as libc::pid_t, libc::SIGTERM) };
    let deadline = Instant::now() + grace;
    loop {
        match p.child.try_wait() {
            Ok(Some(status)) => {
                tracing::info!(name = p.name, %status, "stopped");
                return Some(status);
            }
            Ok(None) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(10)),
            _ => {
                eprintln!(
                    "warning: {} ignored SIGTERM for {} s; killing it",
                    p.name,
                    grace.as_secs()
                );
                let _ = p.child.kill();
                return p.child.wait().ok();
            }
        }
    }
}

/// The last `n` lines of a log file.
fn log_tail(path: &Path, n: usize) -> String {
    match std::fs::read_to_string(path) {
        Ok(text) => {
            let lines: Vec<&str> = text.lines().collect();
            let tail = lines[lines.len().saturating_sub(n)..].join("\n");
            if tail.is_empty() {
                "(empty)".to_string()
            } else {
                tail
            }
        }
        Err(e) => format!("(cannot read: {e})"),
    }
}

/// Where the children's logs go: `given`, or else a fresh directory
/// `servoctl-<command>-XXXXXX` (random suffix, mode 0700, created here so
/// that nothing another user prepared can be reused) in the temporary
/// directory. The flag says the directory is temporary, so the caller may
/// remove it after a successful run (and keeps it on failure, for the logs).
pub fn log_dir(given: Option<&Path>, command: &str) -> Result<(PathBuf, bool)> {
    match given {
        Some(d) => Ok((d.to_path_buf(), false)),
        None => {
            use std::os::unix::fs::PermissionsExt;
            let dir = tempfile::Builder::new()
                .prefix(&format!("servoctl-{command}-"))
                .permissions(std::fs::Permissions::from_mode(0o700))
                .tempdir()
                .context("cannot create a private log directory in the temporary directory")?;
            Ok((dir.keep(), true))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    const GRACE: Duration = Duration::from_secs(2);

    /// One test's children and their log directory (removed on drop).
    struct Fixture {
        children: Children,
        dir: PathBuf,
    }

    impl Fixture {
        fn new(test: &str) -> Self {
            let dir =
                std::env::temp_dir().join(format!("servoctl-{test}-test-{}", std::process::id()));
            std::fs::create_dir_all(&dir).expect("temp dir");
            Self {
                children: Children::new(GRACE),
                dir,
            }
        }

        fn log(&self, name: &str) -> PathBuf {
            self.dir.join(format!("{name}.log"))
        }

        /// Starts `/bin/sh -c script` as `name`; returns its pid.
        fn sh(&mut self, name: &'static str, script: &str) -> u32 {
            let args = ["-c".to_string(), script.to_string()];
            let log = self.log(name);
            self.children
                .spawn(name, Path::new("/bin/sh"), &args, log)
                .expect("spawn sh")
        }

        /// Polls `check_alive` until a child has exited (5 s at most): its error.
        fn early_exit(&mut self) -> anyhow::Error {
            let t0 = Instant::now();
            loop {
                if let Err(e) = self.children.check_alive() {
                    return e;
                }
                assert!(t0.elapsed() < Duration::from_secs(5), "a child should exit");
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }

    impl Drop for Fixture {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }

    #[test]
    fn children_are_stopped_when_the_guard_drops() {
        let mut f = Fixture::new("guard");
        let pid = f.sh("sleep", "exec sleep 30") as libc::pid_t;
        let t0 = Instant::now();
        drop(f);
        assert!(
            t0.elapsed() < GRACE,
            "sleep obeys SIGTERM at once: {:?}",
            t0.elapsed()
        );
        // SAFETY: signal 0 only checks whether the pid exists.
        let alive = unsafe { libc::kill(pid, 0) } == 0;
        assert!(!alive, "the child must be gone (and reaped) after drop");
    }

    #[test]
    fn a_child_that_ignores_sigterm_is_killed_after_the_grace_time() {
        let mut f = Fixture::new("kill");
        f.sh(
            "stubborn",
            "trap '' TERM; echo ready; while true; do sleep 0.05; done",
        );
        // Let the shell install its trap before we signal it.
        let t_wait = Instant::now();
        while !std::fs::read_to_string(f.log("stubborn"))
            .unwrap_or_default()
            .contains("ready")
            && t_wait.elapsed() < Duration::from_secs(5)
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        let t0 = Instant::now();
        f.children.stop_all();
        let took = t0.elapsed();
        assert!(took >= GRACE, "SIGKILL only after the grace time: {took:?}");
        assert!(
            took < GRACE + Duration::from_secs(1),
            "then at once: {took:?}"
        );
    }

    #[test]
    fn an_exited_child_is_reported_with_its_log() {
        let mut f = Fixture::new("exit");
        f.sh("servod", "echo 'bad config: no such key'; exit 4");
        let msg = f.early_exit().to_string();
        assert!(
            msg.contains("servod exited early") && msg.contains("bad config"),
            "{msg}"
        );
    }

    #[test]
    fn a_stopped_child_reports_how_it_ended() {
        let mut f = Fixture::new("stop");
        f.sh("quick", "exit 0");
        f.sh("long", "exec sleep 30");
        f.early_exit();
        let quick = f.children.stop("quick").expect("quick was started");
        assert!(quick.success(), "exited 0 on its own: {quick}");
        assert!(f.children.stop("quick").is_none(), "already stopped");
        f.children.signal("long", libc::SIGTERM).expect("signal");
        let long = f.children.stop("long").expect("long was started");
        assert_eq!(long.code(), None, "ended by SIGTERM: {long}");
        assert!(
            f.children.signal("long", 0).is_err(),
            "no such child any more"
        );
    }

    #[test]
    fn logs_go_where_asked_or_into_a_temporary_directory() {
        let (dir, temporary) = log_dir(Some(Path::new("/var/log/rig")), "demo").expect("given");
        assert_eq!(
            (dir, temporary),
            (PathBuf::from("/var/log/rig"), false),
            "given"
        );
        let (a, temporary) = log_dir(None, "bench").expect("created");
        let (b, _) = log_dir(None, "bench").expect("created");
        let mode = std::fs::symlink_metadata(&a)
            .expect("a")
            .permissions()
            .mode();
        let _ = (std::fs::remove_dir(&a), std::fs::remove_dir(&b));
        assert!(temporary, "ours to remove");
        assert_ne!(a, b, "a fresh, unpredictable directory per run");
        assert!(
            a.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("servoctl-bench-")),
            "named after the command: {}",
            a.display()
        );
        assert_eq!(mode & 0o777, 0o700, "private to its user");
    }
}
