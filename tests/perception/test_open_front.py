"""Chests under an open jacket: a flat front tells the jacket, and the chest is then read by its
shoulders (`open_front`, `hold_trunks.refine_trunks`); every other trunk is read as a whole, as
before."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.ellipsoids import fit_ellipsoid
from services.perception.hold_trunks import refine_part, refine_trunks, yaw
from services.perception.open_front import BAND_MIN_POINTS, BANDS, band_points, flat_front
from services.perception.trunk import refine_trunk_orientation

DOWN = np.array([0.0, 1.0, 0.0])
#: the two trunks' centres (camera frame, m): the chest above the lower trunk, 2.2 m away
CHEST, HIPS = np.array([0.05, -0.30, 2.2]), np.array([0.05, 0.0, 2.2])


def _front(centre, yaw_deg, y, phi, *, a, b):
    """Points (N, 3) m on the camera-facing half of an elliptic cylinder (semi-axes a wide, b
    deep) about the vertical through `centre`, turned by yaw_deg, at heights y (m from the
    centre, down positive) and angles phi (rad, 0..pi across the front)."""
    t = np.radians(yaw_deg)
    x, z = a * np.cos(phi), -b * np.sin(phi)
    rx, rz = np.cos(t) * x + np.sin(t) * z, -np.sin(t) * x + np.cos(t) * z
    return np.stack([rx, y, rz], axis=1) + centre


def _two_halves(centre, top_deg, bottom_deg, *, height, split, a, b, n=6000, seed=0):
    """A trunk `height` m tall whose points above `split` (fraction of its height from the
    bottom) face top_deg and below face bottom_deg, with 2 mm of depth noise."""
    rng = np.random.default_rng(seed)
    y = rng.uniform(-height / 2, height / 2, n)
    phi = rng.uniform(0.15, np.pi - 0.15, n)
    top = y < height / 2 - split * height
    pts = np.empty((n, 3))
    pts[top] = _front(centre, top_deg, y[top], phi[top], a=a, b=b)
    pts[~top] = _front(centre, bottom_deg, y[~top], phi[~top], a=a, b=b)
    return pts + np.stack([np.zeros(n), np.zeros(n), rng.normal(0, 0.002, n)], axis=1)


def _jacketed(chest_depth_m: float):
    """A body with frontal hips under a chest turned 12 deg, in flaps that turn the lower
    trunk's top 60 % with the chest and the chest's bottom half with the hips."""
    lower = _two_halves(HIPS, 12.0, 0.0, height=0.24, split=0.4, a=0.16, b=0.10)
    chest = _two_halves(CHEST, 12.0, 0.0, height=0.36, split=0.5, a=0.18, b=chest_depth_m)
    pts = {"lower_trunk": lower, "upper_trunk": chest}
    fits = {p: fit_ellipsoid(v, part=p) for p, v in pts.items()}
    return fits, pts


def _deg(e) -> float:
    return abs(float(np.degrees(yaw(e, DOWN))))


def test_an_open_jacket_is_read_by_its_shoulders():
    fits, pts = _jacketed(chest_depth_m=0.03)  # flat: the valley between the flaps
    assert flat_front(fits["upper_trunk"], pts["upper_trunk"], DOWN, None)
    chest = refine_trunk_orientation(fits["upper_trunk"], pts["upper_trunk"], DOWN, aspect=None)
    assert _deg(chest) < 9.0  # as a whole: pulled toward the flaps' lower half (0 deg)
    trunks, yaws = refine_trunks(fits, pts, DOWN, None)
    assert abs(_deg(trunks["upper_trunk"]) - 12.0) < 2.0
    assert abs(np.degrees(yaws["upper_trunk"])) == pytest.approx(_deg(trunks["upper_trunk"]))
    # the lower trunk is read as a whole under a jacket too
    as_whole = refine_part("lower_trunk", fits["lower_trunk"], pts["lower_trunk"], DOWN, None)
    np.testing.assert_array_equal(trunks["lower_trunk"].rotation, as_whole.rotation)


def test_a_rounded_chest_is_read_as_a_whole():
    fits, pts = _jacketed(chest_depth_m=0.11)
    assert not flat_front(fits["upper_trunk"], pts["upper_trunk"], DOWN, None)
    trunks, _ = refine_trunks(fits, pts, DOWN, None)
    for part in ("lower_trunk", "upper_trunk"):
        as_whole = refine_part(part, fits[part], pts[part], DOWN, None)
        np.testing.assert_array_equal(trunks[part].rotation, as_whole.rotation)


def test_no_chest_tells_no_jacket():
    fits, pts = _jacketed(chest_depth_m=0.03)
    assert not flat_front(None, None, DOWN, None)
    assert not flat_front(fits["upper_trunk"], pts["upper_trunk"][:40], DOWN, None)


def test_the_band_is_the_chest_half_by_the_shoulders():
    fits, pts = _jacketed(chest_depth_m=0.03)
    chest = band_points("upper_trunk", fits["upper_trunk"], pts["upper_trunk"], DOWN, None)
    lo, hi = BANDS["upper_trunk"]
    assert len(chest) == pytest.approx((hi - lo) * 6000, rel=0.02)
    # y points down: the band is the chest's top
    assert np.median(chest[:, 1]) < np.median(pts["upper_trunk"][:, 1]) - 0.05
    few = pts["upper_trunk"][: int(BAND_MIN_POINTS / (hi - lo)) - 1]
    assert band_points("upper_trunk", fits["upper_trunk"], few, DOWN, None) is None
    assert band_points("lower_trunk", fits["lower_trunk"], pts["lower_trunk"], DOWN, None) is None
