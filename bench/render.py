"""Synthetic world render speed: one 640x480 frame (geometry, sensor model, truth), one core.

    python bench/render.py [--frames 60] [--seeds 3]

Prints median / p95 ms per frame against a baseline measured in the same run (the static room
ray-cast done once per session, i.e. what a frame would cost without the precomputation),
then the mean per-part breakdown. Target: well under 33 ms (30 Hz live).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from services.sensor.world import SyntheticWorld  # noqa: E402
from services.sensor.world.scene import render_room  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--seeds", type=int, default=3)
    a = p.parse_args(argv)
    times, parts = [], {}
    room_ms = []
    for seed in range(a.seeds):
        w = SyntheticWorld(seed=seed, fps=30.0, seconds=a.frames / 3.0)
        t0 = time.perf_counter()
        render_room(w.script.room, w.camera, w.intr)
        room_ms.append((time.perf_counter() - t0) * 1e3)
        step = max(len(w) // a.frames, 1)
        w.render(0)  # warm up
        for i in range(0, len(w), step):
            t0 = time.perf_counter()
            w.render(i, timings=parts)
            times.append((time.perf_counter() - t0) * 1e3)
    t = np.array(times)
    print(f"frames: {len(t)}  (640x480, {a.seeds} seeds)")
    print(f"render frame   median {np.median(t):6.2f} ms   p95 {np.percentile(t, 95):6.2f} ms")
    print(
        f"baseline: room ray-cast per frame (if not precomputed) median "
        f"{np.median(room_ms):6.1f} ms"
        f" -> x{np.median(room_ms) / np.median(t):.1f} slower"
    )
    print("per part (mean ms per frame):")
    for k, v in sorted(parts.items(), key=lambda kv: -kv[1]):
        print(f"  {k:18s} {v / len(t):6.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
