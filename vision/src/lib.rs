//! `servod-vision`: the camera front end of servod. It takes frames from a
//! source (the `<ns>/image` service, a V4L2 camera, a folder of PNG
//! frames), detects an AprilTag 36h11 in each (the AprilTag 3 C library),
//! and publishes a `SensorSample` per frame on `<ns>/sensor` — the 4 tag
//! corners as servod's square target, stamped at the frame's exposure,
//! with the frame's `joint_seq` — then notifies `<ns>/sample_event`.
//!
//! - `detect`: the detector, its pixel and corner-order conventions, the pose;
//! - `refine`: sub-pixel re-location of the corners on the border's edges;
//! - `features`: the `SensorSample` of a frame (lost tag → no points);
//! - `source`: the frame sources; `v4l2` (feature `v4l2`): the V4L2 camera;
//! - `stats`: per-frame processing time and age (JSON lines, summaries);
//! - [`Vision`]: the publisher tying them together.

pub mod detect;
pub mod features;
pub mod refine;
pub mod source;
pub mod stats;
#[cfg(feature = "v4l2")]
pub mod v4l2;

use detect::TagDetector;
use features::{sensor_sample, FrameStamps};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use realtime::clock::now_ns;
use shm_types::services::qos;
use shm_types::{SensorSample, ServiceNames};
use source::{FrameSource, Next, SourceError};
use stats::{FrameRecord, Stats};

/// The publisher of `SensorSample`s and the `sample_event` it notifies.
pub struct SamplePort {
    _node: Node<ipc::Service>,
    publisher: Publisher<ipc::Service, SensorSample, ()>,
    notifier: Notifier<ipc::Service>,
    pub errors: u64,
}

impl SamplePort {
    /// Opens `<ns>/sensor` and `<ns>/sample_event` with the settings every
    /// servod process uses (`shm_types::services::qos`).
    pub fn open(names: &ServiceNames) -> Result<Self, String> {
        let node = shm_types::iox2_root::create_node().map_err(|e| e.to_string())?;
        let name = |n: &str| ServiceName::new(n).map_err(|e| format!("{n}: {e:?}"));
        let publisher = node
            .service_builder(&name(&names.sensor)?)
            .publish_subscribe::<SensorSample>()
            .history_size(qos::HISTORY)
            .subscriber_max_buffer_size(qos::STREAM_BUFFER)
            .max_publishers(qos::MAX_PUBLISHERS)
            .max_subscribers(qos::MAX_SUBSCRIBERS)
            .max_nodes(qos::MAX_NODES)
            .open_or_create()
            .map_err(|e| format!("cannot open `{}`: {e:?}", names.sensor))?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| format!("cannot publish on `{}`: {e:?}", names.sensor))?;
        let notifier = node
            .service_builder(&name(&names.sample_event)?)
            .event()
            .max_notifiers(qos::EVENT_MAX_NOTIFIERS)
            .max_listeners(qos::EVENT_MAX_LISTENERS)
            .max_nodes(qos::MAX_NODES)
            .open_or_create()
            .map_err(|e| format!("cannot open `{}`: {e:?}", names.sample_event))?
            .notifier_builder()
            .create()
            .map_err(|e| format!("cannot notify `{}`: {e:?}", names.sample_event))?;
        Ok(Self {
            _node: node,
            publisher,
            notifier,
            errors: 0,
        })
    }

    pub fn publish(&mut self, s: &SensorSample) {
        if self.publisher.send_copy(*s).is_err() {
            self.errors += 1;
        }
        if self.notifier.notify().is_err() {
            self.errors += 1;
        }
    }
}

/// The detector, the sample counter and the statistics.
pub struct Vision {
    pub detector: TagDetector,
    pub stats: Stats,
    /// The camera's frame period stated in every sample, ns (0 = unknown).
    pub frame_period_ns: u32,
    seq: u64,
}

impl Vision {
    pub fn new(detector: TagDetector, stats: Stats) -> Self {
        Self {
            detector,
            stats,
            frame_period_ns: 0,
            seq: 0,
        }
    }

    /// Takes one frame from `source`, detects, hands the sample to
    /// `publish` and records the frame.
    pub fn step(
        &mut self,
        source: &mut dyn FrameSource,
        publish: &mut dyn FnMut(&SensorSample),
    ) -> Result<Next, SourceError> {
        let (detector, stats, seq) = (&mut self.detector, &mut self.stats, &mut self.seq);
        let frame_period_ns = self.frame_period_ns;
        source.next_frame(&mut |view, meta| {
            let received = now_ns();
            let sighting = detector.detect(view);
            *seq += 1;
            let stamps = FrameStamps {
                seq: *seq,
                exposure_ns: meta.exposure_ns,
                joint_seq: meta.joint_seq,
                frame_period_ns,
            };
            let sample =
                sensor_sample(sighting.as_ref(), &view.camera, detector.tag_size_m, stamps);
            publish(&sample);
            let published = now_ns();
            let detected = sample.n_points == 4;
            stats.record(&FrameRecord {
                frame_seq: meta.seq,
                sample_seq: *seq,
                joint_seq: meta.joint_seq,
                exposure_ns: meta.exposure_ns,
                frame_published_ns: meta.published_ns,
                received_ns: received,
                sample_published_ns: published,
                processing_ns: published.saturating_sub(received),
                age_ns: published.saturating_sub(meta.exposure_ns),
                detected,
                tag_id: sighting.map(|s| s.id),
                decision_margin: sighting.map_or(0.0, |s| s.decision_margin),
                corners_px: if detected {
                    sighting.map_or([[0.0; 2]; 4], |s| s.corners_px)
                } else {
                    [[0.0; 2]; 4]
                },
                depth_m: if detected { sample.c_t_o_m[2] } else { 0.0 },
            });
        })
    }
}
