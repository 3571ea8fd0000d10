"""Depth codec speed and ratio: encode / decode ms and compression ratio per codec.

    python bench/codecs.py [--frames 10] [--repeat 5]

Runs on synthetic frames and, when ../shared/data is present, on real Kinect (PCL) and Xtion
depth frames. The raw bytes (ratio 1.0, copy time) are the baseline measured in the same run.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from services.sensor.codecs import DEFAULT_DEPTH_CODEC, DEPTH_CODECS, decode_depth, encode_depth  # noqa: E402
from services.sensor.world import SyntheticWorld  # noqa: E402

SHARED = ROOT / ".." / "shared" / "data" / "rgbd-real"


def frame_sets(n: int) -> dict[str, list[np.ndarray]]:
    w = SyntheticWorld(seed=1, fps=30.0, seconds=max(n, 1))
    sets = {"synthetic": [w.render(i).depth_mm for i in range(0, len(w), max(len(w) // n, 1))][:n]}
    pcl = SHARED / "pcl_kinect"
    if pcl.exists():
        from services.sensor.importers import read_pcd

        _, f = read_pcd(pcl / "five_people.pcd")
        z = f["z"].reshape(480, 640)
        real = [np.where(np.isfinite(z), np.rint(z * 1000), 0).astype(np.uint16)]
        real += [cv2.imread(str(t), cv2.IMREAD_UNCHANGED) for t in sorted(pcl.glob("*_depth.tiff"))]
        sets["kinect_pcl"] = real
    xt = SHARED / "xtion_people" / "images1"
    if xt.exists():
        import scipy.io

        sets["xtion"] = [
            scipy.io.loadmat(str(p))["depth_array"].astype(np.uint16)
            for p in sorted(xt.glob("*.mat"))[:n]
        ]
    return sets


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", type=int, default=10)
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args(argv)
    print(f"{'set':11s} {'codec':11s} {'enc ms':>7s} {'dec ms':>7s} {'p95 dec':>7s} {'ratio':>6s}")
    for name, frames in frame_sets(a.frames).items():
        t0 = time.perf_counter()
        for _ in range(a.repeat):
            for d in frames:
                d.tobytes()
        base = (time.perf_counter() - t0) * 1e3 / (a.repeat * len(frames))
        print(f"{name:11s} {'raw (copy)':11s} {base:7.2f} {base:7.2f} {base:7.2f} {1.0:6.2f}")
        for codec in DEPTH_CODECS:
            enc, dec, size = [], [], 0
            for d in frames:
                for _ in range(a.repeat):
                    t0 = time.perf_counter()
                    b = encode_depth(d, codec)
                    t1 = time.perf_counter()
                    out = decode_depth(b, codec, d.shape)
                    t2 = time.perf_counter()
                    enc.append(t1 - t0)
                    dec.append(t2 - t1)
                assert np.array_equal(out, d)
                size += len(b)
            ratio = sum(d.nbytes for d in frames) / size
            mark = "  <- default" if codec == DEFAULT_DEPTH_CODEC else ""
            print(
                f"{name:11s} {codec:11s} {np.median(enc) * 1e3:7.2f} {np.median(dec) * 1e3:7.2f} "
                f"{np.percentile(dec, 95) * 1e3:7.2f} {ratio:6.2f}{mark}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
