//! servod's schedule is its own (issue 20): whatever the plant's stamps say,
//! servod ticks on its own monotonic clock at its nominal rate, answers
//! status, names the fault and commands zero while it lasts.
//!
//! For each locked wait (event, hybrid, spin) the real servod is attacked by
//! `hostile_plant` (tests/src/bin): stamps 10 s and 15 ms in the future,
//! 10 s in the past, jumping ±10 s from one sample to the next, a plant
//! catching up after 30 ms stalls, and two plants half a period apart. The
//! tick rate is measured twice: from the test's own clock (telemetry `tick`
//! over the time the test received it, the whole window) and from the ticks'
//! own instants (telemetry `stamp_ns`, every one-second window). It is
//! compared with the nominal 1 kHz, with a margin for this machine: the
//! rate of a clock-timed servod against a plant with true stamps, run at
//! the same time on another namespace (the baseline; a loaded 2-core VM
//! loses ticks to overruns whatever the timing). No run may exceed the
//! grid's rate, whatever the load. Time the hypervisor takes from this VM
//! (`steal` in /proc/stat, measured over the window; this VM's host takes
//! it in slices of 50–100 ms) stops every process alike, so the ticks it
//! costs are allowed too: they are not servod's schedule.
//!
//! Prints a `schedule |` line per run (one test per wait, run one at a
//! time, as they measure rates): `cargo test -p tests --test schedule
//! -- --nocapture --test-threads 1`.

use serde_json::Value;
use shm_types::{fault, Telemetry};
use std::time::Duration;
use tests::{now_ns, watch_commands, watch_telemetry, Proc, Rig, StreamWatcher};

const NOMINAL_HZ: f64 = 1000.0;
/// How long each attack is measured, s (after a settling second).
const MEASURE_S: f64 = 3.0;

/// Tick rates of one run.
#[derive(Debug, Clone, Copy)]
struct Rates {
    /// Whole window, test clock.
    whole_hz: f64,
    /// Lowest and highest count over every one-second window, servod's tick instants.
    min_per_s: f64,
    max_per_s: f64,
}

impl Rates {
    fn of(t: &[tests::Seen<Telemetry>]) -> Self {
        let (a, b) = (t.first().expect("telemetry"), t.last().expect("telemetry"));
        let whole_hz =
            (b.value.tick - a.value.tick) as f64 / ((b.received_ns - a.received_ns) as f64 * 1e-9);
        let (mut min, mut max) = (f64::INFINITY, 0.0_f64);
        let stamps: Vec<(u64, u64)> = t.iter().map(|s| (s.value.stamp_ns, s.value.tick)).collect();
        let last = stamps.last().expect("telemetry").0;
        for (i, &(s0, k0)) in stamps.iter().enumerate().step_by(50) {
            if s0 + 1_000_000_000 > last {
                break;
            }
            // The tick whose instant is the last within [s0, s0 + 1 s).
            let j = stamps[i..].partition_point(|&(s, _)| s < s0 + 1_000_000_000);
            let k1 = stamps[i + j - 1].1;
            let n = (k1 - k0 + 1) as f64;
            min = min.min(n);
            max = max.max(n);
        }
        Self {
            whole_hz,
            min_per_s: min,
            max_per_s: max,
        }
    }
}

/// One servod and its hostile plants on a fresh namespace.
struct Run {
    rig: Rig,
    plants: Vec<Proc>,
}

impl Run {
    fn start(label: &str, servod: &[&str], plants: &[(&str, u64)]) -> Self {
        let mut rig = Rig::new(label);
        // SCHED_FIFO (the tests run as root; refused → a warning) for servod
        // and the plants, as on a real rig: what is measured is the
        // schedule, not the CPU time the machine's other jobs take.
        rig.start_daemon(
            &[
                &[
                    "--scheme",
                    "classic",
                    "--rt-priority",
                    "80",
                    "--lock-memory",
                ],
                servod,
            ]
            .concat(),
        );
        rig.wait_ready(Duration::from_secs(20));
        let secs = format!("{}", MEASURE_S + 4.0);
        let plants = plants
            .iter()
            .map(|(stamps, phase_us)| {
                let args = [
                    rig.ns.clone(),
                    secs.clone(),
                    stamps.to_string(),
                    phase_us.to_string(),
                    "70".to_string(),
                ];
                Proc::spawn("hostile_plant", &args)
            })
            .collect();
        Self { rig, plants }
    }

    /// Watches telemetry and commands for a settling second and the
    /// measured window; checks status answers in between. Returns the
    /// telemetry and commands of the window and the last status.
    fn measure(
        &self,
    ) -> (
        Vec<tests::Seen<Telemetry>>,
        Vec<shm_types::JointVelocityCommand>,
        Value,
    ) {
        let telemetry: StreamWatcher<Telemetry> = watch_telemetry(&self.rig.ns);
        let commands = watch_commands(&self.rig.ns);
        std::thread::sleep(Duration::from_secs(1));
        let from = now_ns();
        let mut status = Value::Null;
        let steps = (MEASURE_S / 0.5) as u32;
        for _ in 0..steps {
            std::thread::sleep(Duration::from_millis(500));
            let out = self.rig.servoctl(&["status", "--json"]);
            assert!(
                out.status.success(),
                "status answers during the attack: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            status = serde_json::from_slice(&out.stdout).expect("status JSON");
        }
        let t: Vec<_> = telemetry
            .snapshot()
            .into_iter()
            .filter(|s| s.received_ns >= from)
            .collect();
        (t, commands.since(from), status)
    }
}

/// One attack on one wait, measured side by side with a clock-timed
/// servod against a plant with true stamps on another namespace (the
/// baseline: the same machine load at the same time). The attacked
/// servod never runs faster than its grid (at most 1 % plus the two
/// ticks at a window's ends above nominal in any second), its rate over
/// the window is within 1 % of nominal plus the baseline's own distance
/// from it, the fault is named on every tick, commands are zero
/// throughout (where a fault lasts throughout) and status answers.
fn attack(wait: &str, name: &str, plants: &[(&str, u64)], named: Option<u32>) -> (Rates, Rates) {
    let run = Run::start(
        "sched",
        &["--timing", "locked", "--sample-wait", wait],
        plants,
    );
    let base = Run::start("sched-base", &["--timing", "clock"], &[("offset:0", 0)]);
    let base_telemetry: StreamWatcher<Telemetry> = watch_telemetry(&base.rig.ns);
    let stolen0 = tests::stolen_s();
    let (t, cmds, status) = run.measure();
    let stolen = tests::stolen_s() - stolen0;
    let b: Vec<_> = base_telemetry
        .snapshot()
        .into_iter()
        .filter(|s| s.received_ns >= t.first().expect("telemetry").received_ns)
        .filter(|s| s.received_ns <= t.last().expect("telemetry").received_ns)
        .collect();
    let (r, rb) = (Rates::of(&t), Rates::of(&b));
    let faults: u32 = t.iter().fold(0, |acc, s| acc | s.value.fault);
    let sample_ticks = status["sample_ticks"].as_u64().unwrap_or(0);
    let deadline_ticks = status["deadline_ticks"].as_u64().unwrap_or(0);
    println!(
        "schedule | {wait:6} | {name:29} | {:7.1} Hz whole, {:4}..{:4} per second | \
         baseline {:7.1} Hz, {:4}..{:4} | faults {} | sample/deadline ticks \
         {sample_ticks}/{deadline_ticks} | missed {} | steal {stolen:.3} s",
        r.whole_hz,
        r.min_per_s,
        r.max_per_s,
        rb.whole_hz,
        rb.min_per_s,
        rb.max_per_s,
        fault::describe(faults),
        status["missed_deadlines"]
    );
    assert!(
        r.max_per_s <= NOMINAL_HZ * 1.01 + 2.0,
        "{wait}/{name}: {} ticks in one second, more than the grid allows",
        r.max_per_s
    );
    // Ticks per second the hypervisor's steal may have cost (the settling
    // second included: an upper bound).
    let host_hz = stolen / (MEASURE_S + 1.0) * NOMINAL_HZ;
    let margin = 0.01 * NOMINAL_HZ + (rb.whole_hz - NOMINAL_HZ).abs() + host_hz;
    assert!(
        (r.whole_hz - NOMINAL_HZ).abs() <= margin,
        "{wait}/{name}: {:.1} Hz is more than {margin:.1} Hz from {NOMINAL_HZ} Hz \
         (1 % plus the concurrent baseline's distance, {:.1} Hz, plus {host_hz:.1} Hz \
         for {stolen:.3} s the hypervisor took)",
        r.whole_hz,
        rb.whole_hz
    );
    if let Some(bit) = named {
        // A tick after servod itself was stalled (the hypervisor took the
        // CPU) may first see a sample late: too old (joint-stale), or, with
        // stamps 15 ms ahead, no longer ahead; the plant's watchdog (no
        // command while servod was away) then stops the arm. Every tick has
        // a fault, and the attack's own on all but such ticks.
        let unfaulted = t.iter().filter(|s| s.value.fault == 0).count();
        let named_ticks = t.iter().filter(|s| s.value.fault & bit != 0).count();
        assert_eq!(unfaulted, 0, "{wait}/{name}: a fault on every tick");
        assert!(
            named_ticks as f64 >= 0.9 * t.len() as f64,
            "{wait}/{name}: {} named on {named_ticks} of {} ticks; seen {}",
            fault::describe(bit),
            t.len(),
            fault::describe(faults)
        );
        let moving = cmds
            .iter()
            .filter(|c| c.dq.iter().any(|v| *v != 0.0))
            .count();
        assert_eq!(
            moving, 0,
            "{wait}/{name}: zero velocity while the fault lasts"
        );
        assert!(!cmds.is_empty(), "{wait}/{name}: commands keep coming");
    }
    drop(run.plants);
    drop(base.plants);
    (r, rb)
}

/// An attack: its name, the plants (stamps, phase µs), the fault it must raise.
type Attack<'a> = (&'a str, Vec<(&'a str, u64)>, Option<u32>);

/// The tests measure rates: one at a time, whatever `--test-threads` says.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Every attack on one wait.
fn attacks_on(wait: &str) {
    let _one_at_a_time = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let attacks: [Attack; 6] = [
        (
            "stamps 10 s in the future",
            vec![("offset:10000", 0)],
            Some(fault::STAMP_FUTURE),
        ),
        (
            "stamps 15 ms in the future",
            vec![("offset:15", 0)],
            Some(fault::STAMP_FUTURE),
        ),
        (
            "stamps 10 s in the past",
            vec![("offset:-10000", 0)],
            Some(fault::JOINT_STALE),
        ),
        (
            "stamps jumping ±10 s",
            vec![("jump:10000", 0)],
            Some(fault::STAMP_FUTURE | fault::JOINT_STALE),
        ),
        (
            "catch-up after 30 ms stalls",
            vec![("burst:30:300", 0)],
            None,
        ),
        (
            "two plants, phases 0 / 500 µs",
            vec![("offset:0", 0), ("offset:0", 500)],
            Some(fault::SECOND_PLANT),
        ),
    ];
    for (name, plants, named) in &attacks {
        attack(wait, name, plants, *named);
    }
}

#[test]
fn with_the_event_wait_whatever_the_stamps_say_servod_ticks_at_its_own_rate_and_names_the_fault() {
    attacks_on("event");
}

#[test]
fn with_the_hybrid_wait_whatever_the_stamps_say_servod_ticks_at_its_own_rate_and_names_the_fault() {
    attacks_on("hybrid");
}

#[test]
fn with_the_spin_wait_whatever_the_stamps_say_servod_ticks_at_its_own_rate_and_names_the_fault() {
    attacks_on("spin");
}
