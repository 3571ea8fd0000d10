"""The trunk's own axis when an arm hides one rim: slices, rims' centre, symmetric columns, and
the yaw read on a trunk with an occluding arm (constructed and rendered)."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.ellipsoids import fit_ellipsoid
from services.perception.hold_model import frame_fits, spine_axis
from services.perception.trunk import central_columns, refine_trunk_orientation, rim_columns
from services.perception.trunk_visibility import (
    MIN_SLICE_POINTS,
    rim_centre,
    slice_index,
    symmetric_columns,
)
from services.sensor.world import SyntheticWorld
from services.sensor.world.arms import arm_states
from services.sensor.world.pose import PoseState, pose_body
from services.sensor.world.render import composite
from services.sensor.world.truth import signed_trunk_angle

DOWN = np.array([0.0, 1.0, 0.0])
A, B = 0.15, 0.15 * 0.62  # a lower trunk's half-width and half-depth, m
DIST = 1.5  # m
FX = 525.0
STEP = 2  # the pipeline's grid, pixels


def _tolerance_deg(dist_m: float) -> float:
    """How far the rims' reading may sit from the unhidden trunk's: the rims' centre is off by
    at most one grid column (STEP px at dist), and a slope read delta off-centre is off by
    2 c2 delta, c2 = b / (2 a^2) the front's curvature, which the chord inversion multiplies
    by 1 / (1 - (b/a)^2) (its slope at zero turn)."""
    delta = STEP * dist_m / FX
    c2 = B / (2 * A * A)
    return float(np.degrees(2 * c2 * delta / (1 - (B / A) ** 2)))


def _cylinder(deg: float, *, n_rows: int = 40, spacing: float = STEP * DIST / FX):
    """Front surface points of an elliptic cylinder (A, B) turned by deg about the vertical,
    its axis at (0, 0, DIST), sampled on the camera's columns (every `spacing` m laterally)
    over `n_rows` rows 0.3 m tall: what the camera sees of it (nearest surface per column)."""
    th = np.radians(deg)
    xs = np.arange(-0.25, 0.25, spacing)
    ys = np.linspace(-0.15, 0.15, n_rows)
    s = np.linspace(0, 2 * np.pi, 4000, endpoint=False)
    ex, ez = A * np.cos(s), B * np.sin(s)
    # turned: x' = x cos + z sin, z' = -x sin + z cos (right-handed about +y, y down)
    px = ex * np.cos(th) + ez * np.sin(th)
    pz = -ex * np.sin(th) + ez * np.cos(th) + DIST
    out = []
    for x in xs:
        hit = np.abs(px - x) < spacing / 2
        if hit.any():
            out.append((x, pz[hit].min()))
    front = np.array(out)
    pts = np.array([[x, y, z] for y in ys for x, z in front])
    return pts


def _hide_wedge(pts: np.ndarray, width_m: float) -> np.ndarray:
    """pts without the camera-left rim's columns over the lower 3/4 of the rows, the hidden
    width growing from 0 to `width_m` downward (a forearm hanging forward beside the hip)."""
    y = pts[:, 1]
    frac = np.clip((y - (y.min() + 0.25 * np.ptp(y))) / (0.75 * np.ptp(y)), 0, 1)
    left = pts[:, 0].min()
    return pts[pts[:, 0] >= left + width_m * frac]


def _read(pts, **kw) -> float:
    """Signed yaw (deg) of the trunk's frontal normal against the sight line to its axis."""
    e = fit_ellipsoid(pts, part="lower_trunk")
    r = refine_trunk_orientation(e, pts, DOWN, axis=np.array([0.0, -1.0, 0.0]), **kw)
    n = r.rotation[:, int(np.argmin(r.axes))]
    n = n if n @ r.center < 0 else -n
    return signed_trunk_angle(n, np.array([0.0, 0.0, DIST]), DOWN)


def test_slice_index_is_equal_count_and_rejects_no_slices():
    t = np.linspace(-0.2, 0.2, 800)
    band = slice_index(t, 8)
    assert band.min() == 0 and band.max() == 7
    assert np.all(np.bincount(band) == 100)
    assert np.all(np.diff(band) >= 0)  # monotone in t
    assert slice_index(np.zeros(0)).size == 0
    with pytest.raises(ValueError, match="n_slices"):
        slice_index(t, 0)


def test_rim_centre_takes_the_outermost_ends_over_slices():
    rng = np.random.default_rng(0)
    band = np.repeat(np.arange(4), 200)
    p = rng.uniform(-0.15, 0.15, 800)
    # slices 1-3 lose the left rim (keeping p > -0.15 + 0.05 k), slice 0 shows it
    seen = (band == 0) | (p > -0.15 + 0.05 * band)
    c, half = rim_centre(p[seen], band[seen])
    assert abs(c) < 0.01 and abs(half - 0.15) < 0.01
    # a slice's own middle is moved toward the seen side by half the hidden width
    lo, hi = np.percentile(p[seen & (band == 3)], [2, 98])
    assert 0.5 * (lo + hi) > 0.06


def test_rim_centre_none_without_a_full_slice():
    band = np.zeros(MIN_SLICE_POINTS - 1, int)
    assert rim_centre(np.linspace(-0.1, 0.1, band.size), band) is None
    assert rim_centre(np.zeros(0), np.zeros(0, int)) is None
    # one slice of identical columns has no width
    assert rim_centre(np.zeros(50), np.zeros(50, int)) is None


def test_symmetric_columns_keep_what_each_slice_shows_on_both_sides():
    p = np.concatenate([np.linspace(-0.15, 0.15, 100), np.linspace(-0.05, 0.15, 100)])
    band = np.repeat([0, 1], 100)
    sel = symmetric_columns(p, band, 0.0, edge_keep=1.0)
    assert np.abs(p[sel & (band == 0)]).max() > 0.14
    # slice 1 reaches only 5 cm left of the centre: it keeps |p| <= ~5 cm on both sides
    kept1 = p[sel & (band == 1)]
    assert np.abs(kept1).max() <= 0.05 + 1e-9 and kept1.min() < -0.04 and kept1.max() > 0.04
    # a slice that does not reach past the centre keeps nothing
    sel = symmetric_columns(np.linspace(0.01, 0.15, 100), np.zeros(100, int), 0.0)
    assert not sel.any()


def test_rim_columns_fall_back_to_the_visible_extent():
    p = np.linspace(-0.1, 0.1, 10)  # too few points per slice for rims
    sel, mid = rim_columns(p, np.zeros(10, int), 0.8)
    want, want_mid = central_columns(p, 0.8)
    assert np.array_equal(sel, want) and mid == want_mid and sel.sum() == 6


def test_rims_come_from_the_trunks_smooth_front():
    # a turned cylinder's front, and in one slice a strip of "trunk" 4-7 cm beyond its left rim
    # 6 cm nearer (an arm beside the hip taken as trunk): off the front's profile, it does not
    # move the rims' centre when the depths are given
    pts = _cylinder(8.0)
    p, q = pts[:, 0], pts[:, 2] - DIST
    band = slice_index(pts[:, 1], 8)
    strip = np.linspace(p.min() - 0.07, p.min() - 0.04, 12)
    k = int(band.max())
    p2 = np.concatenate([p, np.tile(strip, 3)])
    q2 = np.concatenate([q, np.full(36, float(np.percentile(q, 50)) - 0.06)])
    b2 = np.concatenate([band, np.full(36, k)])
    _, clean = rim_columns(p, band, 0.8, q)
    _, blind = rim_columns(p2, b2, 0.8)
    _, seen = rim_columns(p2, b2, 0.8, q2)
    assert abs(seen - clean) < STEP * DIST / FX
    assert abs(blind - clean) > 0.015


def test_columns_must_be_named():
    pts = _cylinder(0.0)
    e = fit_ellipsoid(pts, part="lower_trunk")
    with pytest.raises(ValueError, match="columns"):
        refine_trunk_orientation(e, pts, DOWN, columns="middle")


@pytest.mark.parametrize("deg", [0.0, 8.0, -8.0])
@pytest.mark.parametrize("method", ["slope", "pca"])
def test_a_hidden_rim_does_not_turn_the_rims_reading(deg, method):
    full = _cylinder(deg)
    seen = _hide_wedge(full, 0.07)
    tol = _tolerance_deg(DIST)
    ref = _read(full, method=method, columns="rims")
    rims = _read(seen, method=method, columns="rims")
    extent = _read(seen, method=method, columns="extent")
    assert abs(rims - ref) <= tol
    if method == "slope":  # the slope is read at the middle, which the hidden rim moves
        assert abs(extent - ref) > tol


def test_rendered_twisted_trunk_with_a_forearm_before_its_rim():
    # a body of the world posed as a development hold that read its lower trunk 4-5 deg off:
    # upper trunk twisted 8 deg over a frontal lower trunk, the right forearm raised forward
    # in front of the lower trunk's rim (image left)
    world = SyntheticWorld(seed=1071282602, fps=15.0, seconds=10.0)
    s = world.script
    params = {
        "flex": -8.5,
        "abd": 9.9,
        "elbow": 12.3,
        "flex_r": 14.8,
        "abd_r": 6.2,
        "elbow_r": 29.1,
    }
    st = PoseState(
        0.53, 8.12, 4.05, 1.17, x=s.x - 0.03, z=1.24, arms=arm_states(s.body, "sides", params)
    )
    pb = pose_body(s.body, st, world.camera.centre_world, world._maps[0])
    r, t = world.camera.world_to_camera()
    prims = [p.transformed(r, t) for p in pb.primitives]
    arms = (
        "right_upper_arm",
        "right_lower_arm",
        "right_hand",
        "left_upper_arm",
        "left_lower_arm",
        "left_hand",
    )
    i = world.intr

    def trunk_points(drawn):
        c = composite(drawn, world.scene, world.materials, world.intr, world._light)
        z = np.where(np.isfinite(c.z), c.z, np.nan)[::STEP, ::STEP]
        v, u = np.mgrid[0 : i.height : STEP, 0 : i.width : STEP]
        pts = np.stack([(u - i.cx) / i.fx * z, (v - i.cy) / i.fy * z, z], -1).astype(np.float32)
        lab = c.label[::STEP, ::STEP].copy()
        lab[lab > 7] = 0
        return frame_fits(pts, lab)

    seen = trunk_points(prims)
    full = trunk_points([p for p in prims if p.name not in arms])
    down = world.gravity
    e = full.fits["lower_trunk"]
    spine = spine_axis(full.fits["upper_trunk"].center, e.center, down)
    assert len(seen.points["lower_trunk"]) < 0.95 * len(full.points["lower_trunk"])

    def yaw(points, columns):
        ref = refine_trunk_orientation(e, points, down, axis=spine, method="slope", columns=columns)
        n = ref.rotation[:, int(np.argmin(ref.axes))]
        return signed_trunk_angle(n if n @ ref.center < 0 else -n, ref.center, down)

    tol = _tolerance_deg(float(np.linalg.norm(e.center)))
    ref = yaw(full.points["lower_trunk"], "rims")
    assert abs(yaw(seen.points["lower_trunk"], "rims") - ref) <= tol
    assert abs(yaw(seen.points["lower_trunk"], "extent") - ref) > tol
