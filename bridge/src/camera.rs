//! `/servod/camera/image`: the camera frames of `<ns>/image` as Foxglove's
//! `foxglove.RawImage` (protobuf, the foxglove crate's own schema), so that
//! the layout's Image panel shows the real image under the current/desired
//! annotations (`/servod/camera/annotations`, same pixel convention).
//!
//! A thread of its own reads the image service (zero copy), keeps at most
//! `--image-rate` frames per second (by exposure stamp) and copies a frame
//! only when the channel has a subscriber. The message's timestamp is the
//! wall-clock instant of the frame's exposure (the other channels' log time
//! is wall clock too).

use foxglove::messages::{RawImage, Timestamp};
use foxglove::Channel;
use realtime::clock::now_ns;
use shm_types::image::open_image_service;
use shm_types::{FrameGate, ImageFrame, ServiceNames};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The Foxglove topic of the frames.
pub const IMAGE_TOPIC: &str = "/servod/camera/image";

/// Frame of the image (the calibration's and annotations' frame).
pub const FRAME_ID: &str = servod_schemas::scene::CAMERA;

/// The RawImage of a frame; `wall_offset_ns` = wall clock − monotonic clock.
pub fn raw_image(frame: &ImageFrame, encoding: &str, wall_offset_ns: i128) -> RawImage {
    let h = &frame.header;
    let wall = (i128::from(h.exposure_stamp_ns) + wall_offset_ns).max(0) as u64;
    RawImage {
        timestamp: Some(Timestamp::new(
            (wall / 1_000_000_000) as u32,
            (wall % 1_000_000_000) as u32,
        )),
        frame_id: FRAME_ID.into(),
        width: h.width_px,
        height: h.height_px,
        encoding: encoding.into(),
        step: h.stride_bytes,
        data: frame.pixels().to_vec().into(),
    }
}

/// Keeps at most `rate_hz` frames per second of exposure time (0 = none).
#[derive(Debug, Clone, Copy)]
pub struct FrameDecimator {
    period_ns: Option<u64>,
    next_ns: u64,
}

impl FrameDecimator {
    pub fn new(rate_hz: f64) -> Self {
        let period_ns = (rate_hz.is_finite() && rate_hz > 0.0).then(|| (1e9 / rate_hz) as u64);
        Self {
            period_ns,
            next_ns: 0,
        }
    }

    pub fn take(&mut self, stamp_ns: u64) -> bool {
        let Some(p) = self.period_ns else {
            return false;
        };
        if stamp_ns.saturating_add(p) < self.next_ns {
            // The stamps went back (a new camera): start again.
            self.next_ns = stamp_ns;
        }
        if stamp_ns < self.next_ns {
            return false;
        }
        // On the period's grid while frames come, so the mean rate is kept.
        self.next_ns = if stamp_ns - self.next_ns < p {
            self.next_ns + p
        } else {
            stamp_ns + p
        };
        true
    }
}

fn wall_offset_ns() -> i128 {
    let wall = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as i128);
    wall - i128::from(now_ns())
}

/// Runs until `stop`: `<ns>/image` → `channel`, decimated to `rate_hz`.
pub fn run_image_feed(
    namespace: &str,
    channel: &Channel<RawImage>,
    rate_hz: f64,
    stop: &AtomicBool,
) -> anyhow::Result<()> {
    let names = ServiceNames::new(namespace)?;
    let node = shm_types::iox2_root::create_node()?;
    let sub = open_image_service(&node, &names.image)
        .map_err(anyhow::Error::msg)?
        .subscriber_builder()
        .buffer_size(shm_types::services::qos::IMAGE_BUFFER)
        .create()
        .map_err(|e| anyhow::anyhow!("cannot subscribe to {}: {e:?}", names.image))?;
    let mut gate = FrameGate::default();
    let mut decimator = FrameDecimator::new(rate_hz);
    while !stop.load(Ordering::Relaxed) {
        while let Ok(Some(sample)) = sub.receive() {
            let frame: &ImageFrame = &sample;
            let Ok(encoding) = gate.check(frame) else {
                continue;
            };
            if decimator.take(frame.header.exposure_stamp_ns) && channel.has_sinks() {
                channel.log(&raw_image(frame, encoding.name(), wall_offset_ns()));
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    Ok(())
}

/// Starts the feed thread for `channel` (the thread ends with `stop`).
pub fn spawn_image_feed(
    namespace: String,
    channel: Arc<Channel<RawImage>>,
    rate_hz: f64,
    stop: Arc<AtomicBool>,
) -> std::io::Result<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("image".into())
        .spawn(move || {
            if let Err(e) = run_image_feed(&namespace, &channel, rate_hz, &stop) {
                tracing::warn!("image feed stopped: {e:#}");
            }
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_types::{CameraIntrinsics, ImageEncoding, ImageHeader};

    #[test]
    fn a_frame_becomes_a_raw_image_of_its_pixels() {
        let mut frame = ImageFrame::boxed_zeroed();
        let cam = CameraIntrinsics {
            px: 100.0,
            py: 100.0,
            u0: 1.5,
            v0: 0.5,
            width_px: 4.0,
            height_px: 2.0,
        };
        frame.header = ImageHeader::packed(ImageEncoding::Mono8, 4, 2, cam);
        frame.header.exposure_stamp_ns = 2_500_000_000;
        frame.data[..8].copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 8]);
        let m = raw_image(&frame, "mono8", 1_000_000_000);
        assert_eq!((m.width, m.height, m.step), (4, 2, 4));
        assert_eq!(&m.data[..], &[1, 2, 3, 4, 5, 6, 7, 8]);
        let t = m.timestamp.expect("stamped");
        assert_eq!(
            (t.sec(), t.nsec()),
            (3, 500_000_000),
            "exposure on the wall clock"
        );
        assert_eq!(m.encoding, "mono8");
    }

    #[test]
    fn frames_are_decimated_by_exposure_time() {
        let mut d = FrameDecimator::new(10.0);
        let ms = 1_000_000;
        let kept: Vec<u64> = (0..30)
            .map(|i| i * 33 * ms)
            .filter(|t| d.take(*t))
            .collect();
        assert_eq!(kept.len(), 10, "30 Hz → 10 Hz: {kept:?}");
        assert!(!FrameDecimator::new(0.0).take(0), "rate 0: no frames");
    }
}
