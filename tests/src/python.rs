//! The Python interpreter of the tests: a virtual environment the project
//! creates itself, `<workspace>/target/py-venv`, from the exact pins of
//! `requirements-test.txt` (repository root) plus the repository's own
//! `python/` package (editable, so edits there need no reinstall).
//!
//! Created once and shared by every test process: a `flock` on
//! `target/py-venv.lock` serialises the set-up across parallel test binaries
//! and threads. A stamp file holds the requirements and the package's
//! `pyproject.toml` it was built from; when either changes, the environment
//! is rebuilt from scratch. Nothing is installed outside `target/`, and only
//! PyPI is contacted (by pip).

use std::fs;
use std::io::Write;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

/// The workspace root (the directory holding `Cargo.lock`).
pub fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("the tests crate lives in the workspace")
        .to_path_buf()
}

/// Path of the test interpreter, creating or refreshing the environment
/// first when needed. Panics with pip's output when the set-up fails.
pub fn venv() -> PathBuf {
    static PYTHON: OnceLock<PathBuf> = OnceLock::new();
    PYTHON
        .get_or_init(|| ensure(&workspace_root()).unwrap_or_else(|e| panic!("{e}")))
        .clone()
}

/// What the environment is built from; a change means a rebuild.
fn stamp_of(root: &Path) -> Result<String, String> {
    let read = |rel: &str| {
        fs::read_to_string(root.join(rel)).map_err(|e| format!("cannot read {rel}: {e}"))
    };
    Ok(format!(
        "# requirements-test.txt\n{}\n# python/pyproject.toml\n{}",
        read("requirements-test.txt")?,
        read("python/pyproject.toml")?
    ))
}

fn ensure(root: &Path) -> Result<PathBuf, String> {
    let target = root.join("target");
    fs::create_dir_all(&target).map_err(|e| format!("cannot create {}: {e}", target.display()))?;
    let _lock = FileLock::acquire(&target.join("py-venv.lock"))?;
    let dir = target.join("py-venv");
    let python = dir.join("bin").join("python");
    let stamp_path = dir.join("servod-stamp.txt");
    let want = stamp_of(root)?;
    if python.exists() && fs::read_to_string(&stamp_path).ok().as_deref() == Some(&want) {
        return Ok(python);
    }
    if dir.exists() {
        fs::remove_dir_all(&dir).map_err(|e| format!("cannot remove {}: {e}", dir.display()))?;
    }
    run(Command::new("python3").args(["-m", "venv"]).arg(&dir))?;
    let pip = |args: &[&str]| {
        let mut c = Command::new(&python);
        c.args(["-m", "pip", "--disable-pip-version-check", "--no-input"])
            .args(args)
            .current_dir(root);
        run(&mut c)
    };
    pip(&["install", "--quiet", "-r", "requirements-test.txt"])?;
    pip(&["install", "--quiet", "--editable", "python/"])?;
    let mut f = fs::File::create(&stamp_path)
        .map_err(|e| format!("cannot write {}: {e}", stamp_path.display()))?;
    f.write_all(want.as_bytes())
        .map_err(|e| format!("cannot write {}: {e}", stamp_path.display()))?;
    Ok(python)
}

/// Runs `cmd`; its output in the error when it fails.
pub(crate) fn run(cmd: &mut Command) -> Result<(), String> {
    let out = cmd
        .output()
        .map_err(|e| format!("cannot run {cmd:?}: {e} (is python3 with venv installed?)"))?;
    if out.status.success() {
        return Ok(());
    }
    Err(format!(
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    ))
}

/// An exclusive `flock`, released when dropped (or when the process dies).
pub(crate) struct FileLock(fs::File);

impl FileLock {
    pub(crate) fn acquire(path: &Path) -> Result<Self, String> {
        let f = fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .map_err(|e| format!("cannot open {}: {e}", path.display()))?;
        // SAFETY: flock on a descriptor this struct owns.
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX) } != 0 {
            return Err(format!(
                "cannot lock {}: {}",
                path.display(),
                std::io::Error::last_os_error()
            ));
        }
        Ok(Self(f))
    }
}

impl Drop for FileLock {
    fn drop(&mut self) {
        // SAFETY: unlocking the descriptor locked in `acquire`.
        unsafe { libc::flock(self.0.as_raw_fd(), libc::LOCK_UN) };
    }
}

/// Starts `python <script> args…` (script relative to the workspace root)
/// with the test interpreter, as a [`crate::Proc`] killed when dropped.
pub fn spawn(script: &str, args: &[String]) -> crate::Proc {
    let root = workspace_root();
    let child = Command::new(venv())
        .arg(root.join(script))
        .args(args)
        .current_dir(&root)
        .env("PYTHONUNBUFFERED", "1")
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {script}: {e}"));
    crate::Proc {
        child,
        name: script.to_string(),
    }
}

/// Runs `python -c code args…` to completion; returns stdout, panicking
/// with stderr when it fails.
pub fn run_code(code: &str, args: &[&str]) -> String {
    run_to_end(&["-c", code], args)
}

/// Runs `python <script> args…` (script relative to the workspace root) to
/// completion; returns stdout, panicking with stderr when it fails.
pub fn run_script(script: &str, args: &[&str]) -> String {
    let path = workspace_root().join(script);
    run_to_end(&[path.to_str().expect("a UTF-8 workspace path")], args)
}

fn run_to_end(program: &[&str], args: &[&str]) -> String {
    let out = Command::new(venv())
        .args(program)
        .args(args)
        .current_dir(workspace_root())
        .output()
        .expect("run the test interpreter");
    assert!(
        out.status.success(),
        "python {program:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Ticks allowed between a fault becoming detectable and a zero command.
pub const MAX_TICKS_LATE: u64 = 2;
/// servod's default staleness threshold, ns.
const MAX_AGE_NS: u64 = 20_000_000;

type Commands = crate::StreamWatcher<shm_types::JointVelocityCommand>;

/// Waits until servod servoes the rig's plant (healthy, non-zero command).
pub fn wait_servoing(cmds: &Commands, what: &str) -> shm_types::JointVelocityCommand {
    let since = crate::now_ns();
    cmds.wait_for(since, std::time::Duration::from_secs(20), what, |c| {
        c.fault == 0 && crate::max_abs(&c.dq) > 0.0
    })
}

/// SIGKILLs the rig's plant and checks that servod's commands are flagged
/// stale and zero within [`MAX_TICKS_LATE`] ticks of its samples going
/// stale, and that no flagged command moves. Returns the ticks late.
pub fn kill_plant_and_check_zero(rig: &mut crate::Rig, cmds: &Commands) -> u64 {
    use shm_types::fault;
    let both = fault::JOINT_STALE | fault::SENSOR_STALE;
    let t_kill = crate::now_ns();
    crate::Rig::kill(&mut rig.plant);
    let first = cmds.wait_for(
        t_kill,
        std::time::Duration::from_secs(2),
        "stale inputs",
        |c| c.fault & both == both,
    );
    assert_eq!(
        crate::max_abs(&first.dq),
        0.0,
        "zero command once the plant is gone"
    );
    let all = cmds.since(t_kill);
    let d = crate::detection(&all, t_kill, both, |c| {
        c.joint_stamp_ns.min(c.sensor_stamp_ns) + MAX_AGE_NS
    })
    .expect("a flagged command was recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} unflagged ticks after the Python plant's samples went stale",
        d.ticks_late
    );
    assert!(
        all.iter()
            .all(|c| c.fault == 0 || crate::max_abs(&c.dq) == 0.0),
        "every flagged command is zero"
    );
    d.ticks_late
}

/// Waits for servod to refuse the NaN the plant publishes (flagged, zero,
/// counted in status) and to resume; checks no command computed from a NaN
/// sample went out unflagged. Returns the ticks late.
pub fn check_nan_refused_and_resumed(rig: &crate::Rig, cmds: &Commands, since: u64) -> u64 {
    use shm_types::fault;
    use std::time::Duration;
    let first = cmds.wait_for(since, Duration::from_secs(20), "NaN refused", |c| {
        c.fault & fault::NON_FINITE != 0
    });
    assert_eq!(
        crate::max_abs(&first.dq),
        0.0,
        "a refused sample yields zero velocity"
    );
    let s = rig.servoctl_json(&["status"]);
    assert!(
        s["rejected_samples"].as_u64().unwrap_or(0) > 0,
        "the NaN samples are counted as rejected: {s}"
    );
    let back = cmds.wait_for(
        first.stamp_ns,
        Duration::from_secs(20),
        "servoing resumes",
        |c| c.fault == 0 && crate::max_abs(&c.dq) > 0.0,
    );
    assert!(back.tick > first.tick, "resumed after the NaN window");
    let all = cmds.since(since);
    assert!(
        all.iter()
            .all(|c| c.fault == 0 || crate::max_abs(&c.dq) == 0.0),
        "no motion while samples are refused"
    );
    let d = crate::detection(&all, since, fault::NON_FINITE, |c| c.joint_stamp_ns)
        .expect("a flagged command was recorded");
    assert!(
        d.ticks_late <= MAX_TICKS_LATE,
        "{} commands computed from NaN samples went out unflagged",
        d.ticks_late
    );
    d.ticks_late
}
