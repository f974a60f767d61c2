//! The rendered eye-in-hand camera of `viper-sim` (`--camera-render tag|dots`):
//! at the camera rate it renders the view of the target (the `render`
//! crate: an AprilTag 36h11 board whose tag size is the target's `size_m`,
//! or the target points as black dots) and publishes it on `<ns>/image`.
//! While it renders, the plant publishes no `SensorSample` of its own:
//! `servod-vision` detects the target in the frames and publishes them.
//!
//! - Exposure: the instant of a plant sample (its stamp is the exposure
//!   stamp, its seq the frame's `joint_seq`), when the camera period has
//!   passed in simulated time; the pose rendered is cMo at that instant.
//! - Real time: the loop hands the exposure to a worker thread (never
//!   blocking: a frame the worker cannot take is dropped and counted),
//!   which renders and publishes it at exposure + `latency_ms` (or as soon
//!   as rendered, when rendering takes longer).
//! - Lockstep: the frame is rendered and published before the loop waits
//!   for the command, with no latency (simulated time stands still while
//!   the daemon answers); the noise is seeded by the frame seq, so a run is
//!   reproducible. (The exact-feature camera, `frames`, emulates latency in
//!   lockstep too.)
//!
//! Intrinsics at another resolution than the configuration's are scaled
//! (px·s, (u0 + ½)·s − ½: the same field of view, pixel centres at integers).

use crate::plant::Plant;
use crate::scene::target_points;
use crate::{PlantConfig, TargetLayout};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use nalgebra::Isometry3;
use realtime::clock::{now_ns, sleep_until};
use render::{DotsBoard, Options, Renderer, TagBoard, Target};
use shm_types::image::open_image_service;
use shm_types::{CameraIntrinsics, ImageEncoding, ImageFrame, ImageHeader, ServiceNames};
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::thread::JoinHandle;

/// What the camera renders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum RenderKind {
    /// No rendered camera: the plant publishes its exact `SensorSample`s.
    #[default]
    Off,
    /// An AprilTag 36h11 board (tag size = the target's `size_m`).
    Tag,
    /// The target points as black discs on a white board.
    Dots,
}

/// The camera flags of `viper-sim`.
#[derive(Debug, Clone, clap::Args)]
pub struct CameraArgs {
    /// Render the eye-in-hand camera's view and publish it on `<ns>/image`:
    /// tag (an AprilTag 36h11 board, tag size = the target's size_m), dots
    /// (the target points as discs) or off. While rendering, the plant
    /// publishes no SensorSample: run servod-vision for them.
    #[arg(long, value_enum, default_value = "off")]
    pub camera_render: RenderKind,
    /// Rendered image width, px (intrinsics scaled from the configuration's).
    #[arg(long, value_name = "PX", default_value_t = 640)]
    pub image_width: u32,
    /// Rendered image height, px.
    #[arg(long, value_name = "PX", default_value_t = 480)]
    pub image_height: u32,
    /// Frames per second of simulated time [rendered: 30; exact features:
    /// one with every joint sample]. Exact features (`--camera-render off`)
    /// are then exposed at this rate, stamped with the exposure and state
    /// their frame period, in real time and in lockstep.
    #[arg(long, value_name = "HZ")]
    pub camera_rate_hz: Option<f64>,
    /// Exposure → publication delay, ms of simulated time (rendered
    /// frames: real time only).
    #[arg(long, value_name = "MS", default_value_t = 0.0)]
    pub camera_latency_ms: f64,
    /// Gaussian image noise, standard deviation in grey levels (0–255 scale).
    #[arg(long, value_name = "SIGMA", default_value_t = 0.0)]
    pub image_noise: f64,
    /// AprilTag 36h11 id on the board.
    #[arg(long, value_name = "ID", default_value_t = 0)]
    pub tag_id: u32,
    /// Pixel encoding: mono8 or rgb8.
    #[arg(long, value_name = "ENC", default_value = "mono8", value_parser = parse_encoding)]
    pub image_encoding: ImageEncoding,
    /// Seed of the image noise (each frame's noise is seeded by it and the frame seq).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub image_seed: u64,
}

/// Frames per second of the rendered camera when `--camera-rate-hz` is absent.
pub const DEFAULT_RENDER_RATE_HZ: f64 = 30.0;

impl CameraArgs {
    /// The exact-feature camera's timing (`--camera-render off`): `None`
    /// when neither its rate nor a latency is given (a sample with every
    /// joint sample, as before); without a rate, one frame per plant
    /// period, `--camera-latency-ms` late.
    pub fn exact_timing(
        &self,
        plant_period_s: f64,
    ) -> Result<Option<crate::frames::FrameTiming>, String> {
        if self.camera_render != RenderKind::Off
            || (self.camera_rate_hz.is_none() && self.camera_latency_ms == 0.0)
        {
            return Ok(None);
        }
        let rate = self.camera_rate_hz.unwrap_or(1.0 / plant_period_s);
        crate::frames::FrameTiming::new(rate, self.camera_latency_ms).map(Some)
    }
}

fn parse_encoding(s: &str) -> Result<ImageEncoding, String> {
    ImageEncoding::ALL
        .iter()
        .copied()
        .find(|e| e.name() == s)
        .ok_or_else(|| format!("{s:?}: use mono8 or rgb8"))
}

impl CameraArgs {
    pub fn options(&self) -> CameraOptions {
        CameraOptions {
            kind: self.camera_render,
            width_px: self.image_width,
            height_px: self.image_height,
            rate_hz: self.camera_rate_hz.unwrap_or(DEFAULT_RENDER_RATE_HZ),
            latency_ms: self.camera_latency_ms,
            noise_sigma: self.image_noise,
            tag_id: self.tag_id,
            encoding: self.image_encoding,
            seed: self.image_seed,
        }
    }
}

/// The camera's settings (flags of `viper-sim`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraOptions {
    pub kind: RenderKind,
    pub width_px: u32,
    pub height_px: u32,
    pub rate_hz: f64,
    /// Exposure → publication, real time only, ms.
    pub latency_ms: f64,
    /// Gaussian noise, grey levels.
    pub noise_sigma: f64,
    pub tag_id: u32,
    pub encoding: ImageEncoding,
    pub seed: u64,
}

impl CameraOptions {
    /// Checks the ranges; the target must be a square for a tag.
    pub fn validate(&self, cfg: &PlantConfig) -> Result<(), String> {
        let (w, h) = (self.width_px as usize, self.height_px as usize);
        if w == 0 || h == 0 || w > shm_types::MAX_IMAGE_WIDTH || h > shm_types::MAX_IMAGE_HEIGHT {
            return Err(format!(
                "--image-width/--image-height {w}×{h} must be within {}×{}",
                shm_types::MAX_IMAGE_WIDTH,
                shm_types::MAX_IMAGE_HEIGHT
            ));
        }
        if !(self.rate_hz.is_finite() && self.rate_hz > 0.0 && self.rate_hz <= 1000.0) {
            return Err(format!(
                "--camera-rate-hz must be in (0, 1000], got {}",
                self.rate_hz
            ));
        }
        if !(self.latency_ms.is_finite() && (0.0..=1000.0).contains(&self.latency_ms)) {
            return Err(format!(
                "--camera-latency-ms must be in [0, 1000], got {}",
                self.latency_ms
            ));
        }
        if !(self.noise_sigma.is_finite() && (0.0..=100.0).contains(&self.noise_sigma)) {
            return Err(format!(
                "--image-noise must be in [0, 100], got {}",
                self.noise_sigma
            ));
        }
        if self.kind == RenderKind::Tag {
            if cfg.target.layout != TargetLayout::Square {
                return Err("--camera-render tag needs the square target layout (its 4 points are the tag corners)".into());
            }
            if self.tag_id as usize >= render::tag36h11::CODES.len() {
                return Err(format!(
                    "--tag-id {} is beyond 36h11's 587 tags",
                    self.tag_id
                ));
            }
        }
        Ok(())
    }

    fn target(&self, cfg: &PlantConfig) -> Target {
        match self.kind {
            RenderKind::Dots => {
                let pts = target_points(&cfg.target);
                let radius = cfg.target.size_m / 20.0;
                Target::Dots(DotsBoard {
                    centres_m: pts.iter().map(|p| [p[0], p[1]]).collect(),
                    radius_m: radius,
                    margin_m: 2.0 * radius,
                })
            }
            _ => Target::Tag(TagBoard::new(self.tag_id, cfg.target.size_m)),
        }
    }
}

/// Intrinsics of the configuration scaled to `width × height`.
pub fn scaled_intrinsics(
    base: &CameraIntrinsics,
    width_px: u32,
    height_px: u32,
) -> CameraIntrinsics {
    let sx = f64::from(width_px) / base.width_px;
    let sy = f64::from(height_px) / base.height_px;
    CameraIntrinsics {
        px: base.px * sx,
        py: base.py * sy,
        u0: (base.u0 + 0.5) * sx - 0.5,
        v0: (base.v0 + 0.5) * sy - 0.5,
        width_px: f64::from(width_px),
        height_px: f64::from(height_px),
    }
}

/// One exposure handed to the renderer.
#[derive(Debug, Clone, Copy)]
struct Exposure {
    c_m_o: Isometry3<f64>,
    seq: u64,
    joint_seq: u64,
    exposure_ns: u64,
    publish_at_ns: u64,
}

/// Renders frames and publishes them on `<ns>/image`.
struct FramePublisher {
    _node: Node<ipc::Service>,
    publisher: Publisher<ipc::Service, ImageFrame, ()>,
    renderer: Renderer,
    camera: CameraIntrinsics,
    encoding: ImageEncoding,
    errors: u64,
}

impl FramePublisher {
    fn open(
        names: &ServiceNames,
        renderer: Renderer,
        camera: CameraIntrinsics,
        encoding: ImageEncoding,
    ) -> Result<Self, String> {
        let node = shm_types::iox2_root::create_node().map_err(|e| e.to_string())?;
        let publisher = open_image_service(&node, &names.image)?
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| format!("cannot create publisher `{}`: {e:?}", names.image))?;
        Ok(Self {
            _node: node,
            publisher,
            renderer,
            camera,
            encoding,
            errors: 0,
        })
    }

    /// Renders `e` into a loaned sample and publishes it (after waiting for
    /// its publication instant).
    fn publish(&mut self, e: &Exposure) {
        let Ok(mut sample) = self.publisher.loan_uninit() else {
            self.errors += 1;
            return;
        };
        let mut header = ImageHeader::packed(
            self.encoding,
            self.camera.width_px as u32,
            self.camera.height_px as u32,
            self.camera,
        );
        header.seq = e.seq;
        header.joint_seq = e.joint_seq;
        header.exposure_stamp_ns = e.exposure_ns;
        let (renderer, camera, encoding) = (&mut self.renderer, &self.camera, self.encoding);
        let mut ok = true;
        let frame = ImageFrame::write_into(sample.payload_mut(), header, |px| {
            ok = renderer
                .render(&e.c_m_o, camera, encoding, e.seq, px)
                .is_ok();
        });
        if e.publish_at_ns > now_ns() {
            sleep_until(e.publish_at_ns);
        }
        frame.header.stamp_ns = now_ns().max(e.exposure_ns);
        // SAFETY: write_into initialised the header and the bytes in use.
        let sample = unsafe { sample.assume_init() };
        if !ok || sample.send().is_err() {
            self.errors += 1;
        }
    }
}

enum Mode {
    /// Lockstep: rendered in the loop.
    Inline(Box<FramePublisher>),
    /// Real time: rendered by a worker thread.
    Worker {
        tx: Option<SyncSender<Exposure>>,
        handle: Option<JoinHandle<u64>>,
    },
}

/// The plant's rendered camera.
pub struct RenderedCamera {
    options: CameraOptions,
    period_ns: u64,
    next_exposure_sim_ns: u64,
    frame_seq: u64,
    mode: Mode,
    /// Exposures the worker was too busy to take.
    pub dropped: u64,
}

impl RenderedCamera {
    /// Opens the image publisher (in a worker thread unless `lockstep`).
    pub fn open(
        options: CameraOptions,
        plant: &Plant,
        names: &ServiceNames,
        lockstep: bool,
    ) -> Result<Self, String> {
        let cfg = plant.config();
        options.validate(cfg)?;
        let camera = scaled_intrinsics(
            &cfg.camera.intrinsics.wire(),
            options.width_px,
            options.height_px,
        );
        let render_opts = Options {
            noise_sigma: options.noise_sigma,
            seed: options.seed,
            ..Options::default()
        };
        let renderer =
            Renderer::new(options.target(cfg), render_opts).map_err(|e| e.to_string())?;
        let mode = if lockstep {
            Mode::Inline(Box::new(FramePublisher::open(
                names,
                renderer,
                camera,
                options.encoding,
            )?))
        } else {
            let (tx, rx) = sync_channel::<Exposure>(1);
            let (ready_tx, ready_rx) = sync_channel::<Result<(), String>>(1);
            let names = names.clone();
            let handle = std::thread::Builder::new()
                .name("camera".into())
                .spawn(move || worker(rx, ready_tx, &names, renderer, camera, options.encoding))
                .map_err(|e| format!("cannot start the camera thread: {e}"))?;
            ready_rx
                .recv()
                .map_err(|_| "the camera thread ended at start".to_string())??;
            Mode::Worker {
                tx: Some(tx),
                handle: Some(handle),
            }
        };
        Ok(Self {
            options,
            period_ns: (1e9 / options.rate_hz).round() as u64,
            next_exposure_sim_ns: 0,
            frame_seq: 0,
            mode,
            dropped: 0,
        })
    }

    pub fn options(&self) -> &CameraOptions {
        &self.options
    }

    /// Called after the plant published sample `seq` stamped `stamp_ns`:
    /// exposes a frame when the camera period has passed in simulated time.
    pub fn on_sample(&mut self, plant: &Plant, seq: u64, stamp_ns: u64) {
        let t = plant.time_ns();
        if t < self.next_exposure_sim_ns {
            return;
        }
        while self.next_exposure_sim_ns <= t {
            self.next_exposure_sim_ns += self.period_ns;
        }
        self.frame_seq += 1;
        let latency_ns = (self.options.latency_ms * 1e6) as u64;
        let e = Exposure {
            c_m_o: plant.c_m_o(),
            seq: self.frame_seq,
            joint_seq: seq,
            exposure_ns: stamp_ns,
            publish_at_ns: stamp_ns + latency_ns,
        };
        match &mut self.mode {
            Mode::Inline(p) => p.publish(&Exposure {
                publish_at_ns: 0,
                ..e
            }),
            Mode::Worker { tx: Some(tx), .. } => match tx.try_send(e) {
                Ok(()) => {}
                Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                    self.dropped += 1
                }
            },
            Mode::Worker { tx: None, .. } => {}
        }
    }

    /// Frames exposed so far.
    pub fn frames(&self) -> u64 {
        self.frame_seq
    }
}

impl Drop for RenderedCamera {
    fn drop(&mut self) {
        if let Mode::Worker { tx, handle } = &mut self.mode {
            drop(tx.take());
            if let Some(h) = handle.take() {
                let _ = h.join();
            }
        }
    }
}

/// The worker thread: opens its own node (iceoryx2 ports stay in the
/// thread that made them), then renders each exposure it receives.
fn worker(
    rx: Receiver<Exposure>,
    ready: SyncSender<Result<(), String>>,
    names: &ServiceNames,
    renderer: Renderer,
    camera: CameraIntrinsics,
    encoding: ImageEncoding,
) -> u64 {
    let mut p = match FramePublisher::open(names, renderer, camera, encoding) {
        Ok(p) => {
            let _ = ready.send(Ok(()));
            p
        }
        Err(e) => {
            let _ = ready.send(Err(e));
            return 0;
        }
    };
    while let Ok(e) = rx.recv() {
        p.publish(&e);
    }
    p.errors
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scaled_intrinsics_keep_the_field_of_view() {
        let base = CameraIntrinsics {
            px: 868.0,
            py: 869.0,
            u0: 319.5,
            v0: 239.5,
            width_px: 640.0,
            height_px: 480.0,
        };
        let c = scaled_intrinsics(&base, 1280, 960);
        assert_eq!(
            (c.px, c.u0, c.v0),
            (1736.0, 639.5, 479.5),
            "centre stays the centre"
        );
        let same = scaled_intrinsics(&base, 640, 480);
        assert_eq!(same, base);
    }

    #[test]
    fn options_out_of_range_are_refused() {
        let cfg = PlantConfig::default();
        let ok = CameraOptions {
            kind: RenderKind::Tag,
            width_px: 640,
            height_px: 480,
            rate_hz: 30.0,
            latency_ms: 20.0,
            noise_sigma: 2.0,
            tag_id: 0,
            encoding: ImageEncoding::Mono8,
            seed: 1,
        };
        assert!(ok.validate(&cfg).is_ok());
        for bad in [
            CameraOptions {
                width_px: 1281,
                ..ok
            },
            CameraOptions { rate_hz: 0.0, ..ok },
            CameraOptions {
                latency_ms: f64::NAN,
                ..ok
            },
            CameraOptions { tag_id: 587, ..ok },
            CameraOptions {
                noise_sigma: -1.0,
                ..ok
            },
        ] {
            assert!(bad.validate(&cfg).is_err(), "{bad:?}");
        }
    }
}
