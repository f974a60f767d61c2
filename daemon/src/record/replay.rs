//! Offline replay: rebuild the controller from a recording's header, feed it
//! each tick's recorded requests and samples at the recorded `now_ns`, and
//! compare every command with the recorded one bit for bit (all fields:
//! `dq` by its f64 bits, the echoed seqs and stamps, tick, fault).
//!
//! The file is read as a stream (memory bounded by one chunk), with chunk
//! and data-section CRCs checked, so truncation and corruption are errors
//! with a clear message, never a panic.

use super::header::{Header, HeaderError, METADATA_NAME};
use super::raw::{self, PlainData, TickStamp};
use super::{topic, SUMMARY_NAME};
use crate::controller::Controller;
use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde::Serialize;
use shm_types::{ControlRequest, ControlResponse, JointState, JointVelocityCommand, SensorSample};
use std::collections::HashMap;
use std::io::Read;
use std::path::Path;

/// Why a file cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("cannot read the file: {0}")]
    Io(#[from] std::io::Error),
    #[error("not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap,
    #[error(
        "truncated: the file ends before its summary (servod was killed before it finished \
         the file, or the copy is incomplete); `servod recover FILE OUT` rewrites what it \
         holds into a file that replays"
    )]
    Truncated,
    #[error("corrupt MCAP file: {0}")]
    Corrupt(String),
    #[error("not a servod recording: {0}")]
    NotServod(String),
    #[error("inconsistent recording: {0}")]
    Inconsistent(String),
    #[error("header: {0}")]
    Header(#[from] HeaderError),
    #[error("cannot rebuild the controller: {0}")]
    Controller(String),
    #[error(
        "incomplete recording: ticks {expected}..{found} are missing (the recorder's ring was \
         full); it cannot be replayed exactly past tick {expected}"
    )]
    Gap { expected: u64, found: u64 },
    #[error(
        "incomplete recording: the recorder dropped {0} records (ring full); it cannot be \
         replayed exactly"
    )]
    Dropped(u64),
}

fn mcap_error(e: mcap::McapError) -> ReplayError {
    match e {
        mcap::McapError::BadMagic => ReplayError::NotMcap,
        mcap::McapError::UnexpectedEof => ReplayError::Truncated,
        e => ReplayError::Corrupt(e.to_string()),
    }
}

/// The first field where a replayed command differs from the recorded one.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mismatch {
    pub tick: u64,
    pub field: String,
    pub recorded: String,
    pub replayed: String,
}

/// What a replay found (`servod replay --json` prints it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    pub scheme: String,
    pub mode: String,
    pub recorded_git_revision: String,
    pub replay_git_revision: String,
    /// The configured robot of the recording (spec, and the SHA-256 of a
    /// URDF document), `None` when servod followed the samples' model.
    pub robot: Option<String>,
    pub ticks: u64,
    pub requests_applied: u64,
    pub commands_compared: u64,
    pub mismatched_commands: u64,
    /// Every command matched bit for bit.
    pub matched: bool,
    pub first_mismatch: Option<Mismatch>,
}

/// Which stream a channel carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Stream {
    Request,
    Joint,
    Sensor,
    Tick,
    Command,
    Other,
}

/// Largest read from the file at once.
const READ_CHUNK: usize = 1 << 20;

/// The stream a recording's topic carries (`Other` for the viewer topics).
pub(crate) fn stream_of(t: &str) -> Stream {
    match t {
        topic::REQUEST => Stream::Request,
        topic::JOINT => Stream::Joint,
        topic::SENSOR => Stream::Sensor,
        topic::TICK => Stream::Tick,
        topic::COMMAND => Stream::Command,
        _ => Stream::Other,
    }
}

/// Calls `f` on every record of the file, in file order (chunks opened).
pub(crate) fn for_each_record(
    path: &Path,
    mut f: impl FnMut(Record<'_>) -> Result<(), ReplayError>,
) -> Result<(), ReplayError> {
    let mut file = std::fs::File::open(path)?;
    // No record is longer than the file: a corrupt length is an error, not
    // a huge allocation.
    let len = file.metadata()?.len();
    let options = LinearReaderOptions::default()
        .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX))
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true);
    let mut reader = LinearReader::new_with_options(options);
    while let Some(event) = reader.next_event() {
        match event.map_err(mcap_error)? {
            LinearReadEvent::ReadRequest(need) => {
                // `need` is a hint: read at most 1 MiB at a time.
                let n = file.read(reader.insert(need.min(READ_CHUNK)))?;
                reader.notify_read(n);
            }
            LinearReadEvent::Record { opcode, data } => {
                f(mcap::parse_record(opcode, data).map_err(mcap_error)?)?
            }
        }
    }
    Ok(())
}

/// Maps channel ids to streams, checking schema names and encodings.
#[derive(Default)]
struct Channels {
    schemas: HashMap<u16, (String, String)>,
    streams: HashMap<u16, Stream>,
}

impl Channels {
    fn add(&mut self, record: &Record<'_>) -> Result<(), ReplayError> {
        match record {
            Record::Schema { header, .. } => {
                let value = (header.name.clone(), header.encoding.clone());
                self.schemas.insert(header.id, value);
            }
            Record::Channel(c) => {
                let expect = |name: &str| -> Result<(), ReplayError> {
                    let (schema, encoding) = self.schemas.get(&c.schema_id).ok_or_else(|| {
                        ReplayError::Corrupt(format!("channel {} has no schema", c.topic))
                    })?;
                    let want = raw::encoding();
                    if schema != name || *encoding != want || c.message_encoding != want {
                        return Err(ReplayError::Header(HeaderError::Version {
                            what: "schema",
                            found: format!("{schema} ({encoding}) on {}", c.topic),
                            expected: format!("{name} ({want})"),
                        }));
                    }
                    Ok(())
                };
                let stream = stream_of(&c.topic);
                let schema = match stream {
                    Stream::Request => ControlRequest::TYPE_NAME,
                    Stream::Joint => JointState::TYPE_NAME,
                    Stream::Sensor => SensorSample::TYPE_NAME,
                    Stream::Tick => TickStamp::TYPE_NAME,
                    Stream::Command => JointVelocityCommand::TYPE_NAME,
                    Stream::Other => "",
                };
                if stream != Stream::Other {
                    expect(schema)?;
                }
                self.streams.insert(c.id, stream);
            }
            _ => {}
        }
        Ok(())
    }
}

fn decode<T: PlainData>(bytes: &[u8]) -> Result<T, ReplayError> {
    raw::decode(bytes).ok_or_else(|| {
        ReplayError::Corrupt(format!(
            "a {} message has {} bytes, expected {}",
            T::TYPE_NAME,
            bytes.len(),
            core::mem::size_of::<T>()
        ))
    })
}

/// The replay's state between records.
struct Replayer {
    ctl: Option<Controller>,
    report: Option<ReplayReport>,
    channels: Channels,
    joint: Option<JointState>,
    sensor: Option<SensorSample>,
    requests: Vec<ControlRequest>,
    /// The replayed command waiting for its recorded twin.
    awaiting: Option<JointVelocityCommand>,
    resp: ControlResponse,
    summary: Option<(u64, u64)>,
}

impl Replayer {
    fn new() -> Self {
        Self {
            ctl: None,
            report: None,
            channels: Channels::default(),
            joint: None,
            sensor: None,
            requests: Vec::new(),
            awaiting: None,
            resp: ControlResponse::default(),
            summary: None,
        }
    }

    fn record(&mut self, record: Record<'_>) -> Result<(), ReplayError> {
        self.channels.add(&record)?;
        match record {
            Record::Metadata(m) if m.name == METADATA_NAME => self.start(&m.metadata),
            Record::Metadata(m) if m.name == SUMMARY_NAME => {
                let get = |k: &str| m.metadata.get(k).and_then(|v| v.parse::<u64>().ok());
                self.summary = Some((
                    get("ticks").unwrap_or(0),
                    get("records_dropped").unwrap_or(0),
                ));
                Ok(())
            }
            Record::Message { header, data } => {
                let stream = *self
                    .channels
                    .streams
                    .get(&header.channel_id)
                    .ok_or_else(|| {
                        ReplayError::Corrupt(format!(
                            "message on unknown channel {}",
                            header.channel_id
                        ))
                    })?;
                self.message(stream, &data)
            }
            _ => Ok(()),
        }
    }

    fn start(
        &mut self,
        metadata: &std::collections::BTreeMap<String, String>,
    ) -> Result<(), ReplayError> {
        let h = Header::from_metadata(metadata)?;
        let mut ctl = Controller::new(h.controller.clone(), h.task.clone())
            .map_err(|e| ReplayError::Controller(e.to_string()))?;
        // The robot as servoed: from the stored URDF document, not the file.
        if let Some(robot) = &h.robot {
            let (code, model) = robot.rebuild()?;
            ctl.set_robot(code, model);
        }
        for p in &h.params {
            let value = p.to_config().ok_or_else(|| {
                ReplayError::Controller(format!("parameter {}.{} has no value", p.scheme, p.name))
            })?;
            ctl.apply_param(&p.scheme, &p.name, &value).map_err(|e| {
                ReplayError::Controller(format!("parameter {}.{}: {e:?}", p.scheme, p.name))
            })?;
        }
        self.report = Some(ReplayReport {
            scheme: h.controller.initial_scheme.clone(),
            mode: if h.controller.lockstep {
                "lockstep"
            } else {
                "realtime"
            }
            .into(),
            recorded_git_revision: h.git_revision.clone(),
            replay_git_revision: super::header::GIT_REVISION.into(),
            robot: h.robot.as_ref().map(|r| match &r.urdf_sha256 {
                Some(sum) => format!(
                    "{} ({} → {}, SHA-256 {sum})",
                    r.spec,
                    r.base_link.as_deref().unwrap_or("?"),
                    r.tip_link.as_deref().unwrap_or("?")
                ),
                None => r.spec.clone(),
            }),
            ticks: 0,
            requests_applied: 0,
            commands_compared: 0,
            mismatched_commands: 0,
            matched: true,
            first_mismatch: None,
        });
        self.ctl = Some(ctl);
        Ok(())
    }

    fn message(&mut self, stream: Stream, data: &[u8]) -> Result<(), ReplayError> {
        let (Some(ctl), Some(report)) = (self.ctl.as_mut(), self.report.as_mut()) else {
            return Err(ReplayError::NotServod(
                "no `servod` header metadata before the first message".into(),
            ));
        };
        match stream {
            Stream::Request => self.requests.push(decode(data)?),
            Stream::Joint => self.joint = Some(decode(data)?),
            Stream::Sensor => self.sensor = Some(decode(data)?),
            Stream::Tick => {
                let stamp: TickStamp = decode(data)?;
                if self.awaiting.is_some() {
                    let msg = format!("tick {} has no command", ctl.tick_index());
                    return Err(ReplayError::Inconsistent(msg));
                }
                if stamp.tick != ctl.tick_index() {
                    return Err(ReplayError::Gap {
                        expected: ctl.tick_index(),
                        found: stamp.tick,
                    });
                }
                if stamp.requests as usize != self.requests.len() {
                    return Err(ReplayError::Inconsistent(format!(
                        "tick {} applies {} requests but {} precede it",
                        stamp.tick,
                        stamp.requests,
                        self.requests.len()
                    )));
                }
                for req in self.requests.drain(..) {
                    ctl.handle(&req, &mut self.resp);
                    report.requests_applied += 1;
                }
                let joint = input(
                    stamp.inputs & TickStamp::JOINT,
                    &self.joint,
                    stamp.joint_seq,
                    |j| j.seq,
                )?;
                let sensor = input(
                    stamp.inputs & TickStamp::SENSOR,
                    &self.sensor,
                    stamp.sensor_seq,
                    |s| s.seq,
                )?;
                self.awaiting = Some(*ctl.step(stamp.now_ns, joint, sensor));
                report.ticks += 1;
            }
            Stream::Command => {
                let recorded: JointVelocityCommand = decode(data)?;
                let replayed = self.awaiting.take().ok_or_else(|| {
                    ReplayError::Inconsistent(format!(
                        "command of tick {} has no tick stamp",
                        recorded.tick
                    ))
                })?;
                report.commands_compared += 1;
                if let Some(m) = first_difference(&recorded, &replayed) {
                    report.matched = false;
                    report.mismatched_commands += 1;
                    report.first_mismatch.get_or_insert(m);
                }
            }
            Stream::Other => {}
        }
        Ok(())
    }
}

/// The sample a tick used: the latest one recorded, checked by seq.
fn input<T>(
    used: u32,
    latest: &Option<T>,
    seq: u64,
    seq_of: impl Fn(&T) -> u64,
) -> Result<Option<&T>, ReplayError> {
    if used == 0 {
        return Ok(None);
    }
    match latest {
        Some(v) if seq_of(v) == seq => Ok(Some(v)),
        _ => Err(ReplayError::Inconsistent(format!(
            "a tick used sample seq {seq}, which is not the last one recorded"
        ))),
    }
}

/// The first field (and `dq` element) where two commands differ.
pub fn first_difference(
    recorded: &JointVelocityCommand,
    replayed: &JointVelocityCommand,
) -> Option<Mismatch> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    raw::encode(recorded, &mut a);
    raw::encode(replayed, &mut b);
    if a == b {
        return None;
    }
    let byte = first_byte_diff(&a, &b)?;
    let f = JointVelocityCommand::fields()
        .iter()
        .find(|f| (f.offset..f.offset + f.size).contains(&byte))?;
    let (field, recorded_text, replayed_text) = if f.name == "dq" {
        let i = (byte - f.offset) / 8;
        let show = |c: &JointVelocityCommand| {
            let v = c.dq.get(i).copied().unwrap_or(f64::NAN);
            format!("{v:e} (bits {:#018x})", v.to_bits())
        };
        (format!("dq[{i}]"), show(recorded), show(replayed))
    } else {
        // Integer fields (u32/u64), native little-endian.
        let int = |bytes: &[u8]| {
            let mut le = [0u8; 8];
            let n = f.size.min(8);
            le[..n].copy_from_slice(&bytes[f.offset..f.offset + n]);
            u64::from_le_bytes(le).to_string()
        };
        (f.name.to_string(), int(&a), int(&b))
    };
    Some(Mismatch {
        tick: recorded.tick,
        field,
        recorded: recorded_text,
        replayed: replayed_text,
    })
}

fn first_byte_diff(a: &[u8], b: &[u8]) -> Option<usize> {
    a.iter().zip(b).position(|(x, y)| x != y)
}

/// Replays `path`; `Ok` with the report whether or not the commands match.
pub fn replay_file(path: &Path) -> Result<ReplayReport, ReplayError> {
    let mut r = Replayer::new();
    for_each_record(path, |record| r.record(record))?;
    let report = r.report.ok_or_else(|| {
        ReplayError::NotServod(
            "no `servod` header metadata (not written by servod --record)".into(),
        )
    })?;
    let (ticks, dropped) = r.summary.ok_or(ReplayError::Truncated)?;
    if dropped > 0 {
        return Err(ReplayError::Dropped(dropped));
    }
    if r.awaiting.is_some() || ticks != report.ticks {
        return Err(ReplayError::Inconsistent(format!(
            "the summary counts {ticks} ticks, the file holds {} (and {} commands)",
            report.ticks, report.commands_compared
        )));
    }
    Ok(report)
}

/// Every command of a recording, in order (for comparing two runs).
pub fn read_commands(path: &Path) -> Result<Vec<JointVelocityCommand>, ReplayError> {
    let mut channels = Channels::default();
    let mut out = Vec::new();
    for_each_record(path, |record| {
        channels.add(&record)?;
        if let Record::Message { header, data } = record {
            if channels.streams.get(&header.channel_id) == Some(&Stream::Command) {
                out.push(decode(&data)?);
            }
        }
        Ok(())
    })?;
    Ok(out)
}
