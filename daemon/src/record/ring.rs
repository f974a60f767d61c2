//! The tick's side of recording: fixed-size records pushed into a
//! preallocated lock-free single-producer single-consumer ring (`rtrb`),
//! read by the writer thread. A push copies one record and never
//! allocates, locks or blocks; when the ring is full the record is
//! dropped and counted.

use super::raw::TickStamp;
use crate::controller::Controller;
use core::sync::atomic::{AtomicU64, Ordering};
use shm_types::{ControlRequest, JointState, JointVelocityCommand, SensorSample, Telemetry};
use std::sync::Arc;

/// Records the ring holds: 2 s at 1 kHz (≈ 5.7 KiB each, ≈ 11.5 MiB in all),
/// so the writer may stall that long (disk, compression) without a drop.
pub const RING_CAPACITY: usize = 2048;

/// Everything one tick used and produced.
#[derive(Debug, Clone, Copy)]
pub struct TickRecord {
    pub stamp: TickStamp,
    /// Valid when `stamp.inputs` has `TickStamp::JOINT` / `SENSOR`.
    pub joint: JointState,
    pub sensor: SensorSample,
    pub command: JointVelocityCommand,
    pub telemetry: Telemetry,
}

/// One slot of the ring.
#[derive(Debug, Clone, Copy)]
#[allow(clippy::large_enum_variant)] // fixed-size slots are the point
pub enum Record {
    Tick(TickRecord),
    /// A request handled when the controller was at `applied_tick`, i.e.
    /// applied before the step of that tick.
    Request {
        applied_tick: u64,
        now_ns: u64,
        request: ControlRequest,
    },
}

impl Record {
    fn blank_tick() -> Self {
        Self::Tick(TickRecord {
            stamp: TickStamp::default(),
            joint: JointState::default(),
            sensor: SensorSample::default(),
            command: JointVelocityCommand::default(),
            telemetry: Telemetry::default(),
        })
    }
}

/// Counters shared by the tick and the writer.
#[derive(Debug, Default)]
pub struct RingCounters {
    pub pushed: AtomicU64,
    pub dropped: AtomicU64,
    /// Set by the writer when the file cannot be written any more.
    pub failed: core::sync::atomic::AtomicBool,
}

/// The producer end, owned by the loop thread.
pub struct Recorder {
    producer: rtrb::Producer<Record>,
    pub counters: Arc<RingCounters>,
}

/// Creates the ring with every slot written once, so its pages are mapped
/// (and locked, under `--lock-memory`) before the first tick.
pub fn ring(capacity: usize) -> (Recorder, rtrb::Consumer<Record>) {
    let (mut producer, mut consumer) = rtrb::RingBuffer::new(capacity);
    let blank = Record::blank_tick();
    while producer.push(blank).is_ok() {}
    while consumer.pop().is_ok() {}
    let counters = Arc::new(RingCounters::default());
    (Recorder { producer, counters }, consumer)
}

impl Recorder {
    /// Records the tick `ctl` just computed from `joint`/`sensor` at
    /// `now_ns` (call after `record_timing`, so telemetry is final).
    /// Returns false when the ring was full (counted in `dropped`).
    pub fn tick(
        &mut self,
        now_ns: u64,
        joint: Option<&JointState>,
        sensor: Option<&SensorSample>,
        ctl: &Controller,
    ) -> bool {
        if self.producer.is_full() {
            return self.drop_one();
        }
        let mut inputs = 0;
        if joint.is_some() {
            inputs |= TickStamp::JOINT;
        }
        if sensor.is_some() {
            inputs |= TickStamp::SENSOR;
        }
        let record = Record::Tick(TickRecord {
            stamp: TickStamp {
                tick: ctl.command.tick,
                now_ns,
                joint_seq: joint.map_or(0, |j| j.seq),
                sensor_seq: sensor.map_or(0, |s| s.seq),
                inputs,
                requests: 0, // counted by the writer
            },
            joint: joint.copied().unwrap_or_default(),
            sensor: sensor.copied().unwrap_or_default(),
            command: ctl.command,
            telemetry: ctl.telemetry,
        });
        self.push(record)
    }

    /// Records a request handled when the controller was at `applied_tick`.
    pub fn request(&mut self, applied_tick: u64, now_ns: u64, request: &ControlRequest) -> bool {
        self.push(Record::Request {
            applied_tick,
            now_ns,
            request: *request,
        })
    }

    fn push(&mut self, record: Record) -> bool {
        match self.producer.push(record) {
            Ok(()) => {
                self.counters.pushed.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(_) => self.drop_one(),
        }
    }

    fn drop_one(&mut self) -> bool {
        self.counters.dropped.fetch_add(1, Ordering::Relaxed);
        false
    }

    /// Records dropped so far because the ring was full.
    pub fn dropped(&self) -> u64 {
        self.counters.dropped.load(Ordering::Relaxed)
    }

    /// True once the writer failed (disk full, I/O error): the file is
    /// incomplete and every record from then on is dropped.
    pub fn failed(&self) -> bool {
        self.counters.failed.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_ring_drops_and_counts_instead_of_blocking() {
        let (mut rec, mut consumer) = ring(4);
        let req = ControlRequest::default();
        let accepted = (0..6).filter(|k| rec.request(*k, 0, &req)).count();
        assert_eq!(accepted, 4, "the ring holds its capacity");
        assert_eq!(rec.dropped(), 2, "the two extra records are counted");
        let mut ticks = Vec::new();
        while let Ok(Record::Request { applied_tick, .. }) = consumer.pop() {
            ticks.push(applied_tick);
        }
        assert_eq!(ticks, vec![0, 1, 2, 3], "kept in order, oldest first");
        assert!(rec.request(9, 0, &req), "room again once read");
    }
}
