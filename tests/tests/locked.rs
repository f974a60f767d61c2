//! servod locked to the plant's cycle (`--timing locked`), through the real
//! binaries on private namespaces: each sample answered once, the loop on
//! its own deadlines when the plant stops, re-locking when the plant comes
//! back or is restarted. Only structural bounds (counts, tick indices),
//! no latency thresholds: the machine may be loaded.

use shm_types::{fault, tick_cause, timing_mode, Telemetry};
use std::time::Duration;
use tests::{max_abs, now_ns, watch_telemetry, Rig, StreamWatcher};

/// A real-time plant and a locked servod running `scheme`.
fn locked_rig(label: &str, daemon_extra: &[&str]) -> (Rig, StreamWatcher<Telemetry>) {
    let mut rig = Rig::new(label);
    rig.start_plant(&[]);
    rig.start_daemon(&[&["--timing", "locked"], daemon_extra].concat());
    rig.wait_ready(Duration::from_secs(20));
    let telemetry = watch_telemetry(&rig.ns);
    (rig, telemetry)
}

/// Waits until servod answers samples (a sample-caused tick without fault).
fn wait_locked(telemetry: &StreamWatcher<Telemetry>, since_ns: u64, what: &str) -> Telemetry {
    telemetry.wait_for(since_ns, Duration::from_secs(20), what, |t| {
        t.tick_cause == tick_cause::SAMPLE && t.fault == 0
    })
}

/// Runs of telemetry without a lost record (consecutive `tick`s).
fn contiguous(records: &[Telemetry]) -> Vec<&[Telemetry]> {
    let mut runs = Vec::new();
    let mut start = 0;
    for i in 1..=records.len() {
        if i == records.len() || records[i].tick != records[i - 1].tick + 1 {
            if i > start {
                runs.push(&records[start..i]);
            }
            start = i;
        }
    }
    runs
}

fn sleep_ms(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

#[test]
fn in_locked_mode_waiting_on_the_event_a_command_answers_every_sample_exactly_once() {
    every_sample_answered_once("event", timing_mode::LOCKED, "locked");
}

#[test]
fn in_locked_mode_spinning_around_the_due_instant_a_command_answers_every_sample_exactly_once() {
    every_sample_answered_once("hybrid", timing_mode::LOCKED_HYBRID, "locked-hybrid");
}

/// Two seconds of a locked servod answering a real-time plant, with
/// `--sample-wait wait`: each sample answered once, in order.
fn every_sample_answered_once(wait: &str, mode: u32, name: &str) {
    let (rig, telemetry) = locked_rig(
        &format!("locked-once-{wait}"),
        &["--scheme", "hold", "--sample-wait", wait],
    );
    let t0 = now_ns();
    wait_locked(&telemetry, t0, "a locked tick");
    let window = now_ns();
    sleep_ms(2_000);
    let records = telemetry.since(window);
    assert!(
        records.len() > 500,
        "2 s of telemetry, got {} records",
        records.len()
    );
    assert!(
        records.iter().all(|t| t.timing_mode == mode),
        "every tick reports the {name} mode"
    );
    let (mut answers, mut skipped, mut samples) = (0u64, 0u64, 0u64);
    for run in contiguous(&records) {
        let mut prev: Option<u64> = None;
        for t in run.iter().filter(|t| t.tick_cause == tick_cause::SAMPLE) {
            answers += 1;
            if let Some(p) = prev {
                assert!(
                    t.joint_seq > p,
                    "joint sample {} answered twice (or out of order) at tick {}",
                    t.joint_seq,
                    t.tick
                );
                samples += t.joint_seq - p;
                skipped += t.joint_seq - p - 1;
            }
            prev = Some(t.joint_seq);
        }
    }
    let ticks = records.len() as u64;
    assert!(
        answers * 2 > ticks,
        "most ticks answer a sample: {answers} of {ticks}"
    );
    // A sample superseded by the next one before servod woke (the loop
    // answers the newest) is the only way to leave one unanswered.
    assert!(
        skipped * 20 <= samples,
        "every sample answered but those superseded while servod was descheduled: {skipped} of {samples} unanswered"
    );
    let status = rig.servoctl_json(&["status"]);
    assert_eq!(status["timing"], name, "status names the mode: {status}");
}

#[test]
fn a_plant_that_stops_publishing_gives_zero_velocity_within_two_ticks_and_the_loop_keeps_its_rate()
{
    // Grace 2 ms: the fallback deadlines fall 1.5 and 2.5 ms after the last
    // sample, so its second fallback tick finds it stale.
    let (rig, telemetry) = locked_rig(
        "locked-sigstop",
        &["--scheme", "classic", "--max-sample-age-ms", "2"],
    );
    let moving = telemetry.wait_for(
        now_ns(),
        Duration::from_secs(20),
        "servoing with a non-zero command",
        |t| t.tick_cause == tick_cause::SAMPLE && t.fault == 0 && max_abs(&t.dq) > 0.0,
    );
    assert!(max_abs(&moving.dq) > 0.0, "the arm is commanded to move");
    let plant = rig.plant.as_ref().expect("plant");
    let stopped_at = now_ns();
    plant.signal(libc::SIGSTOP);
    sleep_ms(500);
    // From a little before the stop: the last answered sample may have
    // been received (by this watcher) just before it.
    let during = telemetry.since(stopped_at.saturating_sub(50_000_000));
    plant.signal(libc::SIGCONT);
    let last_answer = during
        .iter()
        .filter(|t| t.tick_cause == tick_cause::SAMPLE)
        .map(|t| t.tick)
        .max()
        .expect("samples were answered up to the stop");
    let after: Vec<&Telemetry> = during.iter().filter(|t| t.tick > last_answer).collect();
    let first_zero = after
        .iter()
        .find(|t| max_abs(&t.dq) == 0.0)
        .expect("zero velocity once the samples are stale");
    assert!(
        first_zero.tick - last_answer <= 2,
        "zero velocity at most 2 ticks after the last answered sample: ticks {last_answer} → {}",
        first_zero.tick
    );
    for t in after.iter().filter(|t| t.tick >= first_zero.tick) {
        assert_eq!(max_abs(&t.dq), 0.0, "tick {}: still zero velocity", t.tick);
        assert_ne!(
            t.fault & (fault::JOINT_STALE | fault::SENSOR_STALE),
            0,
            "tick {}: the stale fault is shown",
            t.tick
        );
        assert_eq!(
            t.tick_cause,
            tick_cause::DEADLINE,
            "tick {}: no sample, so on the loop's own deadline",
            t.tick
        );
    }
    let span = after.last().expect("ticks").tick - last_answer;
    assert!(
        (250..=750).contains(&span),
        "the loop keeps ticking on its own deadlines (~500 ticks in 500 ms), got {span}"
    );
    let resumed = wait_locked(&telemetry, now_ns(), "re-locked after SIGCONT");
    assert!(resumed.tick > last_answer + span, "ticks went on");
}

#[test]
fn restarting_the_plant_mid_run_re_locks_by_itself() {
    let (mut rig, telemetry) = locked_rig("locked-restart", &["--scheme", "hold"]);
    let before = wait_locked(&telemetry, now_ns(), "locked to the first plant");
    sleep_ms(300);
    let old = rig.plant.take().expect("plant");
    old.signal(libc::SIGTERM);
    drop(old);
    let gone = now_ns();
    sleep_ms(200);
    let without = telemetry.since(gone + 50_000_000);
    assert!(
        !without.is_empty() && without.iter().all(|t| t.tick_cause == tick_cause::DEADLINE),
        "without a plant every tick is a deadline tick ({} ticks)",
        without.len()
    );
    rig.start_plant(&[]);
    let restarted = now_ns();
    let first = wait_locked(&telemetry, restarted, "locked to the restarted plant");
    assert!(
        first.sample_stamp_ns >= restarted && first.sample_stamp_ns > before.sample_stamp_ns,
        "answers the new plant's samples (seq {} from 1 again, old plant was at {})",
        first.joint_seq,
        before.joint_seq
    );
    sleep_ms(1_000);
    let relocked: Vec<Telemetry> = telemetry
        .since(restarted)
        .into_iter()
        .filter(|t| t.tick > first.tick)
        .collect();
    let sample_ticks = relocked
        .iter()
        .filter(|t| t.tick_cause == tick_cause::SAMPLE)
        .count();
    assert!(
        sample_ticks * 2 > relocked.len(),
        "after the restart most ticks answer samples again: {sample_ticks} of {}",
        relocked.len()
    );
    let mut phases: Vec<i64> = relocked
        .iter()
        .filter(|t| t.tick_cause == tick_cause::SAMPLE)
        .map(|t| t.phase_ns)
        .collect();
    phases.sort_unstable();
    let median = phases[phases.len() / 2];
    assert!(
        (0..1_000_000).contains(&median),
        "locked: the median tick follows its sample within a period, got {median} ns"
    );
}
