//! `transport-bench`: servod's sample → command exchange, timed over two
//! transports between two processes — iceoryx2 (shared memory, what servod
//! uses) and a Unix domain socket — so the transport's share of the
//! end-to-end latency can be read as a ratio measured on one machine.
//!
//! One exchange: the initiator (the plant's role) stamps a `JointState` and a
//! `SensorSample` and sends them; the responder (the daemon's role, another
//! process) takes both and answers with a `JointVelocityCommand` echoing the
//! joint stamp; the initiator's latency is its receive time − that stamp
//! (a round trip). Exchanges run periodically at 1 kHz on absolute deadlines,
//! or back to back (flood). Both sides block in the kernel while waiting
//! (iceoryx2: event + `ppoll`; socket: blocking read), or spin (`--spin`).
//!
//! - `wire`: the payloads as socket bytes.
//! - `iox`, `uds`, `futex`: the transports behind `Initiator` / `Responder`
//!   (`futex`: a bare shared-memory mailbox, the wake-up floor to compare with).
//! - `run_initiator`, `run_responder`: the exchange loops.

pub mod futex;
pub mod iox;
pub mod uds;
pub mod wire;

use anyhow::Result;
use hdrhistogram::Histogram;
use serde::Serialize;
use shm_types::{JointState, JointVelocityCommand, SensorSample};
use std::time::{Duration, Instant};

/// Seq of the sample that tells the responder to exit.
pub const STOP_SEQ: u64 = u64::MAX;
/// Exchanges run before the measurement starts.
pub const WARMUP_EXCHANGES: u64 = 200;
/// Longest wait for one answer before it counts as lost.
pub const ANSWER_TIMEOUT: Duration = Duration::from_millis(200);

/// How a side waits for the other.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Wait {
    /// Block in the kernel (event descriptor / socket read).
    Block,
    /// Poll without sleeping (burns a core per process).
    Spin,
}

/// When exchanges start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pace {
    /// One exchange per absolute deadline of this period, ns.
    Periodic { period_ns: u64 },
    /// The next exchange as soon as the previous answer arrived.
    Flood,
}

/// The sample side of a transport.
pub trait Initiator {
    /// The responder is attached (it can receive what is sent now).
    fn peer_connected(&self) -> bool;
    fn send(&mut self, joint: &JointState, sensor: &SensorSample) -> Result<()>;
    /// The next command, or `None` after `timeout`.
    fn receive(&mut self, timeout: Duration) -> Result<Option<JointVelocityCommand>>;
}

/// The command side of a transport.
pub trait Responder {
    /// The next (joint, sensor) pair of one instant, or `None` after `timeout`.
    fn receive(&mut self, timeout: Duration) -> Result<Option<(JointState, SensorSample)>>;
    fn send(&mut self, command: &JointVelocityCommand) -> Result<()>;
}

pub use realtime::clock::{now_ns, sleep_until};

pub use realtime::stats::{new_histogram as histogram, Distribution};

/// What one run of the initiator measured.
pub struct Measured {
    pub round_trip: Histogram<u64>,
    pub exchanges: u64,
    /// Exchanges whose answer never came within `ANSWER_TIMEOUT`.
    pub lost: u64,
    /// Periodic: deadlines passed without an exchange.
    pub missed_deadlines: u64,
    pub elapsed_s: f64,
}

/// The command a responder computes from a sample: it echoes the stamps (and
/// sends a small, input-dependent velocity so nothing is optimized away).
pub fn answer(joint: &JointState, sensor: &SensorSample, seq: u64) -> JointVelocityCommand {
    let mut dq = [0.0; shm_types::MAX_JOINTS];
    for (d, q) in dq.iter_mut().zip(&joint.q) {
        *d = -0.5 * q;
    }
    JointVelocityCommand {
        seq,
        tick: seq,
        stamp_ns: now_ns(),
        dq,
        joint_seq: joint.seq,
        joint_stamp_ns: joint.stamp_ns,
        sensor_seq: sensor.seq,
        sensor_stamp_ns: sensor.stamp_ns,
        ..JointVelocityCommand::default()
    }
}

/// Serves samples until the stop sample, `idle` without any sample, or the
/// parent process is gone. Returns the number answered.
pub fn run_responder(r: &mut dyn Responder, idle: Duration) -> Result<u64> {
    let mut answered = 0;
    let mut last = Instant::now();
    loop {
        match r.receive(Duration::from_millis(100))? {
            Some((j, _)) if j.seq == STOP_SEQ => return Ok(answered),
            Some((j, s)) => {
                answered += 1;
                r.send(&answer(&j, &s, answered))?;
                last = Instant::now();
            }
            None => {
                // SAFETY: getppid has no preconditions.
                let orphaned = unsafe { libc::getppid() } == 1;
                if orphaned || last.elapsed() >= idle {
                    return Ok(answered);
                }
            }
        }
    }
}

/// A sample pair of the default scene sizes, stamped now with `seq`.
fn stamp(joint: &mut JointState, sensor: &mut SensorSample, seq: u64) {
    let now = now_ns();
    joint.seq = seq;
    joint.stamp_ns = now;
    sensor.seq = seq;
    sensor.joint_seq = seq;
    sensor.stamp_ns = now;
}

/// One exchange: send `seq`, wait for its answer. `Some(round trip ns)`, or
/// `None` when lost.
fn exchange(
    i: &mut dyn Initiator,
    joint: &mut JointState,
    sensor: &mut SensorSample,
    seq: u64,
) -> Result<Option<u64>> {
    stamp(joint, sensor, seq);
    i.send(joint, sensor)?;
    let deadline = Instant::now() + ANSWER_TIMEOUT;
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        match i.receive(left)? {
            Some(c) if c.joint_seq == seq => {
                return Ok(Some(now_ns().saturating_sub(c.joint_stamp_ns)));
            }
            // A late answer to an earlier, lost exchange.
            Some(_) => continue,
            None => return Ok(None),
        }
    }
}

/// Runs warm-up exchanges, then measures for `duration`.
pub fn run_initiator(i: &mut dyn Initiator, pace: Pace, duration: Duration) -> Result<Measured> {
    let mut joint = JointState {
        n_joints: 6,
        q: [0.1, -1.2, 2.7, 0.0, 1.0, 0.0, 0.0],
        ..JointState::default()
    };
    let mut sensor = SensorSample {
        n_points: 4,
        ..SensorSample::default()
    };
    let mut seq = 0;
    for _ in 0..WARMUP_EXCHANGES {
        seq += 1;
        exchange(i, &mut joint, &mut sensor, seq)?;
    }
    let mut out = Measured {
        round_trip: histogram(),
        exchanges: 0,
        lost: 0,
        missed_deadlines: 0,
        elapsed_s: 0.0,
    };
    let start = now_ns();
    let end = start + duration.as_nanos() as u64;
    let mut deadline = start;
    loop {
        if let Pace::Periodic { period_ns } = pace {
            deadline += period_ns;
            sleep_until(deadline);
        }
        if now_ns() >= end {
            break;
        }
        seq += 1;
        match exchange(i, &mut joint, &mut sensor, seq)? {
            Some(ns) => {
                out.round_trip.saturating_record(ns);
                out.exchanges += 1;
            }
            None => out.lost += 1,
        }
        if let Pace::Periodic { period_ns } = pace {
            while deadline + period_ns <= now_ns() {
                deadline += period_ns;
                out.missed_deadlines += 1;
            }
        }
    }
    out.elapsed_s = (now_ns() - start) as f64 * 1e-9;
    stamp(&mut joint, &mut sensor, STOP_SEQ);
    i.send(&joint, &sensor)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// An in-process loopback: what is sent is answered at once.
    struct Loopback {
        pending: VecDeque<JointVelocityCommand>,
        drop_every: u64,
        sent: u64,
    }

    impl Initiator for Loopback {
        fn peer_connected(&self) -> bool {
            true
        }
        fn send(&mut self, j: &JointState, s: &SensorSample) -> Result<()> {
            self.sent += 1;
            if self.drop_every == 0 || !self.sent.is_multiple_of(self.drop_every) {
                self.pending.push_back(answer(j, s, self.sent));
            }
            Ok(())
        }
        fn receive(&mut self, _: Duration) -> Result<Option<JointVelocityCommand>> {
            Ok(self.pending.pop_front())
        }
    }

    #[test]
    fn a_periodic_run_makes_one_exchange_per_millisecond() {
        let mut l = Loopback {
            pending: VecDeque::new(),
            drop_every: 0,
            sent: 0,
        };
        let m = run_initiator(
            &mut l,
            Pace::Periodic {
                period_ns: 1_000_000,
            },
            Duration::from_millis(100),
        )
        .expect("runs");
        let total = m.exchanges + m.missed_deadlines;
        assert!(
            (90..=100).contains(&total),
            "≈ 100 deadlines in 100 ms: {} exchanges, {} missed",
            m.exchanges,
            m.missed_deadlines
        );
        assert_eq!(m.lost, 0, "the loopback answers everything");
        assert_eq!(m.round_trip.len(), m.exchanges, "one latency per exchange");
    }

    #[test]
    fn an_unanswered_exchange_counts_as_lost() {
        let mut l = Loopback {
            pending: VecDeque::new(),
            drop_every: 5,
            sent: 0,
        };
        let m = run_initiator(&mut l, Pace::Flood, Duration::from_millis(20)).expect("runs");
        assert!(m.lost > 0, "every fifth sample is dropped");
        assert!(m.exchanges >= 4 * m.lost - 4, "the others are answered");
    }

    #[test]
    fn the_answer_echoes_the_joint_stamp() {
        let j = JointState {
            seq: 9,
            stamp_ns: 77,
            ..JointState::default()
        };
        let c = answer(&j, &SensorSample::default(), 3);
        assert_eq!(
            (c.joint_seq, c.joint_stamp_ns, c.seq),
            (9, 77, 3),
            "echoed stamps"
        );
    }
}
