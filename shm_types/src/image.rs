//! `ImageFrame`: one camera frame on `<ns>/image`, header and pixels in one
//! fixed-size shared-memory sample (zero copy: the publisher writes the
//! pixels into the loaned sample, the subscriber reads them in place).
//!
//! Why one fixed-size struct and not iceoryx2's slice payload with the
//! header as user header: every other payload of the contract is one
//! `#[repr(C)]` struct, so the C header, the Python ctypes module and the
//! layout tables describe this one like the others, and a subscriber in any
//! language maps it without knowing iceoryx2's slice API. The cost is that
//! every sample of the pool has the maximum size (2.76 MB for 1280×720 rgb8)
//! whatever the frame's size, so the image service keeps a small pool
//! (`services::qos::IMAGE_*`). Only `data_len` bytes are written and read:
//! [`ImageFrame::write_into`] never touches the rest of the sample.
//!
//! Pixel convention: row-major, the first byte is the top-left pixel; rows
//! are `stride_bytes` apart; rgb8 is R, G, B per pixel. The intrinsics are
//! those of `SensorSample::camera`: the centre of pixel (0, 0) is at
//! (u, v) = (0, 0) (ViSP's convention, not AprilTag's half-pixel one).
//!
//! [`FrameGate`] checks a received frame (sizes that add up, finite
//! intrinsics, stamps that do not go back) and counts what it refuses.

use crate::codes::wire_code;
use crate::{all_finite, CameraIntrinsics, UnknownCode, FORMAT_VERSION};
use core::mem::MaybeUninit;
use iceoryx2::prelude::ZeroCopySend;

/// Widest frame the payload carries, px.
pub const MAX_IMAGE_WIDTH: usize = 1280;
/// Tallest frame the payload carries, px.
pub const MAX_IMAGE_HEIGHT: usize = 720;
/// Capacity of `ImageFrame::data`: 1280 × 720 rgb8.
pub const MAX_IMAGE_BYTES: usize = 2_764_800;

const _: () = assert!(MAX_IMAGE_BYTES == MAX_IMAGE_WIDTH * MAX_IMAGE_HEIGHT * 3);

wire_code!(
    /// Pixel encoding of an `ImageFrame` (names as ROS/Foxglove spell them).
    ImageEncoding, "image encoding" {
        /// One byte per pixel, grey.
        Mono8 = 0,
        /// Three bytes per pixel: red, green, blue.
        Rgb8 = 1,
    }
);

impl ImageEncoding {
    /// Bytes per pixel.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Mono8 => 1,
            Self::Rgb8 => 3,
        }
    }

    /// The name ROS and Foxglove's `RawImage` use.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Mono8 => "mono8",
            Self::Rgb8 => "rgb8",
        }
    }
}

/// What describes the pixels of a frame.
#[derive(Debug, Clone, Copy, PartialEq, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ImageHeader")]
pub struct ImageHeader {
    pub format_version: u32,
    /// `ImageEncoding` code.
    pub encoding: u32,
    pub width_px: u32,
    pub height_px: u32,
    /// Bytes from the start of one row to the start of the next (≥ width × bytes per pixel).
    pub stride_bytes: u32,
    pub _pad: u32,
    /// Bytes of `ImageFrame::data` in use: stride × height.
    pub data_len: u64,
    /// Frame counter of the camera, increasing by one per frame taken.
    pub seq: u64,
    /// CLOCK_MONOTONIC at mid-exposure, ns: the instant the pixels show.
    pub exposure_stamp_ns: u64,
    /// CLOCK_MONOTONIC when the frame was published, ns (≥ exposure).
    pub stamp_ns: u64,
    /// Seq of the `JointState` taken at the exposure instant; 0 = unknown
    /// (a camera that does not know the robot's state).
    pub joint_seq: u64,
    /// Pinhole intrinsics of the frame (pixel centres at integer coordinates);
    /// `width_px`, `height_px` equal the header's.
    pub camera: CameraIntrinsics,
}

/// One camera frame published on `<ns>/image`.
#[derive(Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("servod::ImageFrame")]
pub struct ImageFrame {
    pub header: ImageHeader,
    /// Pixels, row-major from the top-left; only `header.data_len` bytes are meaningful.
    pub data: [u8; MAX_IMAGE_BYTES],
}

impl core::fmt::Debug for ImageFrame {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("ImageFrame")
            .field("header", &self.header)
            .field("data", &format_args!("[{} bytes]", self.header.data_len))
            .finish()
    }
}

/// Why a frame was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MalformedImage {
    /// Written by a build with another payload layout.
    FormatVersion(u32),
    /// An encoding code that names nothing.
    Encoding(UnknownCode),
    /// Width or height zero or beyond the payload's capacity.
    Size { width_px: u32, height_px: u32 },
    /// A row shorter than width × bytes per pixel.
    Stride { stride_bytes: u32, row_bytes: u64 },
    /// `data_len` is not stride × height (less: truncated), or beyond capacity.
    DataLen { data_len: u64, expected: u64 },
    /// Non-finite or non-positive focal lengths, non-finite principal point,
    /// or an intrinsics image size other than the header's.
    Intrinsics,
    /// Published before it was exposed.
    StampOrder,
    /// Exposure stamp earlier than the previous frame's.
    StampBackwards { stamp_ns: u64, previous_ns: u64 },
    /// Frame seq not above the previous frame's.
    SeqBackwards { seq: u64, previous: u64 },
}

impl core::fmt::Display for MalformedImage {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::FormatVersion(v) => write!(
                f,
                "image format version {v}, this build reads version {FORMAT_VERSION}"
            ),
            Self::Encoding(c) => write!(f, "{c}"),
            Self::Size {
                width_px,
                height_px,
            } => write!(
                f,
                "image size {width_px}×{height_px} is empty or beyond \
                 {MAX_IMAGE_WIDTH}×{MAX_IMAGE_HEIGHT}"
            ),
            Self::Stride {
                stride_bytes,
                row_bytes,
            } => write!(f, "stride {stride_bytes} B is shorter than a row ({row_bytes} B)"),
            Self::DataLen { data_len, expected } => write!(
                f,
                "data_len {data_len} B, stride × height is {expected} B (capacity {MAX_IMAGE_BYTES} B)"
            ),
            Self::Intrinsics => f.write_str(
                "camera intrinsics not finite, focal lengths not positive, or image size \
                 not the header's",
            ),
            Self::StampOrder => f.write_str("publication stamp before the exposure stamp"),
            Self::StampBackwards {
                stamp_ns,
                previous_ns,
            } => write!(
                f,
                "exposure stamp {stamp_ns} ns before the previous frame's {previous_ns} ns"
            ),
            Self::SeqBackwards { seq, previous } => {
                write!(f, "frame seq {seq} not after the previous {previous}")
            }
        }
    }
}

impl std::error::Error for MalformedImage {}

impl ImageHeader {
    /// A header for a tightly packed frame (stride = width × bytes per pixel).
    pub fn packed(
        encoding: ImageEncoding,
        width_px: u32,
        height_px: u32,
        camera: CameraIntrinsics,
    ) -> Self {
        let stride = width_px as u64 * encoding.bytes_per_pixel() as u64;
        Self {
            format_version: FORMAT_VERSION,
            encoding: encoding.code(),
            width_px,
            height_px,
            stride_bytes: stride.min(u32::MAX as u64) as u32,
            _pad: 0,
            data_len: stride * height_px as u64,
            seq: 0,
            exposure_stamp_ns: 0,
            stamp_ns: 0,
            joint_seq: 0,
            camera,
        }
    }

    /// The encoding, checked.
    pub fn encoding(&self) -> Result<ImageEncoding, MalformedImage> {
        ImageEncoding::try_from(self.encoding).map_err(MalformedImage::Encoding)
    }

    /// Checks everything a single frame can get wrong (not the order of frames).
    pub fn validate(&self) -> Result<ImageEncoding, MalformedImage> {
        if self.format_version != FORMAT_VERSION {
            return Err(MalformedImage::FormatVersion(self.format_version));
        }
        let encoding = self.encoding()?;
        let (w, h) = (self.width_px as u64, self.height_px as u64);
        if w == 0 || h == 0 || w > MAX_IMAGE_WIDTH as u64 || h > MAX_IMAGE_HEIGHT as u64 {
            return Err(MalformedImage::Size {
                width_px: self.width_px,
                height_px: self.height_px,
            });
        }
        let row_bytes = w * encoding.bytes_per_pixel() as u64;
        if (self.stride_bytes as u64) < row_bytes {
            return Err(MalformedImage::Stride {
                stride_bytes: self.stride_bytes,
                row_bytes,
            });
        }
        let expected = self.stride_bytes as u64 * h;
        if self.data_len != expected || expected > MAX_IMAGE_BYTES as u64 {
            return Err(MalformedImage::DataLen {
                data_len: self.data_len,
                expected,
            });
        }
        let c = &self.camera;
        let intrinsics_ok = all_finite(&[c.px, c.py, c.u0, c.v0])
            && c.px > 0.0
            && c.py > 0.0
            && c.width_px == w as f64
            && c.height_px == h as f64;
        if !intrinsics_ok {
            return Err(MalformedImage::Intrinsics);
        }
        if self.stamp_ns < self.exposure_stamp_ns {
            return Err(MalformedImage::StampOrder);
        }
        Ok(encoding)
    }
}

impl ImageFrame {
    /// The pixel bytes in use (empty when `data_len` is beyond capacity).
    pub fn pixels(&self) -> &[u8] {
        usize::try_from(self.header.data_len)
            .ok()
            .and_then(|n| self.data.get(..n))
            .unwrap_or(&[])
    }

    /// Writes `header` into an uninitialised sample (a loaned iceoryx2
    /// sample) and hands `fill` the `header.data_len` bytes of pixels, zeroed
    /// first; the rest of the 2.76 MB is left untouched, and nothing of
    /// frame size is built on the stack. A `data_len` beyond capacity is
    /// clamped to it (the header then fails validation on the reader's side).
    pub fn write_into(
        sample: &mut MaybeUninit<ImageFrame>,
        header: ImageHeader,
        fill: impl FnOnce(&mut [u8]),
    ) -> &mut ImageFrame {
        let len = usize::try_from(header.data_len)
            .unwrap_or(MAX_IMAGE_BYTES)
            .min(MAX_IMAGE_BYTES);
        let p = sample.as_mut_ptr();
        // SAFETY: `p` points to writable memory for one ImageFrame; the
        // header is written whole, `len` ≤ capacity bytes of data are zeroed
        // before a slice is made over them.
        unsafe {
            core::ptr::addr_of_mut!((*p).header).write(header);
            let data = core::ptr::addr_of_mut!((*p).data) as *mut u8;
            core::ptr::write_bytes(data, 0, len);
            fill(core::slice::from_raw_parts_mut(data, len));
            // The unwritten tail is plain bytes (every bit pattern valid);
            // readers only look at `data_len` bytes.
            &mut *p
        }
    }

    /// A zeroed frame on the heap (tests, tools; never in a loop).
    pub fn boxed_zeroed() -> Box<ImageFrame> {
        // SAFETY: all-zero bytes are a valid ImageFrame (integers, floats, bytes).
        unsafe {
            let layout = std::alloc::Layout::new::<ImageFrame>();
            let p = std::alloc::alloc_zeroed(layout) as *mut ImageFrame;
            if p.is_null() {
                std::alloc::handle_alloc_error(layout);
            }
            Box::from_raw(p)
        }
    }
}

/// The image service's port factory.
pub type ImageService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    iceoryx2::prelude::ipc::Service,
    ImageFrame,
    (),
>;

/// Opens (or creates) `<ns>/image` with its own settings
/// (`services::qos::IMAGE_*`): every publisher and subscriber uses this one
/// opener, so whichever process comes first, the settings agree.
pub fn open_image_service(
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
    name: &str,
) -> Result<ImageService, String> {
    use crate::services::qos;
    let service_name = iceoryx2::prelude::ServiceName::new(name)
        .map_err(|e| format!("invalid service name {name:?}: {e:?}"))?;
    node.service_builder(&service_name)
        .publish_subscribe::<ImageFrame>()
        .history_size(qos::IMAGE_HISTORY)
        .subscriber_max_buffer_size(qos::IMAGE_BUFFER)
        .max_publishers(qos::MAX_PUBLISHERS)
        .max_subscribers(qos::IMAGE_MAX_SUBSCRIBERS)
        .max_nodes(qos::MAX_NODES)
        .open_or_create()
        .map_err(|e| format!("cannot open publish-subscribe service `{name}`: {e:?}"))
}

/// Counts of refused frames, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ImageRejects {
    pub format: u64,
    pub size: u64,
    pub intrinsics: u64,
    pub stamps: u64,
}

impl ImageRejects {
    pub fn total(&self) -> u64 {
        self.format + self.size + self.intrinsics + self.stamps
    }
}

/// The reader's check of a stream of frames: each frame valid on its own,
/// seq increasing, exposure stamps never going back. A refused frame does
/// not move the reference: the next good frame is compared with the last
/// accepted one.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameGate {
    last: Option<(u64, u64)>,
    pub accepted: u64,
    pub rejects: ImageRejects,
}

impl FrameGate {
    /// Accepts or refuses `frame`, counting refusals.
    pub fn check(&mut self, frame: &ImageFrame) -> Result<ImageEncoding, MalformedImage> {
        match self.check_header(&frame.header) {
            Ok(e) => {
                self.accepted += 1;
                Ok(e)
            }
            Err(e) => {
                let r = &mut self.rejects;
                match e {
                    MalformedImage::FormatVersion(_) | MalformedImage::Encoding(_) => r.format += 1,
                    MalformedImage::Size { .. }
                    | MalformedImage::Stride { .. }
                    | MalformedImage::DataLen { .. } => r.size += 1,
                    MalformedImage::Intrinsics => r.intrinsics += 1,
                    MalformedImage::StampOrder
                    | MalformedImage::StampBackwards { .. }
                    | MalformedImage::SeqBackwards { .. } => r.stamps += 1,
                }
                Err(e)
            }
        }
    }

    fn check_header(&mut self, h: &ImageHeader) -> Result<ImageEncoding, MalformedImage> {
        let encoding = h.validate()?;
        if let Some((seq, stamp)) = self.last {
            if h.seq <= seq {
                return Err(MalformedImage::SeqBackwards {
                    seq: h.seq,
                    previous: seq,
                });
            }
            if h.exposure_stamp_ns < stamp {
                return Err(MalformedImage::StampBackwards {
                    stamp_ns: h.exposure_stamp_ns,
                    previous_ns: stamp,
                });
            }
        }
        self.last = Some((h.seq, h.exposure_stamp_ns));
        Ok(encoding)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(w: u32, h: u32) -> CameraIntrinsics {
        CameraIntrinsics {
            px: 600.0,
            py: 600.0,
            u0: w as f64 / 2.0,
            v0: h as f64 / 2.0,
            width_px: w as f64,
            height_px: h as f64,
        }
    }

    fn header(seq: u64, stamp: u64) -> ImageHeader {
        let mut h = ImageHeader::packed(ImageEncoding::Mono8, 640, 480, camera(640, 480));
        h.seq = seq;
        h.exposure_stamp_ns = stamp;
        h.stamp_ns = stamp + 5_000_000;
        h
    }

    #[test]
    fn encodings_are_checked_and_sized() {
        assert_eq!(ImageEncoding::try_from(1), Ok(ImageEncoding::Rgb8));
        assert!(ImageEncoding::try_from(2).is_err(), "unknown code refused");
        assert_eq!(ImageEncoding::Rgb8.bytes_per_pixel(), 3);
        let full = ImageHeader::packed(ImageEncoding::Rgb8, 1280, 720, camera(1280, 720));
        assert_eq!(
            full.validate(),
            Ok(ImageEncoding::Rgb8),
            "the largest frame fits"
        );
    }

    #[test]
    fn sizes_that_do_not_add_up_are_refused() {
        let mut h = header(1, 10);
        h.data_len -= 1;
        assert!(
            matches!(h.validate(), Err(MalformedImage::DataLen { .. })),
            "truncated"
        );
        let mut h = header(1, 10);
        h.stride_bytes = 639;
        assert!(matches!(h.validate(), Err(MalformedImage::Stride { .. })));
        let mut h = header(1, 10);
        h.width_px = 1281;
        assert!(matches!(h.validate(), Err(MalformedImage::Size { .. })));
        let mut h = ImageHeader::packed(ImageEncoding::Rgb8, 1280, 720, camera(1280, 720));
        h.stride_bytes = 3841;
        h.data_len = 3841 * 720;
        assert!(
            matches!(h.validate(), Err(MalformedImage::DataLen { .. })),
            "padding beyond capacity"
        );
        let mut h = header(1, 10);
        h.camera.px = f64::NAN;
        assert_eq!(h.validate(), Err(MalformedImage::Intrinsics));
        let mut h = header(1, 10);
        h.camera.width_px = 320.0;
        assert_eq!(h.validate(), Err(MalformedImage::Intrinsics));
        let mut h = header(1, 10);
        h.stamp_ns = 9;
        assert_eq!(h.validate(), Err(MalformedImage::StampOrder));
    }

    #[test]
    fn frames_going_back_are_refused_and_counted() {
        let mut frame = ImageFrame::boxed_zeroed();
        let mut gate = FrameGate::default();
        frame.header = header(1, 1_000);
        assert!(gate.check(&frame).is_ok());
        frame.header = header(2, 900);
        assert!(matches!(
            gate.check(&frame),
            Err(MalformedImage::StampBackwards { .. })
        ));
        frame.header = header(2, 2_000);
        frame.header.seq = 1;
        assert!(matches!(
            gate.check(&frame),
            Err(MalformedImage::SeqBackwards { .. })
        ));
        frame.header = header(3, 2_000);
        assert!(
            gate.check(&frame).is_ok(),
            "compared with the last accepted frame"
        );
        assert_eq!(gate.accepted, 2);
        assert_eq!(gate.rejects.stamps, 2);
    }

    #[test]
    fn write_into_fills_only_the_frame_and_reads_back() {
        let mut slot = Box::<ImageFrame>::new_uninit();
        let h = ImageHeader::packed(ImageEncoding::Mono8, 4, 2, camera(4, 2));
        let frame = ImageFrame::write_into(&mut slot, h, |px| {
            assert_eq!(px.len(), 8);
            px.iter_mut().enumerate().for_each(|(i, b)| *b = i as u8);
        });
        assert_eq!(frame.pixels(), &[0, 1, 2, 3, 4, 5, 6, 7]);
        assert_eq!(frame.header.validate(), Ok(ImageEncoding::Mono8));
    }

    use proptest::prelude::*;

    proptest! {
        /// Whatever the header holds, checking it never panics, and a frame
        /// it accepts has pixels that fit the payload and its own size.
        #[test]
        fn any_header_is_checked_without_panic(
            encoding in 0u32..4, w in 0u32..1400, h in 0u32..800,
            stride_extra in 0u32..8, len_delta in -4i64..4, version in 1u32..4,
            px in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), -10.0f64..2000.0],
            stamps in proptest::collection::vec((0u64..5, 0u64..1_000, 0u64..1_000), 1..8),
        ) {
            let mut frame = ImageFrame::boxed_zeroed();
            let mut gate = FrameGate::default();
            for (seq, exposure, delay) in stamps {
                let bpp = ImageEncoding::try_from(encoding).map_or(1, |e| e.bytes_per_pixel()) as u32;
                let stride = w * bpp + stride_extra;
                let hd = &mut frame.header;
                *hd = ImageHeader::packed(ImageEncoding::Mono8, w, h, camera(w, h));
                hd.format_version = version;
                hd.encoding = encoding;
                hd.stride_bytes = stride;
                hd.data_len = (stride as i64 * h as i64 + len_delta).max(0) as u64;
                hd.camera.px = px;
                hd.seq = seq;
                hd.exposure_stamp_ns = exposure;
                hd.stamp_ns = exposure + delay;
                let before = gate.rejects.total() + gate.accepted;
                if let Ok(e) = gate.check(&frame) {
                    let hd = &frame.header;
                    prop_assert_eq!(frame.pixels().len() as u64, hd.data_len);
                    prop_assert!(hd.data_len as usize <= MAX_IMAGE_BYTES);
                    prop_assert!(hd.stride_bytes as usize >= hd.width_px as usize * e.bytes_per_pixel());
                    prop_assert_eq!(len_delta, 0);
                    prop_assert!(px.is_finite() && px > 0.0);
                }
                prop_assert_eq!(gate.rejects.total() + gate.accepted, before + 1, "every frame counted");
            }
        }
    }
}
