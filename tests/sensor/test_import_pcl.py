"""accessibot import pcl on a small organised cloud written here: depth back in millimetres,
holes as 0, the intrinsics fitted back."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry.camera import Intrinsics
from services.sensor.importers import import_pcl
from services.sensor.session_format import SessionReader

K = Intrinsics(width=16, height=12, fx=14.0, fy=14.5, cx=7.5, cy=5.5)


def _write_ascii_pcd(path, pts: np.ndarray) -> None:
    h, w, _ = pts.shape
    head = [
        "# .PCD v0.7 - Point Cloud Data file format",
        "VERSION 0.7",
        "FIELDS x y z",
        "SIZE 4 4 4",
        "TYPE F F F",
        "COUNT 1 1 1",
        f"WIDTH {w}",
        f"HEIGHT {h}",
        "VIEWPOINT 0 0 0 1 0 0 0",
        f"POINTS {w * h}",
        "DATA ascii",
    ]
    rows = [" ".join(f"{v:.9g}" for v in p) for p in pts.reshape(-1, 3)]
    path.write_text("\n".join(head + rows) + "\n")


def test_cloud_becomes_a_millimetre_session(tmp_path):
    rng = np.random.default_rng(8)
    depth = rng.integers(600, 4000, K.shape).astype(np.uint16)
    depth[rng.random(K.shape) < 0.15] = 0
    pts = K.backproject(depth)  # NaN where depth is 0, as a PCL cloud marks missing points
    _write_ascii_pcd(tmp_path / "cloud.pcd", pts)
    out = import_pcl(tmp_path / "cloud.pcd", tmp_path / "session")
    reader = SessionReader(out)
    assert reader.meta.depth_scale == 0.001 and len(reader) == 1
    np.testing.assert_array_equal(reader[0].depth_mm, depth)
    cam = reader.camera
    assert (cam.width, cam.height) == (16, 12)
    assert [cam.fx, cam.fy, cam.cx, cam.cy] == pytest.approx([14.0, 14.5, 7.5, 5.5], abs=1e-3)
