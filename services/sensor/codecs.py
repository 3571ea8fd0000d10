"""Colour and lossless depth codecs for frames on the bus and on disk.

Depth codecs (all lossless for (H, W) uint16):
- "png16": 16-bit PNG (OpenCV, compression level 1);
- "zstd": zstandard (level 1) of the raw little-endian bytes;
- "zstd_delta": zstandard of horizontal differences (mod 2^16) of each row;
- "rvl": RVL (A. D. Wilson, "Fast lossless depth image compression", ISS 2017): run lengths of
  zeros and zigzag deltas of the non-zero values in 4-bit variable-length nibbles; vectorised
  numpy (only the walk over run headers in decoding is a Python loop);
- "rvl_zstd": RVL followed by zstandard level 1.

Every decoder takes ``max_pixels``: a PNG or JPEG header announcing more pixels (a "PNG bomb":
a few KB that inflate to gigabytes), or a shape above it, is refused before anything is
allocated.
"""

from __future__ import annotations

import threading

import cv2
import numpy as np
import zstandard

DEPTH_CODECS: tuple[str, ...] = ("png16", "zstd", "zstd_delta", "rvl", "rvl_zstd")
COLOR_CODECS: tuple[str, ...] = ("jpeg", "png")

#: Chosen by bench/codecs.py (640x480, one core of the 2-core dev box, median ms encode /
#: decode, ratio; synthetic | real Kinect (PCL) | real Xtion):
#:   zstd        1.1/0.5 x7.6 | 1.3/0.6 x7.4 | 1.4/0.5 x7.9
#:   zstd_delta  1.3/1.1 x6.9 | 1.5/1.3 x7.0 | 1.7/1.2 x6.6
#:   rvl_zstd    8.6/6.0 x5.7 | 7.5/4.9 x8.4 | 9.6/6.8 x6.2
#:   png16       7.5/2.4 x5.5 | 6.7/3.0 x6.1 | 7.6/3.5 x5.7
#:   rvl         8.3/5.8 x4.0 | 7.4/5.1 x4.0 | 10.6/9.0 x3.7
#: zstd decodes fastest (0.5 ms: perception pays it every frame) with the best or near-best
#: ratio: ~2.5 MB/s of depth at 30 Hz for under 5% of a core.
DEFAULT_DEPTH_CODEC = "zstd"

#: Decoding cap, pixels per image (4096 x 4096; a 640x480 camera frame is 0.3 M)
DEFAULT_MAX_PIXELS = 1 << 24
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
# JPEG start-of-frame markers (baseline, progressive, lossless...; not DHT C4, JPG C8, DAC CC)
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}

# zstandard (de)compressor objects are not thread-safe (a shared one crashed the sensor when
# the frame loop and a background reply compressed at once): one pair per thread.
_local = threading.local()


def _zc() -> zstandard.ZstdCompressor:
    c = getattr(_local, "zc", None)
    if c is None:
        c = _local.zc = zstandard.ZstdCompressor(level=1)
    return c


def _zd() -> zstandard.ZstdDecompressor:
    d = getattr(_local, "zd", None)
    if d is None:
        d = _local.zd = zstandard.ZstdDecompressor()
    return d


def _check_depth(depth: np.ndarray) -> np.ndarray:
    if not isinstance(depth, np.ndarray) or depth.dtype != np.uint16 or depth.ndim != 2:
        raise ValueError(
            f"depth must be a 2-D uint16 array, got "
            f"{getattr(depth, 'dtype', type(depth))} {getattr(depth, 'shape', '')}"
        )
    return np.ascontiguousarray(depth)


def _check_codec(codec: str, allowed: tuple[str, ...]) -> None:
    if codec not in allowed:
        raise ValueError(f"codec must be one of {', '.join(allowed)}, got {codec!r}")


# --- RVL ---------------------------------------------------------------------------------


def _vle_nibbles(values: np.ndarray) -> np.ndarray:
    """4-bit VLE of values < 2^32: 3 data bits per nibble, LSB first, bit 3 = more follows."""
    v = values.astype(np.uint32)
    n = np.ones(v.shape, np.int64)
    for k in range(1, 11):
        n += v >= (1 << (3 * k))
    starts = np.zeros(v.size, np.int64)
    np.cumsum(n[:-1], out=starts[1:])
    out = np.zeros(int(n.sum()), np.uint8)
    rest, idx, more = v, starts, n
    for _ in range(int(n.max()) if v.size else 0):
        out[idx] = (rest & 7).astype(np.uint8) | np.where(more > 1, 8, 0).astype(np.uint8)
        keep = more > 1  # only tokens with nibbles left go round again
        rest, idx, more = rest[keep] >> 3, idx[keep] + 1, more[keep] - 1
    return out


def rvl_encode(depth: np.ndarray) -> bytes:
    """RVL bytes of (H, W) uint16 depth (little-endian int32 words, first nibble highest)."""
    d = _check_depth(depth).ravel().astype(np.int64)
    nz = d != 0
    # runs alternate zeros / non-zeros, starting with a (possibly empty) zero run
    change = np.flatnonzero(np.diff(nz.astype(np.int8))) + 1
    bounds = np.concatenate([[0], change, [d.size]])
    lengths = np.diff(bounds)
    if d.size and nz[0]:
        lengths = np.concatenate([[0], lengths])
    if lengths.size % 2:
        lengths = np.concatenate([lengths, [0]])
    zeros, nonzeros = lengths[0::2], lengths[1::2]
    vals = d[nz]
    delta = np.diff(vals, prepend=0)
    zig = ((delta << 1) ^ (delta >> 63)).astype(np.uint32)
    k = zeros.size
    cum = np.concatenate([[0], np.cumsum(nonzeros)[:-1]])
    head = 2 * np.arange(k) + cum
    tokens = np.empty(2 * k + vals.size, np.uint32)
    is_head = np.zeros(tokens.size, bool)
    is_head[head] = True
    is_head[head + 1] = True
    tokens[head] = zeros
    tokens[head + 1] = nonzeros
    tokens[~is_head] = zig
    nib = _vle_nibbles(tokens)
    pad = (-nib.size) % 8
    nib = np.concatenate([nib, np.zeros(pad, np.uint8)]).reshape(-1, 8).astype(np.uint32)
    shifts = np.arange(28, -1, -4, dtype=np.uint32)
    words = np.bitwise_or.reduce(nib << shifts, axis=1).astype("<u4")
    return words.tobytes()


def rvl_decode(data: bytes, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) uint16 depth from RVL bytes."""
    n_px = int(shape[0]) * int(shape[1])
    words = np.frombuffer(data, dtype="<u4")
    shifts = np.arange(28, -1, -4, dtype=np.uint32)
    nib = ((words[:, None] >> shifts) & 15).astype(np.uint8).ravel()
    end = (nib & 8) == 0
    tok_id = np.zeros(nib.size, np.int64)
    tok_id[1:] = np.cumsum(end[:-1])
    start = np.ones(nib.size, bool)
    start[1:] = end[:-1]
    first = np.flatnonzero(start)
    pos = np.arange(nib.size) - first[tok_id]
    contrib = (nib & 7).astype(np.uint64) << (3 * pos).astype(np.uint64)
    n_tok = int(end.sum())
    m = tok_id < n_tok  # an unterminated trailing token (corrupt data) is dropped
    # per-token sums; contributions < 2^36 add exactly in float64
    vals = np.bincount(tok_id[m], weights=contrib[m].astype(np.float64), minlength=n_tok).astype(
        np.int64
    )
    heads, runs = [], []
    p, covered = 0, 0
    while covered < n_px:
        if p + 1 >= n_tok:
            raise ValueError("data: RVL stream ends early")
        z, nzc = int(vals[p]), int(vals[p + 1])
        heads.append(p)
        runs.append((z, nzc))
        covered += z + nzc
        p += 2 + nzc
    if covered != n_px:
        raise ValueError("data: RVL runs do not match shape")
    is_head = np.zeros(p, bool)
    hp = np.asarray(heads, np.int64)
    is_head[hp] = True
    is_head[hp + 1] = True
    zig = vals[:p][~is_head]
    delta = (zig >> 1) ^ -(zig & 1)
    values = np.cumsum(delta)
    rl = np.asarray(runs, np.int64).ravel()
    mask = np.repeat(np.tile([False, True], len(runs)), rl)
    out = np.zeros(n_px, np.uint16)
    out[mask] = values.astype(np.uint16)
    return out.reshape(shape)


# --- image headers --------------------------------------------------------------------------


def image_size(data: bytes) -> tuple[int, int]:
    """(width, height) in pixels from a PNG or JPEG header, without decoding; ValueError if none."""
    buf = bytes(data[:16]) if len(data) >= 16 else bytes(data)
    if buf.startswith(_PNG_MAGIC):
        if len(data) < 24 or bytes(data[12:16]) != b"IHDR":
            raise ValueError("data: PNG without an IHDR header")
        return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
    if buf.startswith(b"\xff\xd8"):
        view = memoryview(data)
        p = 2
        while p + 4 <= len(view):
            if view[p] != 0xFF:
                raise ValueError("data: JPEG marker expected")
            marker = view[p + 1]
            if marker == 0xFF:  # fill byte
                p += 1
                continue
            if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:  # markers without a length
                p += 2
                continue
            length = int.from_bytes(view[p + 2 : p + 4], "big")
            if marker in _JPEG_SOF:
                if p + 9 > len(view):
                    break
                h = int.from_bytes(view[p + 5 : p + 7], "big")
                w = int.from_bytes(view[p + 7 : p + 9], "big")
                return w, h
            if marker == 0xDA or length < 2:  # scan data before any frame header: corrupt
                break
            p += 2 + length
        raise ValueError("data: JPEG without a frame header")
    raise ValueError("data: not a JPEG/PNG image")


def check_image_size(data: bytes, *, max_pixels: int = DEFAULT_MAX_PIXELS) -> tuple[int, int]:
    """(width, height) of an encoded image; ValueError if empty or above ``max_pixels``."""
    w, h = image_size(data)
    if w <= 0 or h <= 0 or w * h > max_pixels:
        raise ValueError(
            f"data: image of {w}x{h} pixels exceeds the cap of {max_pixels} pixels or is empty"
        )
    return w, h


# --- public API ---------------------------------------------------------------------------


def encode_depth(depth: np.ndarray, codec: str = DEFAULT_DEPTH_CODEC) -> bytes:
    """Lossless bytes of (H, W) uint16 depth with one of DEPTH_CODECS."""
    _check_codec(codec, DEPTH_CODECS)
    d = _check_depth(depth)
    if codec == "png16":
        ok, buf = cv2.imencode(".png", d, [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise ValueError("depth: PNG encoding failed")
        return buf.tobytes()
    if codec == "zstd":
        return _zc().compress(d.astype("<u2").tobytes())
    if codec == "zstd_delta":
        diff = d.copy()
        diff[:, 1:] -= d[:, :-1]  # uint16 arithmetic wraps: exactly invertible
        return _zc().compress(diff.astype("<u2").tobytes())
    rvl = rvl_encode(d)
    return rvl if codec == "rvl" else _zc().compress(rvl)


def decode_depth(
    data: bytes, codec: str, shape: tuple[int, int], *, max_pixels: int = DEFAULT_MAX_PIXELS
) -> np.ndarray:
    """(H, W) uint16 depth from `encode_depth` bytes; ValueError on corrupt data or a shape
    of more than ``max_pixels``."""
    _check_codec(codec, DEPTH_CODECS)
    h, w = int(shape[0]), int(shape[1])
    if h <= 0 or w <= 0 or h * w > max_pixels:
        raise ValueError(f"shape: {h}x{w} depth exceeds the cap of {max_pixels} pixels or is empty")
    try:
        if codec == "png16":
            if check_image_size(data, max_pixels=max_pixels) != (w, h):
                raise ValueError("data: not a 16-bit PNG of the given shape")
            d = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
            if d is None or d.dtype != np.uint16 or d.shape != (h, w):
                raise ValueError("data: not a 16-bit PNG of the given shape")
            return d
        if codec in ("zstd", "zstd_delta"):
            raw = _zd().decompress(data, max_output_size=2 * h * w)
            if len(raw) != 2 * h * w:
                raise ValueError("data: decompressed size does not match shape")
            d = np.frombuffer(raw, "<u2").reshape(h, w).astype(np.uint16)
            if codec == "zstd_delta":
                d = np.cumsum(d, axis=1, dtype=np.uint16)
            return d
        raw = data if codec == "rvl" else _zd().decompress(data, max_output_size=8 * h * w + 64)
        return rvl_decode(raw, (h, w))
    except zstandard.ZstdError as exc:
        raise ValueError(f"data: corrupt {codec} stream ({exc})") from None


def encode_color(bgr: np.ndarray, codec: str = "jpeg", *, quality: int = 90) -> bytes:
    """JPEG or PNG bytes of an (H, W, 3) uint8 BGR image."""
    _check_codec(codec, COLOR_CODECS)
    if (
        not isinstance(bgr, np.ndarray)
        or bgr.dtype != np.uint8
        or bgr.ndim != 3
        or bgr.shape[2] != 3
    ):
        raise ValueError(f"bgr must be an (H, W, 3) uint8 array, got {getattr(bgr, 'shape', bgr)}")
    params = (
        [cv2.IMWRITE_JPEG_QUALITY, int(quality)]
        if codec == "jpeg"
        else [cv2.IMWRITE_PNG_COMPRESSION, 1]
    )
    ok, buf = cv2.imencode(".jpg" if codec == "jpeg" else ".png", bgr, params)
    if not ok:
        raise ValueError("bgr: encoding failed")
    return buf.tobytes()


def decode_color(data: bytes, *, max_pixels: int = DEFAULT_MAX_PIXELS) -> np.ndarray:
    """(H, W, 3) uint8 BGR from JPEG or PNG bytes; ValueError if not an image or if its header
    announces more than ``max_pixels`` pixels (checked before decoding)."""
    check_image_size(data, max_pixels=max_pixels)
    img = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("data: not a JPEG/PNG image, cannot be decoded")
    return img
