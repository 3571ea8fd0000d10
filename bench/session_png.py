"""The session writer's PNG settings: encode ms and size per image kind, against zlib level 3.

    python bench/session_png.py [--frames 8] [--repeat 3]

Colour and depth frames of the synthetic world and, when ../shared/data is present, real Kinect
(PCL) colour and depth and Xtion depth (`bench/codecs.py`'s sets). Each is encoded with
`session_writer.PNG_PARAMS` and with the baseline measured in the same run (level 3, zlib's
default strategy, every filter tried: the writer's earlier setting); every encoding is decoded
back and must equal its frame (PNG is lossless whatever the settings). Medians over frames and
repeats; the ratio is baseline time / ours.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import importlib.util  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from services.sensor.session_writer import PNG_PARAMS  # noqa: E402
from services.sensor.world import SyntheticWorld  # noqa: E402

# bench/codecs.py's depth sets (its name is the standard library's codecs: load it by path)
_spec = importlib.util.spec_from_file_location(
    "codecs_bench", Path(__file__).with_name("codecs.py")
)
_codecs_bench = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(_codecs_bench)
frame_sets = _codecs_bench.frame_sets

BASELINE = [cv2.IMWRITE_PNG_COMPRESSION, 3]
SHARED = ROOT / ".." / "shared" / "data" / "rgbd-real" / "pcl_kinect"


def colour_sets(n: int) -> dict[str, list[np.ndarray]]:
    w = SyntheticWorld(seed=1, fps=30.0, seconds=max(n, 1))
    step = max(len(w) // n, 1)
    sets = {"synthetic": [w.render(i).color_bgr for i in range(0, len(w), step)][:n]}
    real = [cv2.imread(str(p), cv2.IMREAD_COLOR) for p in sorted(SHARED.glob("*_rgb.tiff"))[:n]]
    if real:
        sets["kinect_pcl"] = real
    return sets


def measure(frames: list[np.ndarray], params: list[int], repeat: int) -> tuple[float, float]:
    """(median encode ms, mean KiB) of `frames` with `params`; fails if a frame does not
    decode back to itself."""
    ms, size = [], []
    for img in frames:
        for _ in range(repeat):
            t = time.perf_counter()
            ok, buf = cv2.imencode(".png", img, params)
            ms.append((time.perf_counter() - t) * 1e3)
        if not ok or not np.array_equal(cv2.imdecode(buf, cv2.IMREAD_UNCHANGED), img):
            raise SystemExit("a PNG did not decode back to its frame")
        size.append(len(buf) / 1024)
    return float(np.median(ms)), float(np.mean(size))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=8)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args(argv)
    kinds = {"color": colour_sets(a.frames), "depth": frame_sets(a.frames)}
    print(
        f"{'kind':6s} {'set':11s} {'level 3 ms':>10s} {'ours ms':>8s} {'ratio':>6s} "
        f"{'level 3 KiB':>11s} {'ours KiB':>9s}"
    )
    for kind, sets in kinds.items():
        for name, frames in sets.items():
            frames = [f for f in frames if f is not None]
            base_ms, base_kib = measure(frames, BASELINE, a.repeat)
            ours_ms, ours_kib = measure(frames, PNG_PARAMS[kind], a.repeat)
            print(
                f"{kind:6s} {name:11s} {base_ms:10.1f} {ours_ms:8.1f} {base_ms / ours_ms:6.2f} "
                f"{base_kib:11.0f} {ours_kib:9.0f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
