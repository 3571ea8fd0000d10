"""The trunk's visible front: the aspect its curvature measures, and the yaw read with it."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.perception.ellipsoids import fit_ellipsoid, sample_ellipsoid_surface
from services.perception.hold_model import _yaw
from services.perception.trunk import refine_trunk_orientation, trunk_aspect
from services.perception.trunk_front import (
    MEASURED_ASPECT_RANGE,
    front_curvature,
    measured_aspect,
)

DOWN = np.array([0.0, 1.0, 0.0])


def _trunk(deg, aspect, *, z=2.0, noise_m=0.0, seed=0):
    """The camera-facing points of the middle of a long ellipsoid (nearly an elliptic cylinder,
    as a trunk's sections are) of half-width 0.18 m and section aspect `aspect`, turned by deg
    about the vertical, ray-cast as a depth camera sees it; noise_m: depth noise along the
    rays."""
    rot = Rotation.from_euler("y", deg, degrees=True).as_matrix() @ np.eye(3)[:, [1, 0, 2]]
    c = np.array([0.05, 0.0, z])
    rng = np.random.default_rng(seed)
    pts = sample_ellipsoid_surface(c, [0.8, 0.18, 0.18 * aspect], rot, n=12000, rng=rng)
    pts = pts[np.abs(pts[:, 1]) < 0.25]
    return pts * (1.0 + rng.normal(0.0, noise_m, len(pts)) / pts[:, 2])[:, None]


def _aspect(pts):
    return trunk_aspect(fit_ellipsoid(pts, part="upper_trunk"), pts, DOWN)


@pytest.mark.parametrize("aspect", [0.4, 0.55, 0.7])
@pytest.mark.parametrize("deg", [0.0, 15.0, 30.0])
@pytest.mark.parametrize("z", [1.5, 2.8])
def test_measured_aspect_reads_the_section(aspect, deg, z):
    # a turn of 30 deg bulges the seen arc a little more
    tol = 0.06 if deg > 20 else 0.035
    assert _aspect(_trunk(deg, aspect, z=z)) == pytest.approx(aspect, abs=tol)


def test_depth_noise_does_not_inflate_the_measured_aspect():
    # 8 mm of noise spreads the points' depth by about as much as the chest's bulge does: the
    # quadratic fit is not moved by it, the points' spread would be
    clean = _aspect(_trunk(10.0, 0.55))
    noisy = [_aspect(_trunk(10.0, 0.55, noise_m=0.008, seed=s)) for s in range(5)]
    assert np.median(noisy) == pytest.approx(clean, abs=0.04)


def test_a_flat_or_hollow_front_is_clipped_to_the_range():
    p = np.linspace(-0.15, 0.15, 500)
    lo, hi = MEASURED_ASPECT_RANGE
    assert measured_aspect(p, 0.2 * p) == pytest.approx(lo)  # a plane, turned
    assert front_curvature(p, -0.5 * p**2) < 0  # hollow: the valley between two flaps
    assert measured_aspect(p, -0.5 * p**2) == pytest.approx(lo)
    assert measured_aspect(p, 6.0 * p**2) == pytest.approx(hi)
    assert front_curvature(p[:10], p[:10] ** 2) == 0.0  # too few points to read


def _read(pts, aspect):
    e = fit_ellipsoid(pts, part="upper_trunk")
    r = refine_trunk_orientation(e, pts, DOWN, method="pca", aspect=aspect)
    return float(np.degrees(abs(_yaw(r, DOWN))))


@pytest.mark.parametrize("deg", [10.0, 25.0])
def test_a_flat_front_is_read_at_its_turn_with_the_measured_aspect(deg):
    # a flat-fronted section (aspect 0.35, as a jacket standing off the chest): its chord turns
    # with 0.88 of the trunk, so the assumed 0.62 over-reads it by a third; the measured aspect
    # reads it as an ordinary trunk is read (ray-cast at 2 m, both under-read by 5-12 %)
    pts = _trunk(deg, 0.35)
    fixed, meas = _read(pts, 0.62), _read(pts, None)
    assert fixed > 1.25 * deg
    assert meas == pytest.approx(deg, rel=0.15)


@pytest.mark.parametrize("deg", [0.0, 5.0, 20.0])
@pytest.mark.parametrize("method", ["pca", "slope"])
def test_the_measured_aspect_keeps_an_ordinary_trunk_right(deg, method):
    pts = _trunk(deg, 0.62)
    e = fit_ellipsoid(pts, part="upper_trunk")
    r = refine_trunk_orientation(e, pts, DOWN, method=method, aspect=None)
    tol = 3.0 if method == "slope" else 2.5  # as with the assumed aspect (test_trunk_yaw)
    assert np.degrees(abs(_yaw(r, DOWN))) == pytest.approx(deg, abs=tol)
