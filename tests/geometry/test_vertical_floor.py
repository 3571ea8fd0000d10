"""The vertical and the floor distance from an empty-scene depth frame (rendered and planar)."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry.camera import Intrinsics
from services.geometry.floor import floor_distance
from services.geometry.vertical import estimate_gravity, vertical

K = Intrinsics(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5)


def _plane_depth(k: Intrinsics, down: np.ndarray, height_m: float) -> np.ndarray:
    """(H, W) uint16 mm of a floor `height_m` below the camera along `down`; 0 above the
    horizon or beyond 6 m."""
    v, u = np.mgrid[0 : k.height, 0 : k.width]
    ray = np.stack([(u - k.cx) / k.fx, (v - k.cy) / k.fy, np.ones(u.shape)], -1)
    along = ray @ down  # metres below the camera per metre of z
    with np.errstate(divide="ignore"):
        z = np.where(along > 1e-3, height_m / along, 0.0)
    z[z > 6.0] = 0.0
    return np.rint(z * 1000.0).astype(np.uint16)


def test_vertical_defaults_normalises_and_rejects_zero():
    assert np.allclose(vertical(None), [0, 1, 0])
    assert np.allclose(vertical([0.0, 2.0, 0.0]), [0, 1, 0])
    with pytest.raises(ValueError, match="gravity"):
        vertical([0, 0, 0])
    with pytest.raises(ValueError, match="gravity"):
        vertical([np.nan, 1, 0])


@pytest.mark.parametrize("pitch_deg,height_m", [(0.0, 1.2), (6.0, 1.0), (3.0, 1.3)])
def test_plane_floor_gives_its_normal_and_height(pitch_deg, height_m):
    a = np.radians(pitch_deg)
    down = np.array([0.0, np.cos(a), np.sin(a)])
    depth = _plane_depth(K, down, height_m)
    g = estimate_gravity(depth, K)
    assert g is not None
    assert np.degrees(np.arccos(np.clip(g @ down, -1, 1))) < 0.5
    assert floor_distance(depth, K, down) == pytest.approx(height_m, abs=0.01)
    # a plain mapping with extra keys works the same as the Intrinsics
    same = estimate_gravity(depth, {**K.as_dict(), "depth_scale": 0.001})
    assert np.array_equal(same, g)


def test_no_floor_in_view():
    empty = np.zeros(K.shape, np.uint16)
    assert estimate_gravity(empty, K) is None
    assert floor_distance(empty, K, vertical(None)) is None
    with pytest.raises(ValueError, match="uint16"):
        estimate_gravity(empty.astype(np.float32), K)
    with pytest.raises(ValueError, match="missing 'fx'"):
        estimate_gravity(empty, {"width": 160, "height": 120})


def test_floor_and_vertical_from_a_rendered_background():
    world = pytest.importorskip("services.sensor.world")
    w = world.SyntheticWorld(seed=1501, fps=30.0, seconds=2.0)
    bg = w.background_frames(1)[0]
    est = estimate_gravity(bg, w.intrinsics)  # what the pipeline uses without a gravity vector
    assert est is not None
    assert np.degrees(np.arccos(np.clip(est @ w.gravity, -1, 1))) < 1.5
    assert floor_distance(bg, w.intrinsics, w.gravity) == pytest.approx(w.camera.height, abs=0.02)
