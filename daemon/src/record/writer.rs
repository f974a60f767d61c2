//! The writer thread: drains the ring into the MCAP file. Per tick it
//! writes, in this order: the requests applied before the tick, the joint
//! and sensor samples when they differ from the last ones written (raw,
//! then decoded), the tick stamp, the raw command, then the viewer topics
//! (decoded command, telemetry and the quantities derived from it, and at
//! `SCENE_PERIOD_NS` the 3D and Image panel messages). The file is
//! finished (summary, footer) when the loop drops its `Recorder`.
//!
//! Crash safety: the MCAP writer does not seek; it holds the open chunk in
//! memory and writes it whole when closed, which happens after a whole
//! tick at least every `FLUSH_PERIOD`. A SIGKILLed servod therefore leaves
//! complete chunks ending on tick boundaries (and perhaps a torn last
//! one): `servod recover` rewrites them into an indexed file.

use super::header::Header;
use super::raw::{self, PlainData, TickStamp};
use super::ring::{ring, Record, Recorder, RingCounters, TickRecord, RING_CAPACITY};
use super::{topic, CLOCK_NAME, SUMMARY_NAME};
use core::sync::atomic::Ordering;
use kinematics::nalgebra::Isometry3;
use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;
use servod_schemas::topics::{CommandJson, JointLimits, JointStateJson, SensorJson};
use servod_schemas::{scene, topics};
use shm_types::{ControlRequest, JointState, SensorSample};
use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long the writer sleeps when the ring is empty.
const IDLE: Duration = Duration::from_millis(2);

/// Longest time a written tick stays in the open chunk (what a SIGKILL loses).
pub const FLUSH_PERIOD: Duration = Duration::from_millis(500);

/// Loop time between two 3D / Image panel updates (30 Hz).
pub const SCENE_PERIOD_NS: u64 = 33_333_333;

/// Why recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    #[error("--record {path}: cannot create the file")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write the recording")]
    Mcap(#[from] mcap::McapError),
    #[error("cannot start the recorder thread: {0}")]
    Thread(std::io::Error),
    #[error("the recorder thread panicked")]
    Panicked,
}

/// What the writer wrote.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct WriterSummary {
    pub ticks: u64,
    pub requests: u64,
    pub dropped: u64,
    /// Size of the finished file.
    pub bytes: u64,
}

/// The running writer thread; `finish` after the `Recorder` is dropped.
pub struct Writer {
    thread: JoinHandle<Result<WriterSummary, RecordError>>,
}

impl Writer {
    /// Waits for the file to be finished (the `Recorder` must be gone).
    pub fn finish(self) -> Result<WriterSummary, RecordError> {
        self.thread.join().map_err(|_| RecordError::Panicked)?
    }
}

/// Creates `path`, writes the header and starts the writer thread; the 3D
/// view draws the built-in model each joint sample names.
pub fn start(path: &Path, header: &Header) -> Result<(Recorder, Writer), RecordError> {
    start_drawing(path, header, scene::RobotModels::default())
}

/// `start`, the 3D view drawing `arm` (servod's configured robot, a URDF
/// arm included; samples of another robot get no arm).
pub fn start_drawing(
    path: &Path,
    header: &Header,
    arm: scene::RobotModels,
) -> Result<(Recorder, Writer), RecordError> {
    let file = File::create(path).map_err(|source| RecordError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let mut out = McapOut::new(
        NoSeek::new(BufWriter::with_capacity(1 << 20, file)),
        header,
        arm,
    )?;
    let (recorder, mut consumer) = ring(RING_CAPACITY);
    let counters = recorder.counters.clone();
    let thread = std::thread::Builder::new()
        .name("servod-record".into())
        .spawn(move || {
            let done = drain(&mut consumer, &mut out, &counters);
            if let Err(e) = &done {
                counters.failed.store(true, Ordering::Relaxed);
                // The whole chain: the root cause ("No space left on
                // device") sits under mcap's own I/O error.
                let mut cause = String::new();
                let mut next = std::error::Error::source(e);
                while let Some(c) = next {
                    cause.push_str(": ");
                    cause.push_str(&c.to_string());
                    next = c.source();
                }
                tracing::error!("recording stopped: {e}{cause}; the ring now drops every record");
            }
            let summary = out.finish(&counters);
            done.and(summary)
        })
        .map_err(RecordError::Thread)?;
    Ok((recorder, Writer { thread }))
}

/// Copies records into the file until the producer is gone and the ring empty.
fn drain<W: Write + Seek>(
    consumer: &mut rtrb::Consumer<Record>,
    out: &mut McapOut<W>,
    counters: &RingCounters,
) -> Result<(), RecordError> {
    let mut reported_drops = 0;
    let mut last_report = Instant::now();
    loop {
        let abandoned = consumer.is_abandoned();
        let mut idle = true;
        while let Ok(record) = consumer.pop() {
            idle = false;
            out.write(&record)?;
            out.flush_if_due()?;
        }
        out.flush_if_due()?;
        if abandoned {
            return Ok(());
        }
        if last_report.elapsed() >= Duration::from_secs(1) {
            last_report = Instant::now();
            let dropped = counters.dropped.load(Ordering::Relaxed);
            if dropped > reported_drops {
                tracing::warn!(
                    dropped,
                    "recorder: ring full, {} records dropped in the last second",
                    dropped - reported_drops
                );
                reported_drops = dropped;
            }
        }
        if idle {
            std::thread::sleep(IDLE);
        }
    }
}

/// Channel ids of the file.
struct Channels {
    tick: u16,
    joint: u16,
    sensor: u16,
    request: u16,
    command: u16,
    /// The viewer-readable (JSON) topics of `servod_schemas`.
    json: BTreeMap<&'static str, u16>,
}

/// What the 3D view needs besides the tick: the arm servod runs and eMc.
struct SceneModel {
    robots: scene::RobotModels,
    e_m_c: Isometry3<f64>,
}

/// CLOCK_REALTIME − CLOCK_MONOTONIC now, ns: added to the loop's monotonic
/// stamps to get the MCAP log time (wall clock, as rosbag2 logs).
fn wall_minus_monotonic_ns() -> i128 {
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    wall - realtime::clock::now_ns() as i128
}

struct McapOut<W: Write + Seek> {
    mcap: mcap::Writer<W>,
    ch: Channels,
    scene: SceneModel,
    /// Wall clock minus monotonic clock, ns.
    clock_offset_ns: i128,
    last_flush: Instant,
    /// Ticks written since the last flush.
    unflushed: u64,
    next_scene_ns: u64,
    joint_state: Option<JointState>,
    sensor_sample: Option<SensorSample>,
    /// Sequence number per channel id.
    sequence: BTreeMap<u16, u32>,
    last_joint: Vec<u8>,
    last_sensor: Vec<u8>,
    /// Requests waiting for the tick they were applied before.
    pending: VecDeque<(u64, u64, ControlRequest)>,
    buf: Vec<u8>,
    summary: WriterSummary,
}

fn raw_channel<T: PlainData, W: Write + Seek>(
    mcap: &mut mcap::Writer<W>,
    topic: &str,
) -> Result<u16, mcap::McapError> {
    let encoding = raw::encoding();
    let schema = mcap.add_schema(T::TYPE_NAME, &encoding, raw::schema_text::<T>().as_bytes())?;
    let meta = BTreeMap::from([(
        "size_bytes".to_string(),
        core::mem::size_of::<T>().to_string(),
    )]);
    mcap.add_channel(schema, topic, &encoding, &meta)
}

impl<W: Write + Seek> McapOut<W> {
    fn new(w: W, header: &Header, arm: scene::RobotModels) -> Result<Self, mcap::McapError> {
        let mut mcap = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0)
            .disable_seeking(true)
            .profile("")
            .library(format!("servod {}", env!("CARGO_PKG_VERSION")))
            .create(w)?;
        mcap.write_metadata(&Metadata {
            name: super::header::METADATA_NAME.into(),
            metadata: header.to_metadata(),
        })?;
        let clock_offset_ns = wall_minus_monotonic_ns();
        mcap.write_metadata(&Metadata {
            name: CLOCK_NAME.into(),
            metadata: BTreeMap::from([(
                "wall_minus_monotonic_ns".to_string(),
                clock_offset_ns.to_string(),
            )]),
        })?;
        use shm_types::{JointVelocityCommand, SensorSample};
        let mut json = BTreeMap::new();
        for spec in servod_schemas::all_specs() {
            let data = serde_json::to_vec(&spec.schema).unwrap_or_default();
            let schema = mcap.add_schema(spec.schema_name, "jsonschema", &data)?;
            json.insert(
                spec.topic,
                mcap.add_channel(schema, spec.topic, "json", &BTreeMap::new())?,
            );
        }
        let ch = Channels {
            request: raw_channel::<ControlRequest, W>(&mut mcap, topic::REQUEST)?,
            joint: raw_channel::<JointState, W>(&mut mcap, topic::JOINT)?,
            sensor: raw_channel::<SensorSample, W>(&mut mcap, topic::SENSOR)?,
            tick: raw_channel::<TickStamp, W>(&mut mcap, topic::TICK)?,
            command: raw_channel::<JointVelocityCommand, W>(&mut mcap, topic::COMMAND)?,
            json,
        };
        Ok(Self {
            mcap,
            ch,
            scene: SceneModel {
                robots: arm,
                e_m_c: header.task.e_m_c,
            },
            clock_offset_ns,
            last_flush: Instant::now(),
            unflushed: 0,
            next_scene_ns: 0,
            joint_state: None,
            sensor_sample: None,
            sequence: BTreeMap::new(),
            last_joint: Vec::new(),
            last_sensor: Vec::new(),
            pending: VecDeque::new(),
            buf: Vec::new(),
            summary: WriterSummary::default(),
        })
    }

    /// Closes the open chunk (whole ticks only) when it is `FLUSH_PERIOD` old.
    fn flush_if_due(&mut self) -> Result<(), mcap::McapError> {
        if self.unflushed > 0 && self.last_flush.elapsed() >= FLUSH_PERIOD {
            self.mcap.flush()?;
            self.unflushed = 0;
            self.last_flush = Instant::now();
        }
        Ok(())
    }

    /// A monotonic stamp as wall-clock ns.
    fn wall(&self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i128 + self.clock_offset_ns).clamp(0, u64::MAX as i128) as u64
    }

    /// Writes `bytes` on the JSON channel of `topic` at loop time `now`.
    fn json(&mut self, topic: &str, now: u64, bytes: &[u8]) -> Result<(), mcap::McapError> {
        let Some(&id) = self.ch.json.get(topic) else {
            return Ok(());
        };
        self.buf.clear();
        self.buf.extend_from_slice(bytes);
        self.message(id, now, now)
    }

    /// The viewer topics of one tick.
    fn write_views(&mut self, t: &TickRecord) -> Result<(), mcap::McapError> {
        let now = t.stamp.now_ns;
        let n_joints = self
            .joint_state
            .map_or(shm_types::MAX_JOINTS, |j| j.n_joints as usize);
        let command =
            serde_json::to_vec(&CommandJson::new(&t.command, n_joints)).unwrap_or_default();
        self.json(topics::topic::COMMAND, now, &command)?;
        let limits = self.joint_state.as_ref().map(JointLimits::from_joint_state);
        for (topic, bytes) in topics::telemetry_messages(&t.telemetry, limits.as_ref()) {
            self.json(topic, now, &bytes)?;
        }
        if now >= self.next_scene_ns {
            self.next_scene_ns = now.saturating_add(SCENE_PERIOD_NS);
            let robot = self.scene.robots.for_sample(self.joint_state.as_ref()).ok();
            let messages = scene::scene_messages(
                robot,
                &self.scene.e_m_c,
                &t.telemetry,
                self.sensor_sample.as_ref(),
                self.wall(now),
            );
            for (topic, bytes) in messages {
                self.json(topic, now, &bytes)?;
            }
        }
        Ok(())
    }

    fn write(&mut self, record: &Record) -> Result<(), mcap::McapError> {
        match record {
            Record::Request {
                applied_tick,
                now_ns,
                request,
            } => {
                self.pending.push_back((*applied_tick, *now_ns, *request));
                Ok(())
            }
            Record::Tick(t) => self.write_tick(t),
        }
    }

    fn write_tick(&mut self, t: &TickRecord) -> Result<(), mcap::McapError> {
        let now = t.stamp.now_ns;
        let mut stamp = t.stamp;
        while let Some(&(applied, received_ns, req)) = self.pending.front() {
            if applied > stamp.tick {
                break;
            }
            self.pending.pop_front();
            self.write_request(now, received_ns, &req)?;
            stamp.requests += 1;
        }
        if stamp.inputs & TickStamp::JOINT != 0 {
            raw::encode(&t.joint, &mut self.buf);
            if self.buf != self.last_joint {
                self.message(self.ch.joint, now, t.joint.stamp_ns)?;
                core::mem::swap(&mut self.buf, &mut self.last_joint);
                self.joint_state = Some(t.joint);
                let json = serde_json::to_vec(&JointStateJson::new(&t.joint)).unwrap_or_default();
                self.json(topics::topic::JOINT_STATE, now, &json)?;
            }
        }
        if stamp.inputs & TickStamp::SENSOR != 0 {
            raw::encode(&t.sensor, &mut self.buf);
            if self.buf != self.last_sensor {
                self.message(self.ch.sensor, now, t.sensor.stamp_ns)?;
                core::mem::swap(&mut self.buf, &mut self.last_sensor);
                self.sensor_sample = Some(t.sensor);
                let json = serde_json::to_vec(&SensorJson::new(&t.sensor)).unwrap_or_default();
                self.json(topics::topic::SENSOR, now, &json)?;
            }
        }
        raw::encode(&stamp, &mut self.buf);
        self.message(self.ch.tick, now, now)?;
        raw::encode(&t.command, &mut self.buf);
        self.message(self.ch.command, now, t.command.stamp_ns)?;
        self.write_views(t)?;
        self.unflushed += 1;
        self.summary.ticks += 1;
        Ok(())
    }

    fn write_request(
        &mut self,
        log_ns: u64,
        received_ns: u64,
        req: &ControlRequest,
    ) -> Result<(), mcap::McapError> {
        raw::encode(req, &mut self.buf);
        self.message(self.ch.request, log_ns, received_ns)?;
        self.summary.requests += 1;
        Ok(())
    }

    /// Writes `self.buf` on channel `id`; the times are monotonic stamps,
    /// written as wall clock.
    fn message(&mut self, id: u16, log_ns: u64, publish_ns: u64) -> Result<(), mcap::McapError> {
        let (log_time, publish_time) = (self.wall(log_ns), self.wall(publish_ns));
        let seq = self.sequence.entry(id).or_insert(0);
        let header = MessageHeader {
            channel_id: id,
            sequence: *seq,
            log_time,
            publish_time,
        };
        *seq = seq.wrapping_add(1);
        self.mcap.write_to_known_channel(&header, &self.buf)
    }

    /// Writes the requests no tick followed, the summary metadata and the
    /// MCAP summary and footer.
    fn finish(mut self, counters: &RingCounters) -> Result<WriterSummary, RecordError> {
        while let Some((_, received_ns, req)) = self.pending.pop_front() {
            self.write_request(received_ns, received_ns, &req)?;
        }
        self.summary.dropped = counters.dropped.load(Ordering::Relaxed);
        let s = self.summary;
        self.mcap.write_metadata(&Metadata {
            name: SUMMARY_NAME.into(),
            metadata: BTreeMap::from([
                ("ticks".to_string(), s.ticks.to_string()),
                ("requests".to_string(), s.requests.to_string()),
                ("records_dropped".to_string(), s.dropped.to_string()),
            ]),
        })?;
        self.mcap.finish()?;
        let mut inner = self.mcap.into_inner();
        inner.flush().map_err(mcap::McapError::Io)?;
        self.summary.bytes = inner.stream_position().map_err(mcap::McapError::Io)?;
        Ok(self.summary)
    }
}
