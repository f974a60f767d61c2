"""PNG files of 8-bit grey or RGB frames, with the standard library only
(the plant's `--frames-out`, the folder `servod-vision` reads, and the
tests' detector check read them back)."""

import pathlib
import struct
import zlib

import numpy as np

SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour types of the two encodings.
GREY, RGB = 0, 2


def _chunk(kind: bytes, data: bytes) -> bytes:
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)


def encode(image: np.ndarray) -> bytes:
    """PNG bytes of an (h, w) grey or (h, w, 3) RGB uint8 image (no filter)."""
    img = np.ascontiguousarray(image, dtype=np.uint8)
    if img.ndim == 2:
        colour = GREY
    elif img.ndim == 3 and img.shape[2] == 3:
        colour = RGB
    else:
        raise ValueError(f"PNG of shape {img.shape}: expected (h, w) or (h, w, 3)")
    h, w = img.shape[:2]
    rows = img.reshape(h, -1)
    raw = np.hstack([np.zeros((h, 1), dtype=np.uint8), rows]).tobytes()
    header = struct.pack(">IIBBBBB", w, h, 8, colour, 0, 0, 0)
    return SIGNATURE + _chunk(b"IHDR", header) + _chunk(b"IDAT", zlib.compress(raw, 6)) + _chunk(b"IEND", b"")


def write(path, image: np.ndarray) -> None:
    pathlib.Path(path).write_bytes(encode(image))


def _paeth(a: int, b: int, c: int) -> int:
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def _unfilter(kind: int, line: bytearray, prev: bytes, bpp: int) -> None:
    if kind == 1:
        for i in range(bpp, len(line)):
            line[i] = (line[i] + line[i - bpp]) & 0xFF
    elif kind == 2:
        for i in range(len(line)):
            line[i] = (line[i] + prev[i]) & 0xFF
    elif kind == 3:
        for i in range(len(line)):
            left = line[i - bpp] if i >= bpp else 0
            line[i] = (line[i] + ((left + prev[i]) >> 1)) & 0xFF
    elif kind == 4:
        for i in range(len(line)):
            left = line[i - bpp] if i >= bpp else 0
            up_left = prev[i - bpp] if i >= bpp else 0
            line[i] = (line[i] + _paeth(left, prev[i], up_left)) & 0xFF
    elif kind != 0:
        raise ValueError(f"PNG filter type {kind} is not defined")


def decode(data: bytes) -> np.ndarray:
    """An 8-bit grey or RGB, non-interlaced PNG as an (h, w) or (h, w, 3) array."""
    if not data.startswith(SIGNATURE):
        raise ValueError("not a PNG file")
    pos, idat, header = len(SIGNATURE), b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            header = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        elif kind == b"IEND":
            break
    if header is None:
        raise ValueError("PNG without IHDR")
    w, h, depth, colour, _, _, interlace = header
    if depth != 8 or colour not in (GREY, RGB) or interlace:
        raise ValueError(f"PNG depth {depth}, colour type {colour}, interlace {interlace}: only 8-bit grey/RGB")
    bpp = 1 if colour == GREY else 3
    raw = zlib.decompress(idat)
    stride = w * bpp
    out = bytearray()
    prev = bytes(stride)
    for y in range(h):
        start = y * (stride + 1)
        line = bytearray(raw[start + 1 : start + 1 + stride])
        _unfilter(raw[start], line, prev, bpp)
        out += line
        prev = bytes(line)
    img = np.frombuffer(bytes(out), dtype=np.uint8)
    return img.reshape(h, w) if colour == GREY else img.reshape(h, w, 3)


def read(path) -> np.ndarray:
    return decode(pathlib.Path(path).read_bytes())
