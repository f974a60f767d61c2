//! servod-vision's own telemetry: one record per frame (processing time,
//! age, detection), written as JSON lines with `--stats-out FILE`, and a
//! summary logged every second and printed on exit.
//!
//! - `processing_ns`: frame in hand → sample published (detection, pose,
//!   publication);
//! - `age_ns`: sample published − the frame's exposure stamp: what servod
//!   sees as the sample's age when it reads it at once (camera latency +
//!   waiting + processing).

use serde::Serialize;
use std::io::Write;

/// One frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FrameRecord {
    /// The source's frame seq.
    pub frame_seq: u64,
    /// The published sample's seq.
    pub sample_seq: u64,
    pub joint_seq: u64,
    pub exposure_ns: u64,
    /// The source's publication stamp (0 = unknown).
    pub frame_published_ns: u64,
    pub received_ns: u64,
    pub sample_published_ns: u64,
    pub processing_ns: u64,
    pub age_ns: u64,
    pub detected: bool,
    pub tag_id: Option<u32>,
    pub decision_margin: f32,
    /// Corners in servod's convention and order (NaN-free; zero when lost).
    pub corners_px: [[f64; 2]; 4],
    /// Depth of the tag centre, m (0 when lost).
    pub depth_m: f64,
}

/// Running totals and the JSON-lines writer.
#[derive(Debug, Default)]
pub struct Stats {
    pub frames: u64,
    pub detected: u64,
    pub processing_ns_sum: u64,
    pub processing_ns_max: u64,
    pub age_ns_sum: u64,
    pub age_ns_max: u64,
    pub write_errors: u64,
    out: Option<std::io::BufWriter<std::fs::File>>,
}

impl Stats {
    /// With `--stats-out`, records go to that file.
    pub fn new(path: Option<&std::path::Path>) -> std::io::Result<Self> {
        let out = match path {
            Some(p) => Some(std::io::BufWriter::new(std::fs::File::create(p)?)),
            None => None,
        };
        Ok(Self {
            out,
            ..Self::default()
        })
    }

    pub fn record(&mut self, r: &FrameRecord) {
        self.frames += 1;
        self.detected += u64::from(r.detected);
        self.processing_ns_sum += r.processing_ns;
        self.processing_ns_max = self.processing_ns_max.max(r.processing_ns);
        self.age_ns_sum += r.age_ns;
        self.age_ns_max = self.age_ns_max.max(r.age_ns);
        if let Some(out) = &mut self.out {
            let ok = serde_json::to_writer(&mut *out, r).is_ok() && out.write_all(b"\n").is_ok();
            if !ok {
                self.write_errors += 1;
            }
        }
    }

    pub fn flush(&mut self) {
        if let Some(out) = &mut self.out {
            if out.flush().is_err() {
                self.write_errors += 1;
            }
        }
    }

    /// One line for people.
    pub fn summary(&self, rejected: u64) -> String {
        let n = self.frames.max(1) as f64;
        format!(
            "{} frames, {} with the tag ({:.1} %), {} refused; processing mean {:.2} ms, max {:.2} ms; \
             age at publication mean {:.2} ms, max {:.2} ms",
            self.frames,
            self.detected,
            100.0 * self.detected as f64 / n,
            rejected,
            self.processing_ns_sum as f64 / n / 1e6,
            self.processing_ns_max as f64 / 1e6,
            self.age_ns_sum as f64 / n / 1e6,
            self.age_ns_max as f64 / 1e6,
        )
    }
}
