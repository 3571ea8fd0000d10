"""Trunk yaw estimators: the chord relation, the front-slope fit, the shoulder-line cue."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from services.perception.ellipsoids import (
    Ellipsoid,
    ReverseTreeModel,
    fit_ellipsoid,
    sample_ellipsoid_surface,
)
from services.perception.hold_model import (
    SHOULDER_MAX_PULL_DEG,
    _with_yaw,
    _yaw,
    fit_hold,
    shoulder_blend,
    shoulder_yaw,
)
from services.perception.segmentation import LABEL
from services.perception.stage_config import HoldConfig
from services.perception.trunk import (
    chord_angle,
    frontal_normal,
    invert_chord_angle,
    refine_trunk_orientation,
    trim_profile,
)

DOWN = np.array([0.0, 1.0, 0.0])


@pytest.mark.parametrize("deg", [0.0, 2.0, 10.0, 25.0, 45.0])
def test_chord_angle_inverts(deg):
    k = 0.62**2
    phi = float(chord_angle(np.radians(deg), k))
    assert phi <= np.radians(deg) + 1e-12
    assert np.degrees(invert_chord_angle(phi, k)) == pytest.approx(deg, abs=0.05)
    assert np.degrees(invert_chord_angle(-phi, k)) == pytest.approx(-deg, abs=0.05)


def test_invert_chord_angle_rejects_bad_k():
    with pytest.raises(ValueError, match="k"):
        invert_chord_angle(0.1, 1.5)


def _trunk(deg, *, clip=None, seed=0):
    # a standing trunk (long axis vertical) turned by deg about the vertical, seen from 2 m
    rot = Rotation.from_euler("y", deg, degrees=True).as_matrix() @ np.eye(3)[:, [1, 0, 2]]
    c = np.array([0.05, 0.0, 2.0])
    pts = sample_ellipsoid_surface(
        c, [0.25, 0.18, 0.18 * 0.62], rot, n=8000, rng=np.random.default_rng(seed)
    )
    if clip is not None:  # a segmentation band narrower than the trunk
        pts = pts[np.abs(pts[:, 0] - c[0]) < clip]
    return pts


@pytest.mark.parametrize("deg", [0.0, 5.0, 20.0, 40.0])
@pytest.mark.parametrize("method", ["pca", "slope"])
def test_refined_yaw_reads_the_turn(deg, method):
    pts = _trunk(deg)
    e = fit_ellipsoid(pts, part="upper_trunk")
    r = refine_trunk_orientation(e, pts, DOWN, method=method)
    # the linear 1 / (1 - aspect^2) correction of "pca" under-reads large turns a little
    tol = 3.0 if method == "slope" or deg <= 20 else 5.0
    assert abs(np.degrees(abs(_yaw(r, DOWN))) - deg) < tol


def test_slope_yaw_survives_a_band_clip():
    # the middle column's slope does not depend on how far out the band reaches
    pts = _trunk(20.0, clip=0.12)
    e = fit_ellipsoid(pts, part="upper_trunk")
    r = refine_trunk_orientation(e, pts, DOWN, method="slope")
    assert abs(np.degrees(abs(_yaw(r, DOWN))) - 20.0) < 3.0


def test_with_yaw_and_shoulder_yaw_agree_in_sign():
    e = Ellipsoid(
        part="upper_trunk",
        center=np.array([0.1, 0.0, 2.0]),
        axes=np.array([0.2, 0.18, 0.11]),
        rotation=np.eye(3)[:, [1, 0, 2]],
        n_points=100,
    )
    for y in (-0.6, 0.0, 0.4):
        t = _with_yaw(e, y, DOWN)
        assert _yaw(t, DOWN) == pytest.approx(y, abs=1e-9)
        assert frontal_normal(t)[2] < 0
        # shoulders along the turned trunk's lateral axis give the same yaw
        lat = t.rotation[:, int(np.argsort(t.axes)[1])]
        left = t.center + 0.2 * lat * (1 if lat[0] > 0 else -1)
        right = t.center - 0.2 * lat * (1 if lat[0] > 0 else -1)
        assert shoulder_yaw(left, right, t.center, DOWN) == pytest.approx(y, abs=1e-6)
    assert shoulder_yaw(e.center, e.center + [0.05, 0, 0], e.center, DOWN) is None


def test_fit_hold_puts_forearms_at_their_pixels_distance():
    rng = np.random.default_rng(1)
    pts, labs = [], []
    blobs = {
        "head": ([0, -0.6, 2.0], 0.08),
        "upper_trunk": ([0, -0.3, 2.0], 0.15),
        "lower_trunk": ([0, 0.0, 2.0], 0.15),
        "left_upper_arm": ([0.25, -0.3, 2.0], 0.05),
        "right_upper_arm": ([-0.25, -0.3, 2.0], 0.05),
        "left_lower_arm": ([0.2, -0.05, 1.7], 0.04),
        "right_lower_arm": ([-0.2, -0.05, 1.8], 0.04),
    }
    for part, (c, s) in blobs.items():
        p = np.asarray(c) + rng.normal(0, s, (400, 3)) * [1, 1, 0.2]
        pts.append(p)
        labs.append(np.full(len(p), LABEL[part]))
    frame = (np.concatenate(pts), np.concatenate(labs))
    m = fit_hold([frame, frame], DOWN, ReverseTreeModel())
    for part in ("left_lower_arm", "right_lower_arm"):
        q = frame[0][frame[1] == LABEL[part]]
        want = float(np.median(np.linalg.norm(q, axis=1)))
        assert float(np.linalg.norm(m[part].center)) == pytest.approx(want, abs=1e-6)


def test_bad_method_and_weight_are_named():
    pts = _trunk(0.0)
    e = fit_ellipsoid(pts, part="upper_trunk")
    with pytest.raises(ValueError, match="method"):
        refine_trunk_orientation(e, pts, DOWN, method="nope")
    with pytest.raises(ValueError, match="shoulder_weight"):
        fit_hold([], DOWN, ReverseTreeModel(), shoulder_weight=2.0)


@pytest.mark.filterwarnings("ignore::numpy.exceptions.RankWarning")
def test_slope_yaw_degenerate_profiles_give_a_finite_yaw():
    from services.perception.trunk import slope_yaw

    rng = np.random.default_rng(2)
    assert slope_yaw(np.zeros(5), np.zeros(5)) == 0.0
    p = np.repeat(np.array([0.0, 0.01]), 30)  # two columns only (far, quantised)
    q = rng.normal(0, 0.03, p.size)
    assert np.isfinite(slope_yaw(p, q))


def test_shoulder_yaw_drops_a_span_shorter_than_the_shoulders():
    # Upper arms hanging beside the trunk are at least the shoulder width apart (~0.4 m): a
    # shorter span means an arm swung in front of the chest, whose centre is not its shoulder.
    c = np.array([0.0, 0.0, 2.0])
    half = np.array([0.14, 0.0, 0.02])  # 0.28 m span, slightly turned
    assert shoulder_yaw(c + half, c - half, c, DOWN) is None
    assert shoulder_yaw(c + 1.5 * half, c - 1.5 * half, c, DOWN) is not None
    assert shoulder_yaw(c + half, c - half, c, DOWN, min_span_m=0.10) is not None


def _two_layers(seed: int) -> np.ndarray:
    """(N, 3) a trunk-sized patch 2 m away whose points lie in two or three depth layers up to
    0.4 m apart (background or an arm labelled as trunk), camera frame, metres."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(40, 300))
    layers = np.linspace(0.0, 0.4, int(rng.integers(2, 4)))
    x = rng.uniform(-0.15, 0.15, n)
    y = rng.uniform(-0.25, 0.25, n)
    z = 2.0 + rng.choice(layers, n) + rng.normal(0, rng.uniform(0, 0.004), n)
    return np.stack([x, y, z], axis=1)


@pytest.mark.filterwarnings("error")
@pytest.mark.parametrize("seed", [20, 22, 32, 83])
def test_points_in_depth_layers_give_a_finite_trunk(seed):
    # These clouds put the profile's fit between the layers: its trimming kept no point, and
    # the "pca" estimator's percentiles of nothing raised IndexError.
    pts = _two_layers(seed)
    q = pts[:, 2] - np.median(pts[:, 2])
    assert trim_profile(pts[:, 0], q).sum() >= 20
    e = fit_ellipsoid(pts, part="upper_trunk")
    for method in ("pca", "slope", "ellipse"):
        for columns in ("extent", "rims"):
            r = refine_trunk_orientation(e, pts, DOWN, method=method, columns=columns)
            assert np.isfinite(r.rotation).all() and np.isfinite(r.axes).all()


def test_shoulder_blend_pulls_by_the_weight_up_to_its_bound():
    bound = np.radians(2.0)
    assert shoulder_blend(0.1, 0.1 + np.radians(3.0), 0.5, bound) == pytest.approx(
        0.1 + np.radians(1.5)
    )
    assert shoulder_blend(0.1, 0.1 + np.radians(30.0), 0.5, bound) == pytest.approx(0.1 + bound)
    assert shoulder_blend(0.1, 0.1 - np.radians(30.0), 0.5, bound) == pytest.approx(0.1 - bound)
    assert shoulder_blend(0.1, 0.9, 0.5, 0.0) == 0.1
    # the pipeline's setting and the hold model's default are one value
    assert HoldConfig().shoulder_max_pull_deg == SHOULDER_MAX_PULL_DEG


def _hold_with_arms_line_turned(deg: float) -> tuple[np.ndarray, np.ndarray]:
    """One frame's (points, labels) of blobs: a frontal trunk whose upper arms' centres lie on a
    line turned `deg` about the vertical (an arm held forward, the other back)."""
    rng = np.random.default_rng(4)
    dz = 0.25 * np.tan(np.radians(deg))
    blobs = {
        "head": ([0, -0.6, 2.0], 0.08),
        "upper_trunk": ([0, -0.3, 2.0], 0.15),
        "lower_trunk": ([0, 0.0, 2.0], 0.15),
        "left_upper_arm": ([0.25, -0.3, 2.0 + dz], 0.05),
        "right_upper_arm": ([-0.25, -0.3, 2.0 - dz], 0.05),
        "left_lower_arm": ([0.2, -0.05, 1.9], 0.04),
        "right_lower_arm": ([-0.2, -0.05, 1.9], 0.04),
    }
    pts, labs = [], []
    for part, (c, s) in blobs.items():
        p = np.asarray(c) + rng.normal(0, s, (400, 3)) * [1, 1, 0.2]
        pts.append(p)
        labs.append(np.full(len(p), LABEL[part]))
    return np.concatenate(pts), np.concatenate(labs)


def test_an_arms_line_far_off_the_chest_moves_the_hold_model_by_the_bound_only():
    frame = _hold_with_arms_line_turned(30.0)

    def upper_yaw_deg(**kw) -> float:
        m = fit_hold([frame, frame], DOWN, ReverseTreeModel(), **kw)
        return float(np.degrees(_yaw(m["upper_trunk"], DOWN)))

    surface = upper_yaw_deg(shoulder_weight=0.0)
    unbounded = upper_yaw_deg(shoulder_weight=0.5, shoulder_max_pull_deg=90.0)
    bounded = upper_yaw_deg(shoulder_weight=0.5)  # the default bound, SHOULDER_MAX_PULL_DEG
    assert abs(unbounded - surface) > 10.0  # half of a ~30 deg disagreement
    # the bound is on the blend; turned onto the hold's spine, a set yaw reads back a few
    # tenths of a degree off
    assert abs(bounded - surface) == pytest.approx(SHOULDER_MAX_PULL_DEG, abs=0.5)
    with pytest.raises(ValueError, match="shoulder_max_pull_deg"):
        fit_hold([frame], DOWN, ReverseTreeModel(), shoulder_max_pull_deg=-1.0)


def _short_trunk(yaw_deg: float, centre=(0.1, 0.0, 1.4)) -> Ellipsoid:
    """A trunk seen short (arms crossed over its lower half): its vertical semi-axis (0.05 m)
    is the smallest, below the frontal (0.06) and the lateral (0.20); columns of `rotation`
    in the order of `axes` (lateral, frontal, vertical). `yaw_deg`: its front turned about
    the vertical from the direction to the camera (the `_yaw` convention)."""
    c = np.asarray(centre, float)
    sight = -c - DOWN * float(-c @ DOWN)
    sight /= np.linalg.norm(sight)
    ref = np.cross(DOWN, sight)
    ref /= np.linalg.norm(ref)
    y = np.radians(yaw_deg)
    normal = np.cos(y) * sight + np.sin(y) * ref
    lateral = np.cross(-DOWN, normal)
    rot = np.stack([lateral, normal, -DOWN], axis=1)
    if np.linalg.det(rot) < 0:
        rot[:, 0] = -rot[:, 0]
    return Ellipsoid("upper_trunk", c, np.array([0.20, 0.06, 0.05]), rot, 500)


@pytest.mark.parametrize("yaw_deg", [-40.0, 0.0, 12.0, 45.0])
def test_a_trunk_seen_short_faces_along_its_front_not_its_spine(yaw_deg):
    e = _short_trunk(yaw_deg)
    n = frontal_normal(e, DOWN)
    assert abs(float(n @ DOWN)) < 1e-9  # horizontal: never the vertical axis
    assert abs(float(n @ e.rotation[:, 1])) == pytest.approx(1.0)  # the frontal axis
    assert np.degrees(_yaw(e, DOWN)) == pytest.approx(yaw_deg, abs=1e-6)
    # Without the vertical the smallest axis is taken, which here is the spine.
    assert abs(float(frontal_normal(e) @ DOWN)) == pytest.approx(1.0)


@pytest.mark.parametrize("target_deg", [-30.0, 5.0, 50.0])
def test_with_yaw_turns_a_trunk_seen_short_about_its_vertical(target_deg):
    e = _short_trunk(10.0)
    t = _with_yaw(e, np.radians(target_deg), DOWN)
    assert np.degrees(_yaw(t, DOWN)) == pytest.approx(target_deg, abs=1e-6)
    assert np.allclose(t.rotation[:, 2], e.rotation[:, 2])  # the spine stays where it was
    assert np.linalg.det(t.rotation) == pytest.approx(1.0)


@pytest.mark.parametrize("target_deg", [-12.0, -5.8, 4.0, 30.0])
def test_with_yaw_sets_the_yaw_it_is_given_on_a_trunk_leaning_both_ways(target_deg):
    # 20 deg to its side and 8 deg toward the camera: tilting the new normal onto the long axis
    # along that axis turned its horizontal direction by ~2 deg (the shoulder blend's -5.8 read
    # -7.7 on a development hold)
    tilt = Rotation.from_euler("zx", [20.0, -8.0], degrees=True).as_matrix()
    upright = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # long, lateral, front
    rot = tilt @ upright
    e = Ellipsoid("upper_trunk", np.array([0.1, 0.0, 2.0]), np.array([0.25, 0.17, 0.07]), rot, 900)
    assert abs(float(e.rotation[:, 0] @ DOWN)) < 0.95  # the long axis leans
    t = _with_yaw(e, np.radians(target_deg), DOWN)
    assert np.degrees(_yaw(t, DOWN)) == pytest.approx(target_deg, abs=1e-9)
    assert np.allclose(t.rotation.T @ t.rotation, np.eye(3), atol=1e-12)
    k = int(np.argmax(np.abs(e.rotation.T @ DOWN)))
    assert np.allclose(t.rotation[:, k], e.rotation[:, k])
