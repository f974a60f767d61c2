//! The loop locked to the plant's cycle: a tick runs when the plant's
//! samples of an instant have arrived, with servod's own absolute deadline
//! as the fallback.
//!
//! The plant publishes its joint and camera samples, then notifies
//! `sample_event`. The loop waits on that event's socket with `ppoll` until
//! its deadline (nothing allocates: no WaitSet, one `pollfd` on the stack),
//! or, with [`SampleWait::Spin`], busy-polls the joint subscriber, or, with
//! [`SampleWait::Hybrid`], waits on the event until shortly before the next
//! sample is due and busy-polls only across that instant (a wake-up from the
//! event costs tens of µs on a VM; a short spin costs a few % of a core).
//! Then:
//!
//! - a joint sample newer than the last one answered (by stamp, so a
//!   restarted plant whose seqs begin again at 1 is followed at once) starts
//!   the tick: it answers that sample, with the camera sample of the same
//!   instant when it came. The next deadline is the sample's stamp plus one
//!   period plus the slack ([`LockConfig::slack_ns`]): the next sample is
//!   expected a period after this one, and only a late one is not waited for;
//! - no new sample by the deadline: the tick runs on time with the samples
//!   held, exactly as the clock-driven loop would (the controller's age
//!   check gives zero velocity and a stale fault once `max_sample_age_ns`
//!   has passed), and the next deadline is one period later on the loop's
//!   own grid. A plant that stops publishing so leaves the loop at its own
//!   rate; its first new sample locks it again.
//!
//! Each tick records its cause (`tick_cause`), the mode (`timing_mode`) and
//! its phase (`phase_ns`: wake-up minus the joint sample's stamp) in
//! telemetry and status. Wake jitter is the wake-up minus what the tick
//! woke for: the deadline, or the sample's stamp.

use super::{record_tick, serve_requests, LoopConfig, TickState};
use crate::controller::Controller;
use crate::io::{publish, Ports};
use anyhow::{Context, Result};
use core::sync::atomic::{AtomicBool, Ordering};
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::*;
use realtime::clock::{now_ns, wait_readable, WaitStrategy};
use shm_types::services::qos;
use shm_types::{tick_cause, timing_mode, JointState, ServiceNames};

type Ipc = ipc::Service;

/// How the loop is timed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Timing {
    /// Own absolute deadlines, at any phase to the plant.
    #[default]
    Clock,
    /// Locked to the plant's samples, deadline as fallback.
    Locked(SampleWait),
}

/// How a locked loop waits for the plant's samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SampleWait {
    /// `ppoll` on the socket of the `sample_event` listener.
    #[default]
    Event,
    /// Busy-poll the joint subscriber (burns a core; for an isolated CPU).
    Spin,
    /// Wait on the event, but busy-poll from `window_ns` before the instant
    /// the next sample is due (a period after the last one) until
    /// `window_ns` after it; back to the event when the sample is later.
    Hybrid { window_ns: u64 },
}

/// Spin window of `hybrid` without `:US`, ns: about twice the event
/// wake-up of the 2-core VM measured in BENCHMARKS.md.
pub const DEFAULT_HYBRID_WINDOW_NS: u64 = 50_000;

impl SampleWait {
    /// Parses `event`, `spin`, `hybrid` or `hybrid:US` (US ≥ 1).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "event" => Some(Self::Event),
            "spin" => Some(Self::Spin),
            "hybrid" => Some(Self::Hybrid {
                window_ns: DEFAULT_HYBRID_WINDOW_NS,
            }),
            _ => {
                let us: u64 = s.strip_prefix("hybrid:")?.parse().ok()?;
                let window_ns = us.checked_mul(1000).filter(|&ns| ns > 0)?;
                Some(Self::Hybrid { window_ns })
            }
        }
    }
}

impl Timing {
    /// The names `--timing` accepts.
    pub const NAMES: [&'static str; 2] = ["clock", "locked"];
    /// The names `--sample-wait` accepts.
    pub const WAITS: [&'static str; 3] = ["event", "spin", "hybrid[:US]"];

    /// Parses `--timing` and `--sample-wait` (the wait matters only when locked).
    pub fn parse(timing: &str, wait: &str) -> Option<Self> {
        let wait = SampleWait::parse(wait)?;
        match timing {
            "clock" => Some(Self::Clock),
            "locked" => Some(Self::Locked(wait)),
            _ => None,
        }
    }

    /// `shm_types::timing_mode` code of this timing (lockstep is apart).
    pub fn code(self) -> u32 {
        match self {
            Self::Clock => timing_mode::CLOCK,
            Self::Locked(SampleWait::Event) => timing_mode::LOCKED,
            Self::Locked(SampleWait::Spin) => timing_mode::LOCKED_SPIN,
            Self::Locked(SampleWait::Hybrid { .. }) => timing_mode::LOCKED_HYBRID,
        }
    }
}

/// Settings of a locked loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LockConfig {
    pub wait: SampleWait,
    /// How long after the expected instant of the next sample the fallback
    /// deadline falls, ns (default: half a period).
    pub slack_ns: u64,
}

/// Timing counters the status reports (kept by the loop in the controller).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct TimingStatus {
    pub mode: u32,
    pub phase_ns: i64,
    pub sample_ticks: u64,
    pub deadline_ticks: u64,
}

/// The event ports of the loop: the plant's `sample_event` (listened to
/// when locked) and `command_event` (notified after every command, so the
/// plant can apply it on arrival, in every timing mode).
pub struct Events {
    samples: Listener<Ipc>,
    commands: Notifier<Ipc>,
}

fn open_event(
    node: &Node<Ipc>,
    name: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Ipc>> {
    let service: ServiceName = name
        .try_into()
        .with_context(|| format!("service name {name}"))?;
    node.service_builder(&service)
        .event()
        .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
        .max_listeners(qos::EVENT_MAX_LISTENERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .with_context(|| format!("cannot open event service {name}"))
}

impl Events {
    pub fn open(node: &Node<Ipc>, names: &ServiceNames) -> Result<Self> {
        let samples = open_event(node, &names.sample_event)?
            .listener_builder()
            .create()
            .context("sample_event listener")?;
        let commands = open_event(node, &names.command_event)?
            .notifier_builder()
            .create()
            .context("command_event notifier")?;
        Ok(Self { samples, commands })
    }

    /// Tells the plant a command was published (a failure only delays the
    /// command to the plant's next cycle, where it drains its subscriber).
    pub fn command_published(&self) {
        let _ = self.commands.notify();
    }

    /// Waits until the sample event fires or `deadline_ns` passes, then
    /// consumes the notifications. Allocates nothing.
    fn wait_sample_event(&self, deadline_ns: u64) {
        let now = now_ns();
        if now < deadline_ns {
            // SAFETY: the descriptor belongs to the listener, which outlives this call.
            let fd = unsafe { self.samples.file_descriptor().native_handle() };
            let left = core::time::Duration::from_nanos(deadline_ns - now);
            if !wait_readable(fd, left) {
                // ppoll failed (should not happen): keep the deadline.
                WaitStrategy::Sleep.wait(deadline_ns);
            }
        }
        let _ = self.samples.try_wait(|_| {});
    }
}

/// Why a locked tick runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    /// A joint sample newer than the last one answered (its stamp).
    Sample(u64),
    /// The fallback deadline passed without one.
    Deadline,
}

/// Whether `joint` is a sample the loop has not answered yet.
fn is_new(joint: Option<&JointState>, answered_stamp_ns: u64) -> Option<u64> {
    joint
        .map(|j| j.stamp_ns)
        .filter(|&stamp| stamp > answered_stamp_ns)
}

/// Drains both subscribers (joints first; the plant sends the camera sample
/// after the joint sample of its instant); returns the read time.
fn drain_samples(ports: &Ports, st: &mut TickState) -> u64 {
    crate::io::drain(&ports.joint, &mut st.latest.joint);
    crate::io::drain(&ports.sensor, &mut st.latest.sensor);
    now_ns()
}

/// Whether the held camera sample was taken with the held joint sample.
fn pair_complete(st: &TickState) -> bool {
    match (&st.latest.joint, &st.latest.sensor) {
        (Some(j), Some(s)) => s.joint_seq == j.seq,
        _ => false,
    }
}

/// What the wait does now: block on the event until an instant, or poll.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Step {
    /// `ppoll` the event until this instant (the deadline or a spin window's start).
    Block(u64),
    /// Poll the subscribers once, without sleeping.
    Poll,
}

/// The wait step of `wait` at `now_ns`. `expected_ns` is the instant the
/// next sample is due (none before the first sample or after a fallback).
fn step(wait: SampleWait, now_ns: u64, expected_ns: Option<u64>, deadline_ns: u64) -> Step {
    match (wait, expected_ns) {
        (SampleWait::Event, _) | (SampleWait::Hybrid { .. }, None) => Step::Block(deadline_ns),
        (SampleWait::Spin, _) => Step::Poll,
        (SampleWait::Hybrid { window_ns }, Some(due)) => {
            let from = due.saturating_sub(window_ns);
            let until = due.saturating_add(window_ns).min(deadline_ns);
            if now_ns < from {
                Step::Block(from)
            } else if now_ns < until {
                Step::Poll
            } else {
                Step::Block(deadline_ns)
            }
        }
    }
}

/// Waits for the next tick: a new sample, or `deadline_ns`. Returns the
/// cause and the time the samples were read.
fn wait_for_tick(
    wait: SampleWait,
    events: &Events,
    ports: &Ports,
    st: &mut TickState,
    answered_stamp_ns: u64,
    expected_ns: Option<u64>,
    deadline_ns: u64,
) -> (Cause, u64) {
    loop {
        let s = step(wait, now_ns(), expected_ns, deadline_ns);
        if let Step::Block(until) = s {
            events.wait_sample_event(until);
        }
        let read = drain_samples(ports, st);
        if let Some(stamp) = is_new(st.latest.joint.as_ref(), answered_stamp_ns) {
            // The event follows both samples of an instant: woken by it (not
            // by the end of a block before a spin window), take the sample
            // as it is. Polling may see the joint sample alone: wait for its
            // camera sample, up to the deadline.
            let woken = match s {
                Step::Block(until) => until == deadline_ns || read < until,
                Step::Poll => false,
            };
            if woken || pair_complete(st) || read >= deadline_ns {
                return (Cause::Sample(stamp), read);
            }
        } else if read >= deadline_ns {
            return (Cause::Deadline, read);
        }
        if s == Step::Poll {
            core::hint::spin_loop();
        }
    }
}

/// Runs the locked loop until `stop` is set.
pub(super) fn run_locked(
    ctl: &mut Controller,
    ports: &Ports,
    cfg: &LoopConfig,
    lock: LockConfig,
    stop: &AtomicBool,
    st: &mut TickState,
) {
    let events = &ports.events;
    let period = cfg.period_ns;
    let mode = Timing::Locked(lock.wait).code();
    ctl.timing.mode = mode;
    let mut deadline = now_ns() + period;
    let mut answered_stamp = 0;
    // When the next sample is due: a period after the last one answered.
    let mut expected = None;
    while !stop.load(Ordering::Relaxed) {
        let (cause, read) = wait_for_tick(
            lock.wait,
            events,
            ports,
            st,
            answered_stamp,
            expected,
            deadline,
        );
        let wake = read;
        let t0 = now_ns();
        ctl.step(wake, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns() - t0;
        let (published, ok) = publish_command(ctl, ports);
        st.failed_sends += !ok as u64;
        serve_requests(ctl, ports, st);
        let end = now_ns();
        let (trigger, next) = match cause {
            Cause::Sample(stamp) => {
                answered_stamp = stamp;
                expected = Some(stamp + period);
                ctl.timing.sample_ticks += 1;
                (stamp, stamp + period + lock.slack_ns)
            }
            Cause::Deadline => {
                expected = None;
                ctl.timing.deadline_ticks += 1;
                (deadline, deadline + period)
            }
        };
        let missed = end > next;
        ctl.record_timing(compute, end - wake, wake as i64 - trigger as i64, missed);
        let joint_cause = match cause {
            Cause::Sample(_) => tick_cause::SAMPLE,
            Cause::Deadline => tick_cause::DEADLINE,
        };
        note_tick(ctl, st, mode, joint_cause, wake, read, published);
        record_tick(ctl, st, wake);
        st.failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
        deadline = next;
        // An overrun keeps the grid: skip the deadlines already past.
        while deadline + period <= now_ns() {
            deadline += period;
            ctl.counters.missed_deadlines += 1;
        }
    }
}

/// Publishes the tick's command stamped with its publication time, then
/// notifies the plant. Returns the stamp and whether the send worked.
pub(super) fn publish_command(ctl: &Controller, ports: &Ports) -> (u64, bool) {
    let mut cmd = ctl.command;
    cmd.stamp_ns = now_ns();
    let ok = publish(&ports.command, &cmd);
    ports.events.command_published();
    (cmd.stamp_ns, ok)
}

/// Writes the tick's timing fields into telemetry and the status counters.
pub(super) fn note_tick(
    ctl: &mut Controller,
    st: &TickState,
    mode: u32,
    cause: u32,
    wake_ns: u64,
    read_ns: u64,
    published_ns: u64,
) {
    let (seq, stamp) = st
        .latest
        .joint
        .as_ref()
        .map_or((0, 0), |j| (j.seq, j.stamp_ns));
    let phase = if stamp == 0 {
        0
    } else {
        wake_ns as i64 - stamp as i64
    };
    ctl.timing.phase_ns = phase;
    let t = &mut ctl.telemetry;
    t.timing_mode = mode;
    t.tick_cause = cause;
    t.joint_seq = seq;
    t.sample_stamp_ns = stamp;
    t.sample_read_ns = read_ns;
    t.command_published_ns = published_ns;
    t.phase_ns = phase;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn timing_names_parse_and_unknown_ones_are_refused() {
        assert_eq!(Timing::parse("clock", "event"), Some(Timing::Clock));
        assert_eq!(
            Timing::parse("locked", "event"),
            Some(Timing::Locked(SampleWait::Event))
        );
        assert_eq!(
            Timing::parse("locked", "spin"),
            Some(Timing::Locked(SampleWait::Spin))
        );
        assert_eq!(
            Timing::parse("locked", "hybrid"),
            Some(Timing::Locked(SampleWait::Hybrid {
                window_ns: DEFAULT_HYBRID_WINDOW_NS
            }))
        );
        assert_eq!(
            Timing::parse("locked", "hybrid:30"),
            Some(Timing::Locked(SampleWait::Hybrid { window_ns: 30_000 })),
            "a window in µs"
        );
        assert_eq!(Timing::parse("pll", "event"), None, "unknown timing");
        assert_eq!(Timing::parse("locked", "futex"), None, "unknown wait");
        for bad in [
            "hybrid:0",
            "hybrid:-5",
            "hybrid:",
            "hybrid:1e3",
            "hybrid:99999999999999999",
        ] {
            assert_eq!(Timing::parse("locked", bad), None, "{bad} refused");
        }
        assert_eq!(
            Timing::Locked(SampleWait::Spin).code(),
            timing_mode::LOCKED_SPIN,
            "spin has its own code"
        );
    }

    #[test]
    fn hybrid_blocks_until_the_window_polls_across_the_due_instant_then_blocks_again() {
        let h = SampleWait::Hybrid { window_ns: 50 };
        let (due, deadline) = (1_000, 1_500);
        assert_eq!(
            step(h, 0, Some(due), deadline),
            Step::Block(950),
            "before the window"
        );
        assert_eq!(
            step(h, 950, Some(due), deadline),
            Step::Poll,
            "window opens"
        );
        assert_eq!(
            step(h, 1_049, Some(due), deadline),
            Step::Poll,
            "window still open"
        );
        assert_eq!(
            step(h, 1_050, Some(due), deadline),
            Step::Block(deadline),
            "a late sample is waited for on the event"
        );
        assert_eq!(
            step(h, 0, None, deadline),
            Step::Block(deadline),
            "nothing due (first sample, after a fallback): the event alone"
        );
        assert_eq!(step(h, 1_020, Some(1_480), 1_500), Step::Block(1_430));
        assert_eq!(
            step(h, 1_499, Some(1_480), 1_500),
            Step::Poll,
            "the window ends at the deadline at the latest"
        );
        assert_eq!(
            step(SampleWait::Event, 990, Some(due), deadline),
            Step::Block(deadline),
            "event mode never polls"
        );
        assert_eq!(
            step(SampleWait::Spin, 0, None, deadline),
            Step::Poll,
            "spin always polls"
        );
    }

    #[test]
    fn a_sample_is_new_only_when_stamped_after_the_last_answered_one() {
        let j = |stamp_ns| JointState {
            stamp_ns,
            ..JointState::default()
        };
        assert_eq!(is_new(None, 0), None, "no sample");
        assert_eq!(is_new(Some(&j(5)), 0), Some(5), "first sample");
        assert_eq!(is_new(Some(&j(5)), 5), None, "answered already");
        assert_eq!(
            is_new(Some(&j(9)), 5),
            Some(9),
            "a restarted plant (seq from 1 again) has a later stamp"
        );
    }
}
