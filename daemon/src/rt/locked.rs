//! The loop locked to the plant's cycle, on servod's own schedule: the
//! plant's samples may move a tick within its window, never out of it.
//!
//! # The schedule
//!
//! servod keeps a grid of deadlines on its own monotonic clock, one per
//! period ([`Schedule`]). Tick k runs in its window
//!
//! ```text
//!   [ max(deadline_k − period, previous tick + period/2) , deadline_k ]
//! ```
//!
//! at the first new sample seen inside the window, or at `deadline_k` when
//! none came. A sample seen before the window opens (a plant catching up
//! after a stall, a second publisher) is taken when it opens. One tick per
//! slot: the rate is the grid's. After a tick on a sample the grid's phase
//! is nudged so that samples fall [`LockConfig::slack_ns`] before the
//! deadline (half a period by default), by at most [`MAX_SLEW_DIVISOR`]th of
//! a period per tick: the rate over any second stays within 0.5 % (plus the
//! two ticks at the ends of the second) of the nominal one, whatever the
//! samples do.
//!
//! A sample's stamp never times a tick: the arrival (servod's clock when
//! it first saw the sample) does. A sample only locks the tick when its
//! stamp is plausible: not later than the read by more than
//! `shm_types::MAX_STAMP_AHEAD_NS` (else `stamp-future`), not older than
//! `max_sample_age_ns` (else `joint-stale`); such samples reach the
//! controller, which refuses them, and the tick runs at its deadline.
//!
//! # The waits
//!
//! The plant publishes its joint and camera samples, then notifies
//! `sample_event`. The loop waits on that event's socket with `ppoll` until
//! its deadline (nothing allocates: no WaitSet, one `pollfd` on the stack),
//! or, with [`SampleWait::Spin`], sleeps until the tick's window opens and
//! busy-polls the joint subscriber inside it (while no sample is due,
//! before the first one or when none can lock, it waits on the event), or, with
//! [`SampleWait::Hybrid`], waits on the event until shortly before the next
//! sample is due and busy-polls only across that instant (a wake-up from the
//! event costs tens of µs on a VM; a short spin costs a few % of a core).
//! A joint sample seen by polling waits for its camera sample (same
//! `joint_seq`) up to the deadline, unless the camera runs at its own rate
//! (its samples state `frame_period_ns`).
//!
//! Each tick records its cause (`tick_cause`), the mode (`timing_mode`) and
//! its phase (`phase_ns`: wake-up minus the joint sample's stamp, for
//! people; never used by the loop) in telemetry and status. Wake jitter is
//! the wake-up minus what the tick woke for: the deadline, or the sample's
//! arrival. Missed deadlines are counted on the grid: a tick that ended
//! after the next deadline, and every slot skipped after an overrun.

use super::events::Events;
use super::tick::{record_tick, serve_requests, LoopConfig, TickState};
use super::timing::{LockConfig, SampleWait};
use crate::controller::Controller;
use crate::io::{publish, Ports};
use core::sync::atomic::{AtomicBool, Ordering};
use realtime::clock::{now_ns, WaitStrategy};
use shm_types::{tick_cause, JointState};

/// A grid correction is at most this fraction of a period per tick (0.5 %).
pub const MAX_SLEW_DIVISOR: u64 = 200;

/// The phase error is corrected by this fraction per tick (before the slew
/// limit): about 8 ticks to settle once within the slew limit.
const PHASE_GAIN_DIVISOR: i64 = 8;

/// servod's own grid of deadlines for a locked loop (see the module docs).
/// Pure arithmetic on servod's clock, unit-tested below.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schedule {
    period_ns: u64,
    /// Where a sample should fall: this long before the deadline.
    lead_ns: u64,
    /// The latest instant the next tick may run.
    deadline_ns: u64,
    /// Wake-up of the previous tick.
    last_tick_ns: Option<u64>,
    /// Whether the last tick ran on a sample (the next one is then expected).
    locked: bool,
}

impl Schedule {
    /// A grid whose first deadline is a period after `now_ns`; `lead_ns` < `period_ns`.
    pub fn new(now_ns: u64, period_ns: u64, lead_ns: u64) -> Self {
        Self {
            period_ns,
            lead_ns: lead_ns.min(period_ns.saturating_sub(1)),
            deadline_ns: now_ns + period_ns,
            last_tick_ns: None,
            locked: false,
        }
    }

    pub fn deadline_ns(&self) -> u64 {
        self.deadline_ns
    }

    /// The earliest instant the next tick may run: its slot opens a period
    /// before its deadline, and never less than half a period after the
    /// previous tick.
    pub fn earliest_ns(&self) -> u64 {
        let slot = self.deadline_ns.saturating_sub(self.period_ns);
        match self.last_tick_ns {
            Some(t) => slot.max(t + self.period_ns / 2),
            None => slot,
        }
    }

    /// When the next sample is due (after a tick on a sample), for the hybrid wait.
    pub fn expected_ns(&self) -> Option<u64> {
        self.locked
            .then(|| self.deadline_ns.saturating_sub(self.lead_ns))
    }

    /// After a tick that woke at `tick_ns`: on a sample first seen at
    /// `arrival_ns`, or at its deadline (`None`). The next deadline is one
    /// period later, corrected by at most a period / [`MAX_SLEW_DIVISOR`]
    /// towards samples `lead_ns` before it.
    pub fn advance(&mut self, tick_ns: u64, arrival_ns: Option<u64>) {
        self.last_tick_ns = Some(tick_ns);
        self.locked = arrival_ns.is_some();
        let max = (self.period_ns / MAX_SLEW_DIVISOR) as i64;
        let step = arrival_ns.map_or(0, |a| {
            let lead = self.deadline_ns as i64 - a as i64;
            // Positive: the sample came earlier than wanted, so the grid
            // moves earlier (a shorter step), and conversely.
            let error = lead - self.lead_ns as i64;
            (-error / PHASE_GAIN_DIVISOR).clamp(-max, max)
        });
        self.deadline_ns = (self.deadline_ns as i64 + self.period_ns as i64 + step) as u64;
    }

    /// After an overrun, skips the deadlines already past so the grid is
    /// kept; returns how many were skipped (each a missed deadline).
    pub fn skip_past(&mut self, now_ns: u64) -> u64 {
        let mut skipped = 0;
        while self.deadline_ns + self.period_ns <= now_ns {
            self.deadline_ns += self.period_ns;
            skipped += 1;
        }
        if skipped > 0 {
            self.locked = false;
        }
        skipped
    }
}

/// Why a locked tick runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Cause {
    /// A new joint sample, first seen at this instant.
    Sample(u64),
    /// The deadline passed without one.
    Deadline,
}

/// Whether a joint sample may lock the tick: its stamp neither later than
/// the read by more than `MAX_STAMP_AHEAD_NS` nor older than `max_age_ns`.
/// (The controller refuses the other samples; the tick keeps its deadline.)
fn may_lock(j: &JointState, read_ns: u64, max_age_ns: u64) -> bool {
    j.stamp_ns <= read_ns.saturating_add(shm_types::MAX_STAMP_AHEAD_NS)
        && read_ns.saturating_sub(j.stamp_ns) <= max_age_ns
}

/// Drains both subscribers, joints first (a camera sample the plant sent
/// before its joint sample is then already in the queue; one sent after it
/// is drained in the next pass, `pair_complete` waits for it); returns the
/// read time and how many joint samples arrived.
fn drain_samples(ports: &Ports, st: &mut TickState, window_ns: u64) -> (u64, u32) {
    let now = now_ns();
    let n = super::tick::drain_joint(ports, &mut st.latest, now, window_ns);
    super::tick::drain_sensor(ports, &mut st.latest, now, window_ns);
    (now_ns(), n)
}

/// Whether the held camera sample was taken with the held joint sample,
/// or comes from a camera of its own rate (`frame_period_ns` > 0), which
/// no joint sample waits for: the controller pairs it with its history.
fn pair_complete(st: &TickState) -> bool {
    match (&st.latest.joint, &st.latest.sensor) {
        (Some(j), Some(s)) => s.joint_seq == j.seq || s.frame_period_ns > 0,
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
    /// Sleep on the clock until this instant (the spin before its window).
    Sleep(u64),
}

/// The wait step of `wait` at `now_ns`. `expected_ns` is the instant the
/// next sample is due (none before the first sample or after a fallback);
/// the window of the tick is `[earliest_ns, deadline_ns]`.
fn step(wait: SampleWait, now_ns: u64, expected_ns: Option<u64>, window: (u64, u64)) -> Step {
    let (earliest_ns, deadline_ns) = window;
    match (wait, expected_ns) {
        (SampleWait::Event, _) | (SampleWait::Hybrid { .. }, None) => Step::Block(deadline_ns),
        // Before the window no sample can lock the tick: the spin sleeps
        // there. This also keeps a SCHED_FIFO spinner well under the
        // kernel's real-time throttle (95 % of each second by default),
        // which would otherwise stop it for 50 ms of every second.
        (SampleWait::Spin, _) if now_ns < earliest_ns => Step::Sleep(earliest_ns),
        // Not locked (the first sample, or samples that cannot lock a tick:
        // a wrong stamp): nothing is due, so the spin waits on the event as
        // the event wait does instead of burning the whole period.
        (SampleWait::Spin, None) => Step::Block(deadline_ns),
        (SampleWait::Spin, Some(_)) => Step::Poll,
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

/// A new joint sample waiting for its tick: when it was first seen, and
/// whether the tick may take it now (its camera sample is in, or the event
/// that follows both woke the loop).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Pending {
    arrival_ns: u64,
    ready: bool,
}

/// Waits for the next tick: the first new, plausibly stamped sample inside
/// the schedule's window, or its deadline. Returns the cause and the time
/// the samples were last read.
fn wait_for_tick(
    wait: SampleWait,
    events: &Events,
    ports: &Ports,
    st: &mut TickState,
    sched: &Schedule,
    max_age_ns: u64,
) -> (Cause, u64) {
    let (earliest, deadline) = (sched.earliest_ns(), sched.deadline_ns());
    let mut pending: Option<Pending> = None;
    loop {
        let now = now_ns();
        let s = match pending {
            // A sample came before the window opened: sleep until it opens
            // (not on the event, which the sample has already fired).
            Some(p) if p.ready && now < earliest => {
                WaitStrategy::Sleep.wait(earliest);
                Step::Poll
            }
            _ => step(wait, now, sched.expected_ns(), (earliest, deadline)),
        };
        match s {
            Step::Block(until) => events.wait_sample_event(until),
            Step::Sleep(until) => {
                WaitStrategy::Sleep.wait(until);
            }
            Step::Poll => {}
        }
        let (read, n) = drain_samples(ports, st, max_age_ns);
        let lockable = st
            .latest
            .joint
            .as_ref()
            .is_some_and(|j| may_lock(j, read, max_age_ns));
        if n > 0 {
            // The event follows both samples of an instant: woken by it (not
            // by the end of a block before a spin window), take the sample
            // as it is; polling may see the joint sample alone.
            let woken = match s {
                Step::Block(until) => until == deadline || read < until,
                Step::Poll | Step::Sleep(_) => false,
            };
            pending = lockable.then(|| Pending {
                arrival_ns: pending.map_or(read, |p| p.arrival_ns),
                ready: woken || pair_complete(st),
            });
        } else if let Some(p) = pending.as_mut() {
            p.ready |= pair_complete(st);
        }
        match pending {
            Some(p) if read >= earliest && (p.ready || read >= deadline) => {
                return (Cause::Sample(p.arrival_ns), read);
            }
            _ if read >= deadline => return (Cause::Deadline, read),
            _ => {}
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
    let mode = super::timing::Timing::Locked(lock.wait).code();
    ctl.timing.mode = mode;
    let max_age = ctl.config.max_sample_age_ns;
    let mut sched = Schedule::new(now_ns(), period, lock.slack_ns);
    while !stop.load(Ordering::Relaxed) {
        let (cause, read) = wait_for_tick(lock.wait, events, ports, st, &sched, max_age);
        let wake = read;
        let deadline = sched.deadline_ns();
        st.latest.set_source_fault(ctl, wake);
        let t0 = now_ns();
        ctl.step(wake, st.latest.joint.as_ref(), st.latest.sensor.as_ref());
        let compute = now_ns() - t0;
        let (published, ok) = publish_command(ctl, ports, read);
        st.failed_sends += !ok as u64;
        serve_requests(ctl, ports, st);
        let end = now_ns();
        let (trigger, arrival, joint_cause) = match cause {
            Cause::Sample(arrival) => {
                ctl.timing.sample_ticks += 1;
                (arrival, Some(arrival), tick_cause::SAMPLE)
            }
            Cause::Deadline => {
                ctl.timing.deadline_ticks += 1;
                (deadline, None, tick_cause::DEADLINE)
            }
        };
        sched.advance(wake, arrival);
        let missed = end > sched.deadline_ns();
        ctl.record_timing(compute, end - wake, wake as i64 - trigger as i64, missed);
        note_tick(ctl, st, mode, joint_cause, wake, read, published);
        record_tick(ctl, st, wake);
        st.failed_sends += !publish(&ports.telemetry, &ctl.telemetry) as u64;
        ctl.counters.missed_deadlines += sched.skip_past(now_ns());
    }
}

/// Publishes the tick's command stamped with its publication time, then
/// notifies the plant. Returns the stamp and whether the send worked.
pub(super) fn publish_command(ctl: &Controller, ports: &Ports, read_ns: u64) -> (u64, bool) {
    let mut cmd = ctl.command;
    cmd.stamp_ns = now_ns();
    // A command computed on samples that are stale by now (servod was
    // stopped or preempted between the read and here) is never sent: it
    // goes out as zero, `joint-stale`.
    if cmd.stamp_ns.saturating_sub(read_ns) > ctl.config.max_sample_age_ns {
        cmd.dq = [0.0; shm_types::MAX_JOINTS];
        cmd.fault |= shm_types::fault::JOINT_STALE;
    }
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
    fn hybrid_blocks_until_the_window_polls_across_the_due_instant_then_blocks_again() {
        let h = SampleWait::Hybrid { window_ns: 50 };
        let (due, window) = (1_000, (500, 1_500));
        let deadline = window.1;
        assert_eq!(
            step(h, 0, Some(due), window),
            Step::Block(950),
            "before the window"
        );
        assert_eq!(step(h, 950, Some(due), window), Step::Poll, "window opens");
        assert_eq!(
            step(h, 1_049, Some(due), window),
            Step::Poll,
            "window still open"
        );
        assert_eq!(
            step(h, 1_050, Some(due), window),
            Step::Block(deadline),
            "a late sample is waited for on the event"
        );
        assert_eq!(
            step(h, 0, None, window),
            Step::Block(deadline),
            "nothing due (first sample, after a fallback): the event alone"
        );
        assert_eq!(step(h, 1_020, Some(1_480), window), Step::Block(1_430));
        assert_eq!(
            step(h, 1_499, Some(1_480), window),
            Step::Poll,
            "the window ends at the deadline at the latest"
        );
        assert_eq!(
            step(SampleWait::Event, 990, Some(due), window),
            Step::Block(deadline),
            "event mode never polls"
        );
        assert_eq!(
            step(SampleWait::Spin, 0, None, window),
            Step::Sleep(500),
            "spin sleeps until the window opens"
        );
        assert_eq!(
            step(SampleWait::Spin, 500, Some(due), window),
            Step::Poll,
            "spin polls throughout its window when a sample is due"
        );
        assert_eq!(
            step(SampleWait::Spin, 500, None, window),
            Step::Block(deadline),
            "with none due it waits on the event"
        );
    }

    const P: u64 = 1_000_000;

    /// Ticks of a schedule driven by samples arriving at `arrivals` (ns, in
    /// order; each taken at max(arrival, earliest) when before the deadline),
    /// until `end_ns`.
    fn ticks_with(arrivals: &[u64], end_ns: u64) -> Vec<u64> {
        let mut s = Schedule::new(0, P, P / 2);
        let mut next = arrivals.iter().copied().peekable();
        let mut ticks = Vec::new();
        while s.deadline_ns() < end_ns {
            let (earliest, deadline) = (s.earliest_ns(), s.deadline_ns());
            // The newest sample seen by the deadline locks the tick.
            let mut seen = None;
            while let Some(&a) = next.peek() {
                if a > deadline {
                    break;
                }
                seen = Some(a);
                next.next();
                if a >= earliest {
                    break;
                }
            }
            let (tick, arrival) = match seen {
                Some(a) => (a.max(earliest), Some(a)),
                None => (deadline, None),
            };
            assert!(tick <= deadline, "never later than the deadline");
            if let Some(&last) = ticks.last() {
                assert!(
                    tick >= last + P / 2,
                    "never earlier than half a period after the last"
                );
            }
            ticks.push(tick);
            s.advance(tick, arrival);
        }
        ticks
    }

    fn per_second(ticks: &[u64], from_ns: u64) -> usize {
        ticks
            .iter()
            .filter(|&&t| t >= from_ns && t < from_ns + 1_000_000_000)
            .count()
    }

    #[test]
    fn without_samples_the_schedule_ticks_once_per_period_on_its_deadlines() {
        let t = ticks_with(&[], 2_000_000_000);
        assert_eq!(per_second(&t, 500_000_000), 1000, "1 kHz on the grid");
        assert!(
            t.windows(2).all(|w| w[1] - w[0] == P),
            "exactly one period apart"
        );
    }

    #[test]
    fn a_plant_at_any_phase_is_locked_on_within_the_slew_limit_at_the_nominal_rate() {
        // A plant 0.9 period after servod's grid: the grid walks to it.
        let arrivals: Vec<u64> = (1..3000).map(|k| k * P + 900_000).collect();
        let t = ticks_with(&arrivals, 3_000_000_000);
        let last = *t.last().unwrap();
        assert!(
            arrivals.contains(&last),
            "the last tick is on a sample's arrival"
        );
        for second in [0, 1_000_000_000, 1_500_000_000] {
            let n = per_second(&t, second);
            assert!(
                (990..=1010).contains(&n),
                "{n} ticks in the second from {second} ns"
            );
        }
    }

    #[test]
    fn a_burst_a_spammer_or_two_publishers_cannot_change_the_rate_by_more_than_one_percent() {
        // A catch-up burst: 50 ms silent, then 50 samples at once, then on time.
        let mut burst: Vec<u64> = (1..500).map(|k| k * P + 300_000).collect();
        burst.extend((0..50).map(|i| 550 * P + i));
        burst.extend((600..3000).map(|k| k * P + 300_000));
        // A spammer: a sample every 10 µs.
        let spam: Vec<u64> = (1..300_000).map(|k| k * 10_000).collect();
        // Two plants half a period apart.
        let mut two: Vec<u64> = (1..3000)
            .flat_map(|k| [k * P + 100_000, k * P + 600_000])
            .collect();
        two.sort_unstable();
        for (name, arrivals) in [("burst", burst), ("spam", spam), ("two publishers", two)] {
            let t = ticks_with(&arrivals, 3_000_000_000);
            for from in (0..=1_900_000_000).step_by(100_000_000) {
                let n = per_second(&t, from);
                assert!(
                    (990..=1010).contains(&n),
                    "{name}: {n} ticks in the second from {from} ns"
                );
            }
        }
    }

    #[test]
    fn only_a_plausibly_stamped_sample_may_lock_the_tick() {
        let j = |stamp_ns| JointState {
            stamp_ns,
            ..JointState::default()
        };
        let (read, age) = (10_000_000_000, 20_000_000);
        assert!(may_lock(&j(read - 300_000), read, age), "a fresh sample");
        assert!(
            may_lock(&j(read + shm_types::MAX_STAMP_AHEAD_NS), read, age),
            "within the stated tolerance"
        );
        assert!(!may_lock(&j(read + 15_000_000), read, age), "15 ms ahead");
        assert!(
            !may_lock(&j(read + 10_000_000_000), read, age),
            "10 s ahead"
        );
        assert!(
            !may_lock(&j(read - 10_000_000_000 + 1), read, age),
            "10 s old"
        );
    }
}
