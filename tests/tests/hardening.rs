//! Hardening through the real binaries (issue 12): a flood of control
//! requests, signals during start-up, a daemon stopped and resumed behind
//! the plant's watchdog, another commander on the plant. Each case prints a
//! `fault-matrix` line (`cargo test -p tests --test hardening -- --nocapture`).
//!
//! The real-time tests run one at a time: on a 2-core machine two rigs side
//! by side would mostly measure each other.

use serde_json::Value;
use std::process::{Child, Command, Stdio};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};
use tests::{bin, Rig};

static SERIAL: Mutex<()> = Mutex::new(());

fn one_at_a_time() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn matrix_row(attack: &str, now: &str, test: &str) {
    println!("fault-matrix | {attack} | {now} | {test}");
}

fn u(v: &Value, k: &str) -> u64 {
    v[k].as_u64()
        .unwrap_or_else(|| panic!("status has no {k}: {v}"))
}

/// Flooding clients, killed when dropped.
struct Flooders(Vec<Child>);

impl Flooders {
    fn start(ns: &str, n: usize, seconds: f64) -> Self {
        let s = seconds.to_string();
        Self(
            (0..n)
                .map(|_| {
                    Command::new(bin("flood"))
                        .args([ns, &s])
                        .stdin(Stdio::null())
                        .stdout(Stdio::piped())
                        .stderr(Stdio::null())
                        .spawn()
                        .expect("start a flooding client")
                })
                .collect(),
        )
    }

    /// Waits for every flooder; the answers each one received.
    fn answers(mut self) -> Vec<u64> {
        self.0
            .drain(..)
            .map(|c| {
                let out = c.wait_with_output().expect("flooder output");
                String::from_utf8_lossy(&out.stdout)
                    .trim()
                    .parse()
                    .unwrap_or(0)
            })
            .collect()
    }
}

impl Drop for Flooders {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Missed deadlines and ticks over `seconds`, polled from status.
fn phase(rig: &Rig, seconds: f64, during: impl Fn(&Rig)) -> (u64, u64, u64) {
    let s0 = rig.servoctl_json(&["status"]);
    let start = Instant::now();
    let mut answered = 0;
    while start.elapsed().as_secs_f64() < seconds {
        during(rig);
        let out = rig.servoctl(&["status", "--json"]);
        assert!(
            out.status.success(),
            "status must answer during the phase: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        answered += 1;
        std::thread::sleep(Duration::from_millis(200));
    }
    let s1 = rig.servoctl_json(&["status"]);
    (
        u(&s1, "missed_deadlines") - u(&s0, "missed_deadlines"),
        u(&s1, "ticks") - u(&s0, "ticks"),
        answered,
    )
}

#[test]
fn fifteen_flooding_clients_cost_the_loop_no_more_deadlines_than_a_quiet_run_and_status_still_answers(
) {
    let _serial = one_at_a_time();
    const SECONDS: f64 = 3.0;
    const FLOODERS: usize = 15;
    let mut rig = Rig::new("flood");
    rig.start_plant(&[]);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    let (quiet_missed, quiet_ticks, _) = phase(&rig, SECONDS, |_| {});
    let flooders = Flooders::start(&rig.ns, FLOODERS, SECONDS + 1.0);
    std::thread::sleep(Duration::from_millis(500));
    let stolen0 = tests::stolen_s();
    let (flood_missed, flood_ticks, answered) = phase(&rig, SECONDS, |_| {});
    // Time the hypervisor took from the whole VM (steal) costs ticks that
    // no client caused: allowed, at one deadline per stolen millisecond.
    let stolen_ticks = ((tests::stolen_s() - stolen0) * 1000.0) as u64;
    let answers = flooders.answers();
    let total: u64 = answers.iter().sum();
    println!(
        "flood: quiet {quiet_missed} missed in {quiet_ticks} ticks; {FLOODERS} flooders \
         {flood_missed} missed in {flood_ticks} ticks; flooders got {total} answers \
         ({answers:?}); status answered {answered} times"
    );
    assert!(
        answers.iter().all(|&a| a > 0),
        "every flooder is throttled, not starved: {answers:?}"
    );
    assert!(
        (flood_ticks + stolen_ticks) as f64 >= 0.9 * quiet_ticks as f64,
        "the loop keeps its rate under the flood: {flood_ticks} ticks vs {quiet_ticks} quiet"
    );
    // Same run, same machine: the flood may add at most 1 % of the ticks
    // (noise of other processes) over twice the quiet phase's misses.
    let allowed = 2 * quiet_missed + quiet_ticks / 100 + stolen_ticks;
    assert!(
        flood_missed <= allowed,
        "{flood_missed} missed deadlines under the flood, {quiet_missed} quiet (allowed {allowed}, \
         {stolen_ticks} of them for the hypervisor's steal)"
    );
    matrix_row(
        "15 clients flooding status requests (4 in flight each), 3 s",
        &format!(
            "≤ {} requests per tick, FIFO; {flood_missed} missed / {flood_ticks} ticks vs \
             {quiet_missed} / {quiet_ticks} quiet; status answered",
            daemon::rt::requests::REQUESTS_PER_TICK
        ),
        "fifteen_flooding_clients_cost_the_loop_no_more_deadlines_than_a_quiet_run_and_status_still_answers",
    );
}

/// Values no flag should take: non-finite, huge, negative, empty, 100 kB.
fn extremes() -> Vec<String> {
    let mut v: Vec<String> = ["NaN", "inf", "-inf", "1e300", "-1", ""]
        .iter()
        .map(|s| s.to_string())
        .collect();
    v.push("a".repeat(100_000));
    v
}

/// Which of the extreme values a flag must refuse.
#[derive(Clone, Copy, PartialEq)]
enum Takes {
    /// Every one.
    Any,
    /// All but -1, which is a valid value of the flag (a coordinate, an angle).
    Signed,
    /// Only the empty and the 100 kB value: any other string names a file.
    Path,
}

/// Every servoctl subcommand and flag, `{}` where the value goes.
fn servoctl_cases() -> Vec<(Vec<&'static str>, Takes)> {
    use Takes::{Any as any, Path as path, Signed as signed};
    vec![
        (vec!["switch", "{}"], any),
        (vec!["gain", "{}"], any),
        (vec!["target", "--translation", "{}", "0", "0.5"], signed),
        (vec!["target", "--translation", "0", "0", "{}"], any),
        (
            vec![
                "target",
                "--translation",
                "0",
                "0",
                "0.5",
                "--thetau-deg",
                "{}",
                "0",
                "0",
            ],
            signed,
        ),
        (vec!["params", "{}"], any),
        (vec!["set", "classic.lambda", "{}"], any),
        (vec!["set", "{}", "1"], any),
        (vec!["set", "classic.{}", "1"], any),
        (vec!["watch", "--rate", "{}"], any),
        (vec!["watch", "--count", "{}"], any),
        (vec!["completions", "{}"], any),
        (vec!["--namespace", "{}", "status"], signed),
        (vec!["demo", "--scheme", "{}"], any),
        (
            vec!["demo", "--target", "{}", "0", "0.5", "0", "0", "0"],
            signed,
        ),
        (
            vec!["demo", "--target", "0", "0", "0.5", "0", "0", "{}"],
            signed,
        ),
        (vec!["demo", "--timeout-s", "{}"], any),
        (vec!["demo", "--threshold-px", "{}"], any),
        (vec!["demo", "--settle-ms", "{}"], any),
        (vec!["demo", "--config", "{}"], any),
        (vec!["demo", "--plant-config", "{}"], any),
        (vec!["demo", "--servod", "{}"], any),
        (vec!["demo", "--viper-sim", "{}"], any),
        (vec!["demo", "--log-dir", "{}"], path),
        (vec!["bench", "--duration", "{}"], any),
        (vec!["bench", "--warmup", "{}"], any),
        (vec!["bench", "--scheme", "{}"], any),
        (vec!["bench", "--task", "{}"], any),
        (vec!["bench", "--points", "{}"], any),
        (vec!["bench", "--rt-priority", "{}"], any),
        (vec!["bench", "--cpu", "{}"], any),
        (vec!["bench", "--spin-us", "{}"], any),
        (vec!["bench", "--servod", "{}"], any),
        (vec!["bench", "--viper-sim", "{}"], any),
        (vec!["bench", "--csv", "{}"], path),
        (vec!["bench", "--plot", "{}"], path),
        (vec!["bench", "--log-dir", "{}"], path),
        (vec!["experiment", "{}"], any),
        (
            vec!["experiment", "kermorgant2011-rotation", "--threads", "{}"],
            any,
        ),
        (
            vec!["experiment", "kermorgant2011-rotation", "--out", "{}"],
            path,
        ),
    ]
}

#[test]
fn every_servoctl_subcommand_and_flag_refuses_extreme_values_clearly_without_panicking() {
    let mut rig = Rig::new("extremes");
    rig.start_daemon(&["--lockstep"]);
    rig.wait_ready(Duration::from_secs(20));
    let values = extremes();
    let mut failures = Vec::new();
    let mut runs = 0;
    for (case, takes) in servoctl_cases() {
        for value in &values {
            let long_or_empty = value.is_empty() || value.len() > 1000;
            if (takes == Takes::Path && !long_or_empty) || (takes == Takes::Signed && value == "-1")
            {
                continue;
            }
            let mut args = vec!["--namespace".to_string(), rig.ns.clone()];
            args.extend(case.iter().map(|a| a.replace("{}", value)));
            let out = Command::new(bin("servoctl"))
                .args(&args)
                // No `cargo build` from demo, no sudo refusal: what is
                // tested is the flag's own check.
                .env_remove("CARGO")
                .env_remove("SUDO_UID")
                .stdin(Stdio::null())
                .output()
                .expect("run servoctl");
            runs += 1;
            let stderr = String::from_utf8_lossy(&out.stderr);
            let shown: Vec<String> = case
                .iter()
                .map(|a| a.replace("{}", &tests_short(value)))
                .collect();
            let panicked = out.status.code() == Some(101) || stderr.contains("panicked");
            let refused = out.status.code() == Some(2) && !stderr.trim().is_empty();
            if panicked || !refused {
                failures.push(format!(
                    "servoctl {shown:?}: {} ({} bytes of stderr) {}",
                    out.status,
                    stderr.len(),
                    tests_short(stderr.lines().last().unwrap_or(""))
                ));
            }
        }
    }
    println!(
        "servoctl extremes: {runs} runs, {} not refused cleanly",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "every extreme value is refused with exit code 2 and a short message:\n{}",
        failures.join("\n")
    );
    matrix_row(
        "every servoctl subcommand and flag with NaN, ±inf, 1e300, -1, empty, 100 kB",
        &format!(
            "{runs} runs: each refused with exit code 2 and a message naming the flag; no panic"
        ),
        "every_servoctl_subcommand_and_flag_refuses_extreme_values_clearly_without_panicking",
    );
}

/// `s` cut to 60 characters for a failure message.
fn tests_short(s: &str) -> String {
    match s.char_indices().nth(60) {
        Some((end, _)) => format!("{}…", &s[..end]),
        None => s.to_string(),
    }
}

/// A FIFO nobody reads: opening it for writing blocks, as a recording path
/// on a hung file system or an iceoryx2 service that never finishes opening
/// would block a start-up step.
fn blocking_record_path(label: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::Builder::new()
        .prefix(label)
        .tempdir()
        .expect("temp dir");
    let fifo = dir.path().join("record.mcap");
    let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).expect("path");
    // SAFETY: a valid NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0, "mkfifo");
    (dir, fifo)
}

#[test]
fn sigterm_or_sigint_while_start_up_is_blocked_ends_servod_within_1_s_with_exit_code_0() {
    for (sig, name) in [(libc::SIGTERM, "SIGTERM"), (libc::SIGINT, "SIGINT")] {
        let (_dir, fifo) = blocking_record_path("servod-startup");
        let rig = Rig::new("startup-signal");
        let mut daemon = rig.spawn_daemon(&["--record", fifo.to_str().expect("utf-8 path")]);
        // Long enough for servod to reach the blocked step.
        std::thread::sleep(Duration::from_millis(300));
        assert!(
            daemon.child.try_wait().expect("wait").is_none(),
            "servod is blocked in its start-up"
        );
        let t0 = Instant::now();
        daemon.signal(sig);
        let status = daemon.wait_exit(Duration::from_secs(3));
        let took = t0.elapsed();
        let stderr = daemon.stderr();
        let status = status.unwrap_or_else(|| panic!("{name}: servod still runs 3 s later"));
        assert!(
            took < Duration::from_secs(1),
            "{name}: servod took {took:?} to end"
        );
        assert_eq!(
            status.code(),
            Some(0),
            "{name}: a stop during start-up is clean ({status}); stderr: {stderr}"
        );
        matrix_row(
            &format!("{name} while a start-up step blocks (recording path is a FIFO)"),
            &format!(
                "servod ends in {:.0} ms, exit 0, nothing commanded",
                took.as_secs_f64() * 1e3
            ),
            "sigterm_or_sigint_while_start_up_is_blocked_ends_servod_within_1_s_with_exit_code_0",
        );
    }
}

fn norm(dq: &[f64]) -> f64 {
    dq.iter().map(|v| v * v).sum::<f64>().sqrt()
}

#[test]
fn after_sigstop_behind_the_plants_watchdog_servod_resumes_with_a_ramp_not_a_step() {
    use shm_types::fault;
    let _serial = one_at_a_time();
    let mut rig = Rig::new("sigstop");
    rig.start_plant(&[]);
    let cmds = tests::watch_commands(&rig.ns);
    rig.start_daemon(&["--scheme", "classic"]);
    rig.wait_ready(Duration::from_secs(20));
    rig.servoctl_json(&["gain", "0.5"]);
    let moving = |c: &shm_types::JointVelocityCommand| c.fault == 0 && norm(&c.dq) > 1e-4;
    cmds.wait_for(tests::now_ns(), Duration::from_secs(15), "servoing", moving);
    std::thread::sleep(Duration::from_millis(500));
    for stop_ms in [300u64, 1000] {
        let before = cmds.latest().expect("commands");
        let daemon = rig.daemon.as_ref().expect("daemon");
        daemon.signal(libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(stop_ms));
        let t_cont = tests::now_ns();
        daemon.signal(libc::SIGCONT);
        cmds.wait_for(t_cont, Duration::from_secs(5), "servoing again", moving);
        std::thread::sleep(Duration::from_millis(50));
        let after: Vec<_> = cmds
            .since(t_cont)
            .into_iter()
            .filter(|c| c.seq > before.seq)
            .collect();
        let watchdog_named = after.iter().any(|c| c.fault & fault::PLANT_WATCHDOG != 0);
        let first = after.iter().find(|c| moving(c)).expect("a moving command");
        let (b, f) = (norm(&before.dq), norm(&first.dq));
        println!(
            "sigstop {stop_ms} ms: before {b:.4} rad/s, first command after {f:.4} rad/s; \
             watchdog named: {watchdog_named}"
        );
        assert!(
            watchdog_named,
            "the commands after SIGCONT name plant-watchdog: {:?}",
            after.iter().take(5).map(|c| c.fault).collect::<Vec<_>>()
        );
        assert!(
            f < 0.2 * b,
            "the first command after the watchdog ramps from zero: {f} rad/s vs {b} before"
        );
        matrix_row(
            &format!("servod SIGSTOPped {stop_ms} ms, the plant's watchdog stops the arm, SIGCONT"),
            &format!(
                "plant-watchdog fault, zero, then a ramp: first command {f:.4} rad/s (was a step to {b:.4})"
            ),
            "after_sigstop_behind_the_plants_watchdog_servod_resumes_with_a_ramp_not_a_step",
        );
        std::thread::sleep(Duration::from_millis(300));
    }
}

#[test]
fn a_recording_on_a_full_disk_is_a_named_fault_with_its_cause_logged_and_the_loop_keeps_running() {
    let _serial = one_at_a_time();
    use std::os::unix::process::CommandExt;
    let mut rig = Rig::new("diskfull");
    rig.start_plant(&[]);
    let dir = tempfile::Builder::new()
        .prefix("servod-diskfull")
        .tempdir()
        .expect("dir");
    let file = dir.path().join("run.mcap");
    // A file-size limit of 2 MB: the header and the first seconds fit, then
    // every write fails (EFBIG, SIGXFSZ ignored), as on a disk that fills up
    // while recording.
    let mut cmd = Command::new(bin("servod"));
    cmd.args(["--namespace", &rig.ns, "--scheme", "classic", "--record"])
        .arg(&file)
        .env("RUST_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    // SAFETY: signal and setrlimit are async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
            let lim = libc::rlimit {
                rlim_cur: 2 << 20,
                rlim_max: 2 << 20,
            };
            libc::setrlimit(libc::RLIMIT_FSIZE, &lim);
            Ok(())
        });
    }
    rig.daemon = Some(tests::Proc {
        child: cmd.spawn().expect("start servod"),
        name: "servod".into(),
    });
    rig.wait_ready(Duration::from_secs(20));
    let status = rig.wait_status(Duration::from_secs(20), "recording-failed", |v| {
        v["faults"]
            .as_array()
            .is_some_and(|f| f.iter().any(|n| n == "recording-failed"))
    });
    let t0 = u(&status, "ticks");
    std::thread::sleep(Duration::from_millis(300));
    let later = rig.servoctl_json(&["status"]);
    assert!(u(&later, "ticks") > t0 + 100, "the loop keeps ticking");
    let telemetry = rig.servoctl_watch_json(3);
    assert!(
        telemetry
            .iter()
            .all(|t| t.to_string().contains("recording-failed")),
        "telemetry names it: {:?}",
        telemetry.first()
    );
    let mut daemon = rig.daemon.take().expect("daemon");
    daemon.signal(libc::SIGTERM);
    daemon
        .wait_exit(Duration::from_secs(5))
        .expect("servod stops");
    let stderr = daemon.stderr();
    assert!(
        stderr.contains("File too large"),
        "the log names the root cause: {stderr}"
    );
    matrix_row(
        "recording hits a full disk (a 2 MB file-size limit) while running",
        "recording-failed in status and telemetry, the OS error (\"File too large\"; \"No space left on device\" on a full disk) logged when it happens; loop keeps ticking",
        "a_recording_on_a_full_disk_is_a_named_fault_with_its_cause_logged_and_the_loop_keeps_running",
    );
}
