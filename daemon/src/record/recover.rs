//! `servod recover IN OUT`: rewrites a recording that servod never finished
//! (SIGKILL, power cut, full disk) into a valid, indexed MCAP file, like
//! `mcap recover`, that `servod replay` replays bit for bit up to its last
//! complete tick.
//!
//! The input is read record by record until the first record that is cut
//! or fails its CRC (a torn chunk at the end). The writer only closes a
//! chunk after whole ticks, so every complete chunk holds whole ticks; as a
//! second guard the messages of a tick whose command is missing (from its
//! `/servod/raw/tick` on) are left out. The output gets the input's
//! schemas, channels (same ids), metadata and messages (same times and
//! sequence numbers), and a `servod.summary` counting what was kept.

use super::replay::{self, Stream};
use super::SUMMARY_NAME;
use mcap::records::{MessageHeader, Metadata, Record};
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// What `recover` kept (`servod recover --json` prints it).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct RecoverReport {
    pub ticks: u64,
    pub requests: u64,
    pub messages: u64,
    /// Messages of an incomplete last tick, left out.
    pub messages_dropped: u64,
    /// The input was a finished recording (it had its summary).
    pub was_finished: bool,
    /// Why reading stopped before the end of the file, if it did.
    pub stopped_at: Option<String>,
    pub bytes_written: u64,
}

/// Why a file cannot be recovered.
#[derive(Debug, thiserror::Error)]
pub enum RecoverError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("cannot create {path}: {source}")]
    Create {
        path: String,
        source: std::io::Error,
    },
    #[error("not a servod recording: {0}")]
    NotServod(String),
    #[error("cannot write the recovered file: {0}")]
    Mcap(#[from] mcap::McapError),
}

struct Recovery<W: std::io::Write + std::io::Seek> {
    out: mcap::Writer<W>,
    streams: HashMap<u16, Stream>,
    schemas: HashMap<u16, (String, String)>,
    /// Messages of the tick in progress: from its tick stamp to its command.
    held: Vec<(MessageHeader, Vec<u8>)>,
    report: RecoverReport,
    saw_header: bool,
}

impl<W: std::io::Write + std::io::Seek> Recovery<W> {
    fn record(&mut self, record: Record<'_>) -> Result<(), mcap::McapError> {
        match record {
            Record::Schema { header, data } => {
                self.schemas
                    .insert(header.id, (header.name.clone(), header.encoding.clone()));
                self.out
                    .add_schema_with_id(header.id, &header.name, &header.encoding, &data)?;
            }
            Record::Channel(c) => {
                self.streams.insert(c.id, replay::stream_of(&c.topic));
                self.out.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )?;
            }
            Record::Metadata(m) if m.name == SUMMARY_NAME => self.report.was_finished = true,
            Record::Metadata(m) => {
                self.saw_header |= m.name == super::header::METADATA_NAME;
                self.out.write_metadata(&m)?;
            }
            Record::Message { header, data } => {
                let stream = self.streams.get(&header.channel_id).copied();
                match stream {
                    Some(Stream::Tick) => {
                        self.release()?;
                        self.held.push((header, data.into_owned()));
                    }
                    Some(Stream::Command) if !self.held.is_empty() => {
                        self.held.push((header, data.into_owned()));
                        self.report.ticks += 1;
                        self.release()?;
                    }
                    _ if !self.held.is_empty() => self.held.push((header, data.into_owned())),
                    _ => {
                        if stream == Some(Stream::Request) {
                            self.report.requests += 1;
                        }
                        self.write(&header, &data)?;
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Writes the held messages when their tick is complete (its command
    /// arrived: the last held message is a command).
    fn release(&mut self) -> Result<(), mcap::McapError> {
        let complete = self
            .held
            .last()
            .is_some_and(|(h, _)| self.streams.get(&h.channel_id) == Some(&Stream::Command));
        if !complete {
            return Ok(());
        }
        for (h, d) in std::mem::take(&mut self.held) {
            self.write(&h, &d)?;
        }
        Ok(())
    }

    fn write(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), mcap::McapError> {
        self.report.messages += 1;
        self.out.write_to_known_channel(header, data)
    }
}

/// Recovers `input` into `output` (which is created or truncated).
pub fn recover_file(input: &Path, output: &Path) -> Result<RecoverReport, RecoverError> {
    let file = File::create(output).map_err(|source| RecoverError::Create {
        path: output.display().to_string(),
        source,
    })?;
    let out = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0)
        .profile("")
        .library(format!("servod {} (recover)", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::with_capacity(1 << 20, file))?;
    let mut r = Recovery {
        out,
        streams: HashMap::new(),
        schemas: HashMap::new(),
        held: Vec::new(),
        report: RecoverReport {
            ticks: 0,
            requests: 0,
            messages: 0,
            messages_dropped: 0,
            was_finished: false,
            stopped_at: None,
            bytes_written: 0,
        },
        saw_header: false,
    };
    let mut write_error = None;
    let read = replay::for_each_record(input, |record| {
        if let Err(e) = r.record(record) {
            write_error = Some(e);
            return Err(replay::ReplayError::Corrupt("write failed".into()));
        }
        Ok(())
    });
    if let Some(e) = write_error {
        return Err(e.into());
    }
    match read {
        Ok(()) => {}
        Err(replay::ReplayError::Io(source)) => {
            return Err(RecoverError::Read {
                path: input.display().to_string(),
                source,
            })
        }
        Err(replay::ReplayError::NotMcap) => {
            return Err(RecoverError::NotServod(
                "it does not start with the MCAP magic bytes".into(),
            ))
        }
        Err(e) => r.report.stopped_at = Some(e.to_string()),
    }
    if !r.saw_header {
        return Err(RecoverError::NotServod(
            "no `servod` header metadata in its readable part".into(),
        ));
    }
    r.report.messages_dropped = r.held.len() as u64;
    let raw_ok = r
        .schemas
        .values()
        .any(|(_, encoding)| encoding.starts_with("servod-raw/"));
    if !raw_ok && r.report.ticks > 0 {
        return Err(RecoverError::NotServod("no servod-raw channels".into()));
    }
    let report = &r.report;
    r.out.write_metadata(&Metadata {
        name: SUMMARY_NAME.into(),
        metadata: BTreeMap::from([
            ("ticks".to_string(), report.ticks.to_string()),
            ("requests".to_string(), report.requests.to_string()),
            ("records_dropped".to_string(), "0".to_string()),
            ("recovered_from".to_string(), input.display().to_string()),
        ]),
    })?;
    r.out.finish()?;
    let mut inner = r.out.into_inner();
    use std::io::{Seek, Write};
    inner.flush().map_err(mcap::McapError::Io)?;
    r.report.bytes_written = inner.stream_position().map_err(mcap::McapError::Io)?;
    Ok(r.report)
}
