"""The `image` service in Python: a camera's or a rendering plant's side
(`ImagePublisher`) and a reader's (`ImageSubscriber`), on the generated
`wire.ImageFrame` (header and pixels in one fixed-size sample).

    pub = ImagePublisher("servod")
    pub.publish(img, exposure_stamp_ns, intrinsics, joint_seq=seq)   # img: (h, w) mono8 or (h, w, 3) rgb8

The publisher writes the header and the frame's bytes straight into the
loaned shared-memory sample (one copy, from the numpy array; the unused tail
of the 2.76 MB payload is not touched) and refuses what a subscriber would
refuse (`shm_types::image::ImageHeader::validate` and `FrameGate`): a size
beyond 1280 × 720, non-finite or non-positive intrinsics, an intrinsics
image size other than the frame's, an exposure stamp before the previous
frame's or after the publication. Intrinsics use integer pixel centres
(pixel (0, 0)'s centre at (u, v) = (0, 0)).
"""

import ctypes
import math

import numpy as np

from . import transport, wire

#: numpy dtype of the pixels and bytes per pixel, by encoding.
ENCODINGS = {"mono8": (wire.ImageEncoding.MONO8, 1), "rgb8": (wire.ImageEncoding.RGB8, 3)}


def image_service(node, namespace: str):
    """Opens (or creates) `<namespace>/image` with exactly the Rust opener's
    settings (`shm_types::image::open_image_service`)."""
    q = wire.QOS
    return (
        node.service_builder(transport.service_name(namespace, "image"))
        .publish_subscribe(wire.ImageFrame)
        .history_size(q["image_history"])
        .subscriber_max_buffer_size(q["image_buffer"])
        .max_publishers(q["max_publishers"])
        .max_subscribers(q["image_max_subscribers"])
        .max_nodes(q["max_nodes"])
        .open_or_create()
    )


def check_intrinsics(camera, width: int, height: int) -> str | None:
    """Why these intrinsics cannot go with a width × height frame, or None."""
    values = (camera.px, camera.py, camera.u0, camera.v0)
    if not all(math.isfinite(v) for v in values) or camera.px <= 0 or camera.py <= 0:
        return "camera intrinsics not finite or focal lengths not positive"
    if camera.width_px != width or camera.height_px != height:
        return f"intrinsics for {camera.width_px}x{camera.height_px}, frame {width}x{height}"
    return None


def intrinsics(px: float, py: float, u0: float, v0: float, width: int, height: int) -> "wire.CameraIntrinsics":
    c = wire.CameraIntrinsics()
    c.px, c.py, c.u0, c.v0, c.width_px, c.height_px = px, py, u0, v0, float(width), float(height)
    return c


class ImagePublisher:
    """Publishes frames on `<namespace>/image`; counts what it refused."""

    def __init__(self, namespace: str, node=None, node_name: str = "python-camera"):
        self.node = node if node is not None else transport.node(node_name)
        self._pub = (
            image_service(self.node, namespace)
            .publisher_builder()
            .backpressure_strategy(transport.iox2.BackpressureStrategy.DiscardData)
            .create()
        )
        self.seq = 0
        self.last_exposure_ns = None
        self.published = 0
        self.refused = 0
        self.last_refusal = None
        self._data_offset = wire.ImageFrame.data.offset

    def header(self, image: np.ndarray, exposure_stamp_ns: int, camera, joint_seq: int, stamp_ns: int):
        """The frame's header, or a ValueError saying why it must not be sent."""
        if image.dtype != np.uint8:
            raise ValueError(f"pixels of dtype {image.dtype}: expected uint8")
        if image.ndim == 2:
            encoding, bpp = ENCODINGS["mono8"]
        elif image.ndim == 3 and image.shape[2] == 3:
            encoding, bpp = ENCODINGS["rgb8"]
        else:
            raise ValueError(f"image of shape {image.shape}: expected (h, w) mono8 or (h, w, 3) rgb8")
        h, w = image.shape[:2]
        if not (0 < w <= wire.MAX_IMAGE_WIDTH and 0 < h <= wire.MAX_IMAGE_HEIGHT):
            raise ValueError(f"image size {w}x{h} is empty or beyond {wire.MAX_IMAGE_WIDTH}x{wire.MAX_IMAGE_HEIGHT}")
        why = check_intrinsics(camera, w, h)
        if why is not None:
            raise ValueError(why)
        if stamp_ns < exposure_stamp_ns:
            raise ValueError("publication stamp before the exposure stamp")
        if self.last_exposure_ns is not None and exposure_stamp_ns < self.last_exposure_ns:
            raise ValueError(f"exposure stamp {exposure_stamp_ns} ns before the previous {self.last_exposure_ns} ns")
        hd = wire.ImageHeader()
        hd.format_version = wire.FORMAT_VERSION
        hd.encoding = int(encoding)
        hd.width_px, hd.height_px = w, h
        hd.stride_bytes = w * bpp
        hd.data_len = w * bpp * h
        hd.exposure_stamp_ns = exposure_stamp_ns
        hd.stamp_ns = stamp_ns
        hd.joint_seq = joint_seq
        hd.camera = camera
        return hd

    def publish(self, image: np.ndarray, exposure_stamp_ns: int, camera, joint_seq: int = 0,
                stamp_ns: int | None = None) -> int | None:
        """Sends one frame (seq assigned here); returns its seq, or None when
        refused (counted in `refused`, the reason in `last_refusal`)."""
        stamp = transport.now_ns() if stamp_ns is None else stamp_ns
        try:
            hd = self.header(image, exposure_stamp_ns, camera, joint_seq, stamp)
        except ValueError as e:
            self.refused += 1
            self.last_refusal = str(e)
            return None
        self.seq += 1
        hd.seq = self.seq
        pixels = np.ascontiguousarray(image)
        sample = self._pub.loan_uninit()
        base = sample.payload_ptr
        ctypes.memmove(base, ctypes.byref(hd), ctypes.sizeof(hd))
        ctypes.memmove(base + self._data_offset, pixels.ctypes.data, int(hd.data_len))
        sample.assume_init().send()
        self.last_exposure_ns = exposure_stamp_ns
        self.published += 1
        return self.seq


class ImageSubscriber:
    """Receives frames from `<namespace>/image` as (header, pixels) pairs,
    the pixels copied out of shared memory into a numpy array."""

    def __init__(self, namespace: str, node=None, node_name: str = "python-image-reader"):
        self.node = node if node is not None else transport.node(node_name)
        self._sub = (
            image_service(self.node, namespace).subscriber_builder().buffer_size(wire.QOS["image_buffer"]).create()
        )
        self._data_offset = wire.ImageFrame.data.offset
        self.refused = 0
        self.last_refusal = None

    def receive(self):
        """The next valid frame, or None when none is pending: (wire.ImageHeader,
        (h, w) or (h, w, 3) uint8 array). Malformed frames are skipped and
        counted (`refused`, `last_refusal`)."""
        while True:
            sample = self._sub.receive()
            if sample is None:
                return None
            base = sample.payload_ptr
            hd = wire.ImageHeader.from_buffer_copy(ctypes.string_at(base, ctypes.sizeof(wire.ImageHeader)))
            why = validate_header(hd)
            if why is not None:
                sample.delete()
                self.refused += 1
                self.last_refusal = why
                continue
            data = np.frombuffer(ctypes.string_at(base + self._data_offset, int(hd.data_len)), dtype=np.uint8)
            sample.delete()
            bpp = ENCODINGS["rgb8"][1] if hd.encoding == int(wire.ImageEncoding.RGB8) else 1
            rows = data.reshape(hd.height_px, hd.stride_bytes)[:, : hd.width_px * bpp]
            img = rows.reshape(hd.height_px, hd.width_px, 3) if bpp == 3 else rows
            return hd, np.ascontiguousarray(img)


def validate_header(hd) -> str | None:
    """`ImageHeader::validate` in Python: why a frame is malformed, or None."""
    if hd.format_version != wire.FORMAT_VERSION:
        return f"image format version {hd.format_version}, expected {wire.FORMAT_VERSION}"
    codes = {int(e): bpp for e, bpp in ENCODINGS.values()}
    if hd.encoding not in codes:
        return f"unknown image encoding {hd.encoding}"
    w, h = int(hd.width_px), int(hd.height_px)
    if not (0 < w <= wire.MAX_IMAGE_WIDTH and 0 < h <= wire.MAX_IMAGE_HEIGHT):
        return f"image size {w}x{h} is empty or beyond {wire.MAX_IMAGE_WIDTH}x{wire.MAX_IMAGE_HEIGHT}"
    if hd.stride_bytes < w * codes[hd.encoding]:
        return f"stride {hd.stride_bytes} B is shorter than a row"
    expected = int(hd.stride_bytes) * h
    if hd.data_len != expected or expected > wire.MAX_IMAGE_BYTES:
        return f"data_len {hd.data_len} B, stride x height is {expected} B"
    why = check_intrinsics(hd.camera, w, h)
    if why is not None:
        return why
    if hd.stamp_ns < hd.exposure_stamp_ns:
        return "publication stamp before the exposure stamp"
    return None
