//! Where frames come from:
//!
//! - [`ImageServiceSource`]: `<ns>/image` (a rendering plant, a camera
//!   driver): zero copy, every frame checked by `FrameGate` (refused ones
//!   counted, never detected on);
//! - [`FolderSource`]: a folder of PNG frames (grey or RGB, 8 bit) read in
//!   name order, with a sidecar `frames.json` giving the intrinsics and,
//!   optionally, each frame's exposure stamp and joint seq;
//! - `V4l2Source` (cargo feature `v4l2`, module `v4l2`): a V4L2 camera.

use crate::detect::FrameView;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use realtime::clock::now_ns;
use serde::Deserialize;
use shm_types::image::open_image_service;
use shm_types::{CameraIntrinsics, FrameGate, ImageEncoding, ImageFrame, ServiceNames};
use std::path::{Path, PathBuf};

/// What a frame says about when it was taken.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct FrameMeta {
    /// The source's frame counter.
    pub seq: u64,
    /// Mid-exposure, CLOCK_MONOTONIC ns.
    pub exposure_ns: u64,
    /// When the source published it (0 = not known).
    pub published_ns: u64,
    /// `JointState` seq at exposure, 0 = unknown.
    pub joint_seq: u64,
}

/// The outcome of asking a source for a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Next {
    /// A frame was handed to the callback.
    Frame,
    /// Nothing yet (the caller waits a little).
    Idle,
    /// The source has no more frames.
    End,
}

/// A source failure.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SourceError(pub String);

fn err(e: impl std::fmt::Display) -> SourceError {
    SourceError(e.to_string())
}

/// A source of frames.
pub trait FrameSource {
    /// Hands the next frame to `on_frame`.
    fn next_frame(
        &mut self,
        on_frame: &mut dyn FnMut(&FrameView, &FrameMeta),
    ) -> Result<Next, SourceError>;

    /// Frames received but refused (malformed), so far.
    fn rejected(&self) -> u64 {
        0
    }
}

/// Frames from `<ns>/image`.
pub struct ImageServiceSource {
    _node: Node<ipc::Service>,
    subscriber: Subscriber<ipc::Service, ImageFrame, ()>,
    pub gate: FrameGate,
    pub receive_errors: u64,
}

impl ImageServiceSource {
    pub fn open(names: &ServiceNames) -> Result<Self, SourceError> {
        let node_name = NodeName::new("servod-vision").map_err(|e| err(format!("{e:?}")))?;
        let node = shm_types::iox2_root::create_named_node(Some(&node_name)).map_err(err)?;
        let subscriber = open_image_service(&node, &names.image)
            .map_err(err)?
            .subscriber_builder()
            .buffer_size(shm_types::services::qos::IMAGE_BUFFER)
            .create()
            .map_err(|e| err(format!("cannot subscribe to `{}`: {e:?}", names.image)))?;
        Ok(Self {
            _node: node,
            subscriber,
            gate: FrameGate::default(),
            receive_errors: 0,
        })
    }

    /// The file descriptor of nothing: iceoryx2 subscribers have no event of
    /// their own, so the caller polls (`Next::Idle`) at a fine period.
    fn take_newest(&mut self) -> Option<iceoryx2::sample::Sample<ipc::Service, ImageFrame, ()>> {
        // The newest frame wins: older queued ones are dropped (a detector
        // behind the camera must not fall further behind).
        let mut newest = None;
        loop {
            match self.subscriber.receive() {
                Ok(Some(s)) => newest = Some(s),
                Ok(None) => return newest,
                Err(_) => {
                    self.receive_errors += 1;
                    return newest;
                }
            }
        }
    }
}

impl FrameSource for ImageServiceSource {
    fn next_frame(
        &mut self,
        on_frame: &mut dyn FnMut(&FrameView, &FrameMeta),
    ) -> Result<Next, SourceError> {
        let Some(sample) = self.take_newest() else {
            return Ok(Next::Idle);
        };
        let frame: &ImageFrame = &sample;
        let Ok(encoding) = self.gate.check(frame) else {
            return Ok(Next::Idle);
        };
        let h = &frame.header;
        let view = FrameView {
            encoding,
            width_px: h.width_px as usize,
            height_px: h.height_px as usize,
            stride_bytes: h.stride_bytes as usize,
            pixels: frame.pixels(),
            camera: h.camera,
        };
        let meta = FrameMeta {
            seq: h.seq,
            exposure_ns: h.exposure_stamp_ns,
            published_ns: h.stamp_ns,
            joint_seq: h.joint_seq,
        };
        on_frame(&view, &meta);
        Ok(Next::Frame)
    }

    fn rejected(&self) -> u64 {
        self.gate.rejects.total()
    }
}

/// The sidecar of a PNG folder (`frames.json`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sidecar {
    /// Pinhole intrinsics (pixel centres at integers), px.
    pub px: f64,
    pub py: f64,
    pub u0: f64,
    pub v0: f64,
    /// Per-frame stamps by file name; a frame not listed is stamped when read.
    #[serde(default)]
    pub frames: Vec<SidecarFrame>,
}

/// One frame's stamps in the sidecar.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SidecarFrame {
    pub file: String,
    pub exposure_ns: u64,
    #[serde(default)]
    pub joint_seq: u64,
}

/// Frames from a folder of PNG files.
#[derive(Debug)]
pub struct FolderSource {
    files: Vec<PathBuf>,
    next: usize,
    sidecar: Sidecar,
    pixels: Vec<u8>,
    /// Files that could not be decoded (skipped).
    pub rejected: u64,
}

/// A decoded PNG: (encoding, width, height, pixels).
pub fn read_png(path: &Path) -> Result<(ImageEncoding, usize, usize, Vec<u8>), SourceError> {
    let file = std::fs::File::open(path).map_err(|e| err(format!("{}: {e}", path.display())))?;
    let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
    decoder.set_transformations(png::Transformations::STRIP_16 | png::Transformations::EXPAND);
    let mut reader = decoder
        .read_info()
        .map_err(|e| err(format!("{}: {e}", path.display())))?;
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .map_err(|e| err(format!("{}: {e}", path.display())))?;
    let (w, h) = (info.width as usize, info.height as usize);
    buf.truncate(info.buffer_size());
    let encoding = match info.color_type {
        png::ColorType::Grayscale => ImageEncoding::Mono8,
        png::ColorType::Rgb => ImageEncoding::Rgb8,
        png::ColorType::Rgba => {
            buf = buf
                .chunks_exact(4)
                .flat_map(|p| [p[0], p[1], p[2]])
                .collect();
            ImageEncoding::Rgb8
        }
        png::ColorType::GrayscaleAlpha => {
            buf = buf.chunks_exact(2).map(|p| p[0]).collect();
            ImageEncoding::Mono8
        }
        other => {
            return Err(err(format!(
                "{}: PNG colour type {other:?}",
                path.display()
            )))
        }
    };
    Ok((encoding, w, h, buf))
}

/// Writes a mono8 or rgb8 frame as PNG.
pub fn write_png(
    path: &Path,
    encoding: ImageEncoding,
    width: usize,
    height: usize,
    pixels: &[u8],
) -> Result<(), SourceError> {
    let file = std::fs::File::create(path).map_err(|e| err(format!("{}: {e}", path.display())))?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(match encoding {
        ImageEncoding::Mono8 => png::ColorType::Grayscale,
        ImageEncoding::Rgb8 => png::ColorType::Rgb,
    });
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(err)?;
    w.write_image_data(&pixels[..width * height * encoding.bytes_per_pixel()])
        .map_err(err)
}

impl FolderSource {
    /// Lists `dir/*.png` (name order) and reads `dir/frames.json`.
    pub fn open(dir: &Path) -> Result<Self, SourceError> {
        let sidecar_path = dir.join("frames.json");
        let text = std::fs::read_to_string(&sidecar_path).map_err(|e| {
            err(format!(
                "{}: {e} (the folder needs its sidecar)",
                sidecar_path.display()
            ))
        })?;
        let sidecar: Sidecar = serde_json::from_str(&text)
            .map_err(|e| err(format!("{}: {e}", sidecar_path.display())))?;
        let finite = shm_types::all_finite(&[sidecar.px, sidecar.py, sidecar.u0, sidecar.v0]);
        if !(finite && sidecar.px > 0.0 && sidecar.py > 0.0) {
            return Err(err(format!(
                "{}: intrinsics must be finite, focal lengths positive",
                sidecar_path.display()
            )));
        }
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| err(format!("{}: {e}", dir.display())))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x.eq_ignore_ascii_case("png")))
            .collect();
        files.sort();
        Ok(Self {
            files,
            next: 0,
            sidecar,
            pixels: Vec::new(),
            rejected: 0,
        })
    }

    pub fn len(&self) -> usize {
        self.files.len()
    }

    pub fn is_empty(&self) -> bool {
        self.files.is_empty()
    }
}

impl FrameSource for FolderSource {
    fn next_frame(
        &mut self,
        on_frame: &mut dyn FnMut(&FrameView, &FrameMeta),
    ) -> Result<Next, SourceError> {
        while let Some(path) = self.files.get(self.next).cloned() {
            self.next += 1;
            let Ok((encoding, w, h, pixels)) = read_png(&path) else {
                self.rejected += 1;
                continue;
            };
            self.pixels = pixels;
            let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
            let listed = self.sidecar.frames.iter().find(|f| f.file == name);
            let now = now_ns();
            let meta = FrameMeta {
                seq: self.next as u64,
                exposure_ns: listed.map_or(now, |f| f.exposure_ns),
                published_ns: 0,
                joint_seq: listed.map_or(0, |f| f.joint_seq),
            };
            let s = &self.sidecar;
            let view = FrameView {
                encoding,
                width_px: w,
                height_px: h,
                stride_bytes: w * encoding.bytes_per_pixel(),
                pixels: &self.pixels,
                camera: CameraIntrinsics {
                    px: s.px,
                    py: s.py,
                    u0: s.u0,
                    v0: s.v0,
                    width_px: w as f64,
                    height_px: h as f64,
                },
            };
            on_frame(&view, &meta);
            return Ok(Next::Frame);
        }
        Ok(Next::End)
    }

    fn rejected(&self) -> u64 {
        self.rejected
    }
}
