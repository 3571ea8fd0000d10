"""A trunk off the optical axis: its pixels crowd toward the image border, and the pca yaw,
unless each point is weighted by its pixel's footprint, reads the crowded side as a turn."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.ellipsoids import fit_ellipsoid
from services.perception.trunk import footprint_weights, refine_trunk_orientation
from services.sensor.world.truth import signed_trunk_angle

DOWN = np.array([0.0, 1.0, 0.0])
FX, CX, CY = 525.0, 319.5, 239.5
A, B = 0.15, 0.15 * 0.62  # an upper trunk's half-width and half-depth, m


def _seen_cylinder(off_deg: float, dist_m: float, step: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """What a 640x480 pinhole's pixels (every `step`) see of a vertical elliptic cylinder (A, B)
    whose axis is `dist_m` away, `off_deg` off the optical axis, its frontal normal on the sight
    line to its axis (yaw 0): (N, 3) camera-frame points 0.3 m tall, and the axis' centre."""
    a = np.radians(off_deg)
    c = np.array([dist_m * np.sin(a), 0.0, dist_m * np.cos(a)])
    n = -c / np.linalg.norm(c)  # frontal normal, toward the camera
    lat = np.array([n[2], 0.0, -n[0]])
    v, u = np.mgrid[0:480:step, 0:640:step].astype(float)
    d = np.stack([(u - CX) / FX, (v - CY) / FX, np.ones_like(u)], -1).reshape(-1, 3)
    # the ray s d meets the surface where ((s d - c).lat / A)^2 + ((s d - c).n / B)^2 = 1
    dl, dn = d @ lat / A, d @ n / B
    cl, cn = -(c @ lat) / A, -(c @ n) / B
    qa, qb, qc = dl**2 + dn**2, 2 * (dl * cl + dn * cn), cl**2 + cn**2 - 1
    disc = qb**2 - 4 * qa * qc
    hit = disc > 0
    s = (-qb[hit] - np.sqrt(disc[hit])) / (2 * qa[hit])  # the nearer root: the front
    p = d[hit] * s[:, None]
    return p[np.abs(p[:, 1]) < 0.15], c


def _mean_yaw(off_deg: float, **kw) -> float:
    """Mean pca yaw (deg, against the sight line to the axis) over placements 1.4-1.6 m away
    (one placement's reading carries up to ~1 deg of pixel-grid noise)."""
    out = []
    for dist in np.linspace(1.4, 1.6, 9):
        pts, centre = _seen_cylinder(off_deg, dist)
        e = fit_ellipsoid(pts, part="upper_trunk")
        r = refine_trunk_orientation(e, pts, DOWN, axis=np.array([0.0, -1.0, 0.0]), **kw)
        n = r.rotation[:, int(np.argmin(r.axes))]
        out.append(signed_trunk_angle(n if n @ r.center < 0 else -n, centre, DOWN))
    return float(np.mean(out))


def test_footprint_is_range_squared_times_the_pixels_solid_angle():
    pts = np.array([[0.0, 0.0, 2.0], [1.0, 0.0, 1.0], [0.3, -0.4, 1.2]])
    r = np.linalg.norm(pts, axis=1)
    cos_b = pts[:, 2] / r
    np.testing.assert_allclose(footprint_weights(pts), r**2 * cos_b**3)
    assert footprint_weights(pts)[0] == pytest.approx(4.0)  # on the axis: r^2


@pytest.mark.parametrize("off_deg", [25.0, -25.0])
def test_a_frontal_trunk_off_the_axis_reads_frontal(off_deg):
    plain = _mean_yaw(off_deg, footprint=False)
    weighted = _mean_yaw(off_deg)
    on_axis = _mean_yaw(0.0)
    # the unweighted reading turns toward the crowded (outer) side, more than a degree at 25
    # deg off the axis; weighting by the footprints takes at least 40 % of that away
    assert np.sign(plain) == np.sign(off_deg) and abs(plain) > 1.0
    assert abs(weighted) < 0.6 * abs(plain)
    assert abs(weighted - on_axis) < 0.9
