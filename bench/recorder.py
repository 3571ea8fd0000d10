"""Cost of the Foxglove channels: conversion ms per message and bytes written, per kind.

    python bench/recorder.py [--frames 60]

Synthetic 640x480 frames (JPEG q90 colour, zstd depth) go through FoxgloveConverter as the
recorder's writer thread does; the exact bus payload's bytes are the baseline. Prints medians
and the ratio of Foxglove bytes to bus bytes (before the MCAP file's own zstd chunks).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from schemas import codec, topics  # noqa: E402
from services.recorder.foxglove_channels import FoxgloveConverter  # noqa: E402
from services.sensor.codecs import encode_color, encode_depth  # noqa: E402
from services.sensor.world import SyntheticWorld  # noqa: E402
from tests.foundation.test_schemas import EXAMPLES, INTR  # noqa: E402


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=60)
    args = p.parse_args()
    world = SyntheticWorld(seed=1, fps=15.0, seconds=max(args.frames / 15.0, 1.0))
    conv = FoxgloveConverter("robot1")
    key = topics.RGBD_FRAME.key("robot1")
    ms, bus_bytes, fox_bytes = [], [], []
    for i in range(min(args.frames, len(world))):
        f = world.render(i)
        frame = EXAMPLES[0].model_copy(
            update={
                "frame_index": i,
                "intrinsics": INTR,
                "color": encode_color(f.color_bgr),
                "depth_codec": "zstd",
                "depth": encode_depth(f.depth_mm, "zstd"),
            }
        )
        payload = codec.encode(frame)
        t0 = time.perf_counter()
        out = conv.convert(key, payload, time.time_ns())
        ms.append((time.perf_counter() - t0) * 1e3)
        bus_bytes.append(len(payload))
        fox_bytes.append(sum(len(m.data) for m in out))
    print(
        f"rgbd frame -> colour + depth + calibration + JSON: median "
        f"{statistics.median(ms):.2f} ms, p95 {sorted(ms)[int(0.95 * len(ms))]:.2f} ms; "
        f"bus {statistics.median(bus_bytes) / 1e3:.0f} KB, Foxglove "
        f"{statistics.median(fox_bytes) / 1e3:.0f} KB "
        f"(x{statistics.median(fox_bytes) / statistics.median(bus_bytes):.1f})"
    )
    for msg in EXAMPLES[1:]:
        t = next((t for t in topics.ALL_TOPICS if isinstance(msg, t.message)), None)
        if t is None:
            continue
        payload = codec.encode(msg)
        times = []
        for _ in range(200):
            t0 = time.perf_counter()
            conv.convert(t.key("robot1"), payload, 1)
            times.append((time.perf_counter() - t0) * 1e3)
        print(f"{t.suffix:<32} median {statistics.median(times):.3f} ms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
