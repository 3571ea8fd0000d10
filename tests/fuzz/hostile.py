"""Hostile inputs shared by the fuzz tests and bench/hostile_memory.py: PNG bombs, frames."""

from __future__ import annotations

import functools
import struct
import time
import zlib

import numpy as np

from schemas import CameraIntrinsics, RgbdFrame
from services.sensor.codecs import encode_color, encode_depth


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


@functools.lru_cache(maxsize=8)
def png_bomb(width: int, height: int, *, channels: int = 1) -> bytes:
    """A valid 8-bit PNG of ``width`` x ``height`` black pixels (grey, or BGR with channels=3):
    ~100 KB for 10000 x 10000, which a colour decode inflates to 300 MB.

    Compressed row by row, so making it never holds the image in memory; cached (slow to make).
    """
    colour_type = {1: 0, 3: 2}[channels]
    ihdr = struct.pack(">IIBBBBB", width, height, 8, colour_type, 0, 0, 0)
    comp = zlib.compressobj(9)
    row = b"\x00" * (1 + width * channels)  # filter byte 0, then the pixels
    idat = bytearray()
    for _ in range(height):
        idat += comp.compress(row)
    idat += comp.flush()
    return (
        b"\x89PNG\r\n\x1a\n"
        + _chunk(b"IHDR", ihdr)
        + _chunk(b"IDAT", bytes(idat))
        + _chunk(b"IEND", b"")
    )


def intrinsics(width: int, height: int) -> CameraIntrinsics:
    return CameraIntrinsics(
        width=width, height=height, fx=width * 0.9, fy=width * 0.9, cx=width / 2, cy=height / 2
    )


def frame(
    index: int,
    width: int = 64,
    height: int = 48,
    *,
    seed: int = 0,
    color: bytes | None = None,
    intr: CameraIntrinsics | None = None,
) -> RgbdFrame:
    """A valid RGB-D frame of a flat wall 2 m away with noise (``seed``), 30 fps."""
    rng = np.random.default_rng(seed + index)
    depth = (2000 + rng.integers(-5, 6, (height, width))).astype(np.uint16)
    bgr = rng.integers(0, 255, (height, width, 3), dtype=np.uint8)
    return RgbdFrame(
        frame_index=index,
        stream_time_s=index / 30.0,
        capture_time_s=time.time(),
        intrinsics=intr or intrinsics(width, height),
        color_codec="png",
        color=encode_color(bgr, "png") if color is None else color,
        depth_codec="zstd",
        depth=encode_depth(depth, "zstd"),
        fps=30.0,
    )
