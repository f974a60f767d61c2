//! The iceoryx2 side of the bridge: one subscriber of `<ns>/telemetry` (and
//! of the plant's `<ns>/joint_state`, for the joint limits), read like
//! `servoctl watch` reads them, on a thread that does nothing else.
//!
//! The loop never waits for the bridge: the daemon publishes with
//! `DiscardData` into a 16-sample queue per subscriber and keeps the newest.
//! The feed decimates to the bridge rate by loop time (`stamp_ns`) and hands
//! the kept samples to the publisher thread through a bounded queue; when
//! that queue is full the sample is dropped. Samples lost on either side
//! are counted (`Counters`), never waited for.

use anyhow::Result;
use serde::Serialize;
use session::rpc::Session;
use session::telemetry::{self, Decimator, Reader};
use shm_types::{JointState, SensorSample, Telemetry};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{SyncSender, TrySendError};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Poll period of the subscriber (16 queued samples at 1 kHz leave 16 ms).
pub const POLL: Duration = Duration::from_micros(500);

/// How often to look for the plant's joint stream while it is absent.
const JOINT_RETRY: Duration = Duration::from_secs(1);

/// Depth of the hand-off queue to the publisher thread.
pub const HANDOFF_DEPTH: usize = 32;

/// Monotonic clock now, ns (the clock servod stamps telemetry with).
pub use realtime::clock::now_ns;

/// Counters of the bridge, shared by its threads.
#[derive(Debug, Default)]
pub struct Counters {
    /// Telemetry samples read from shared memory.
    pub received: AtomicU64,
    /// Samples the daemon published that the bridge never saw (gaps in `seq`).
    pub missed: AtomicU64,
    /// Samples kept by the decimator and handed to the publisher.
    pub forwarded: AtomicU64,
    /// Kept samples dropped because the publisher thread was behind.
    pub handoff_dropped: AtomicU64,
    /// Samples published on Zenoh.
    pub published: AtomicU64,
    /// Zenoh `put`s that failed.
    pub publish_errors: AtomicU64,
    /// Control requests answered (forwarded or refused).
    pub control_requests: AtomicU64,
    /// Control requests refused by the access policy.
    pub control_refused: AtomicU64,
}

/// A copy of the counters, for status replies and logs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct CountersSnapshot {
    pub received: u64,
    pub missed: u64,
    pub forwarded: u64,
    pub handoff_dropped: u64,
    pub published: u64,
    pub publish_errors: u64,
    pub control_requests: u64,
    pub control_refused: u64,
}

impl Counters {
    pub fn snapshot(&self) -> CountersSnapshot {
        let g = |a: &AtomicU64| a.load(Ordering::Relaxed);
        CountersSnapshot {
            received: g(&self.received),
            missed: g(&self.missed),
            forwarded: g(&self.forwarded),
            handoff_dropped: g(&self.handoff_dropped),
            published: g(&self.published),
            publish_errors: g(&self.publish_errors),
            control_requests: g(&self.control_requests),
            control_refused: g(&self.control_refused),
        }
    }
}

pub use servod_schemas::topics::JointLimits;

/// One decimated sample on its way to Zenoh and Foxglove.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    pub telemetry: Telemetry,
    pub limits: Option<JointLimits>,
    /// The plant's latest joint and sensor samples (3D view, decoded inputs).
    pub joint: Option<JointState>,
    pub sensor: Option<SensorSample>,
    /// When the bridge read it (monotonic ns, same clock as `stamp_ns`).
    pub received_ns: u64,
}

/// Keeps the newest sample of a plant stream; drops the reader when it fails
/// (the plant restarted), to be opened again.
fn latest<T: telemetry::Stream>(reader: &mut Option<Reader<T>>, value: &mut Option<T>) {
    if let Some(r) = reader.as_mut() {
        match r.latest() {
            Ok(Some(v)) => *value = Some(v),
            Ok(None) => {}
            Err(_) => *reader = None,
        }
    }
}

/// Reads `<ns>/telemetry` until `stop`, handing every sample the decimator
/// keeps to `out`. Returns when `stop` is set or the publisher is gone.
pub fn run(
    namespace: &str,
    rate_hz: f64,
    out: SyncSender<Sample>,
    counters: Arc<Counters>,
    stop: &AtomicBool,
) -> Result<()> {
    let session = Session::open(namespace)?;
    let mut reader = telemetry::open_telemetry(&session)?;
    let mut joints: Option<Reader<JointState>> = None;
    let mut sensors: Option<Reader<SensorSample>> = None;
    let mut next_joint_try = Instant::now();
    let mut joint: Option<JointState> = None;
    let mut sensor: Option<SensorSample> = None;
    let mut decimator = Decimator::new(Some(rate_hz));
    let mut warned_receive = false;
    while !stop.load(Ordering::Relaxed) {
        loop {
            let t = match reader.next() {
                Ok(Some(t)) => t,
                Ok(None) => break,
                Err(e) => {
                    if !warned_receive {
                        tracing::warn!("telemetry receive failed: {e:#}");
                        warned_receive = true;
                    }
                    break;
                }
            };
            let received_ns = now_ns();
            counters.received.fetch_add(1, Ordering::Relaxed);
            if !decimator.take(t.stamp_ns) {
                continue;
            }
            if (joints.is_none() || sensors.is_none()) && Instant::now() >= next_joint_try {
                joints = joints.or_else(|| telemetry::open_joint_state(&session).ok());
                sensors = sensors.or_else(|| telemetry::open_sensor(&session).ok());
                next_joint_try = Instant::now() + JOINT_RETRY;
            }
            latest(&mut joints, &mut joint);
            latest(&mut sensors, &mut sensor);
            let sample = Sample {
                telemetry: t,
                limits: joint.as_ref().map(JointLimits::from_joint_state),
                joint,
                sensor,
                received_ns,
            };
            match out.try_send(sample) {
                Ok(()) => {
                    counters.forwarded.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Full(_)) => {
                    counters.handoff_dropped.fetch_add(1, Ordering::Relaxed);
                }
                Err(TrySendError::Disconnected(_)) => return Ok(()),
            }
        }
        counters.missed.store(reader.dropped, Ordering::Relaxed);
        std::thread::sleep(POLL);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counters_snapshot_reads_every_counter() {
        let c = Counters::default();
        c.received.fetch_add(3, Ordering::Relaxed);
        c.handoff_dropped.fetch_add(1, Ordering::Relaxed);
        let s = c.snapshot();
        assert_eq!((s.received, s.handoff_dropped), (3, 1), "{s:?}");
    }
}
