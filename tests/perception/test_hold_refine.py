"""Each kept frame's trunks refined when the frame arrives, on the hold's running spine; the
combination then only takes medians; the declaring frame's own fit deferred past its model.

Synthetic point clouds (no rendering): the per-frame refinement against the spine recomputed
the slow way, the combination against `fit_hold` (which refines every frame at the end), the
trunk turned onto another spine, and the deferred fit's order.
"""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.ellipsoids import ReverseTreeModel
from services.perception.hold_model import (
    SHOULDER_MAX_PULL_DEG,
    FrameFits,
    HoldBuffer,
    combine_fits,
    fit_hold,
)
from services.perception.hold_spread import fit_hold_with_spread
from services.perception.hold_trunks import (
    TRUNKS,
    median_index,
    onto_axis,
    refine_part,
    refine_trunks,
    spine_axis,
    yaw,
)
from services.perception.open_front import flat_front
from services.perception.segmentation import LABEL

DOWN = np.array([0.0, 1.0, 0.0])
BLOBS = {
    "head": ([0.0, -0.62, 2.0], (0.08, 0.1, 0.03)),
    "upper_trunk": ([0.0, -0.3, 2.0], (0.17, 0.15, 0.04)),
    "lower_trunk": ([0.0, 0.02, 2.02], (0.16, 0.12, 0.04)),
    "left_upper_arm": ([0.27, -0.3, 2.0], (0.04, 0.12, 0.03)),
    "right_upper_arm": ([-0.27, -0.3, 2.0], (0.04, 0.12, 0.03)),
    "left_lower_arm": ([0.22, -0.02, 1.75], (0.04, 0.04, 0.1)),
    "right_lower_arm": ([-0.22, -0.02, 1.8], (0.04, 0.04, 0.1)),
}


def _frame(seed: int, *, turn_deg: float = 12.0, lean_m: float = 0.03):
    """(points (N, 1, 3) float32, labels (N, 1) uint8) of one jittered frame: blobs per part, the
    trunks' fronts turned by about `turn_deg` and the upper trunk `lean_m` toward the camera;
    every frame jitters the centres by ~1 cm and the turn by ~2 deg."""
    rng = np.random.default_rng(seed)
    pts, labs = [], []
    t = np.radians(turn_deg + rng.normal(0, 2.0))
    for part, (c, s) in BLOBS.items():
        c = np.asarray(c) + rng.normal(0, 0.01, 3)
        if part == "upper_trunk":
            c = c - [0.0, 0.0, lean_m]
        u = rng.uniform(-1, 1, (700, 2))
        u = u[np.hypot(u[:, 0], u[:, 1]) <= 1]
        x, y = u[:, 0] * s[0], u[:, 1] * s[1]
        z = -s[2] * np.sqrt(np.clip(1 - u[:, 0] ** 2, 0, 1))  # the front, toward the camera
        if part in TRUNKS:  # turned about the vertical
            x, z = np.cos(t) * x - np.sin(t) * z, np.sin(t) * x + np.cos(t) * z
        p = np.stack([x, y, z], axis=1) + c + rng.normal(0, 0.003, (len(x), 3))
        pts.append(p)
        labs.append(np.full(len(p), LABEL[part], np.uint8))
    return np.concatenate(pts).astype(np.float32)[:, None, :], np.concatenate(labs)[:, None]


def _buffer(n: int, **kw) -> tuple[HoldBuffer, list]:
    buf = HoldBuffer(keep_hz=5.0, down=DOWN, **kw)
    raw = [_frame(100 + i) for i in range(n)]
    for i, (p, lab) in enumerate(raw):
        assert buf.add(0, 3 * i, 0.2 * i, p, lab)
    return buf, raw


def _same(a, b) -> None:
    assert set(a) == set(b)
    for part in a:
        for attr in ("center", "axes", "rotation"):
            assert np.array_equal(getattr(a[part], attr), getattr(b[part], attr)), (part, attr)


def test_each_kept_frame_is_refined_on_the_spine_of_the_frames_so_far():
    buf, _ = _buffer(6)
    for i, f in enumerate(buf.frames):
        med = {
            part: np.median(np.stack([g.fits[part].center for g in buf.frames[: i + 1]]), axis=0)
            for part in TRUNKS
        }
        spine = spine_axis(med["upper_trunk"], med["lower_trunk"], DOWN)
        assert spine is not None and np.array_equal(f.trunk_axis, spine)
        # these blobs' fronts are flat: each frame's chest is read as an open jacket's
        jacket = flat_front(f.fits["upper_trunk"], f.points["upper_trunk"], DOWN, spine)
        for part in TRUNKS:
            want = refine_part(part, f.fits[part], f.points[part], DOWN, spine, open_front=jacket)
            _same({part: f.trunks[part]}, {part: want})
            assert f.trunk_yaw[part] == yaw(want, DOWN)
    # The running spine moves as frames come in: the first frames' are not the last's.
    assert not np.array_equal(buf.frames[0].trunk_axis, buf.frames[-1].trunk_axis)


def test_without_a_vertical_the_buffer_only_fits():
    buf = HoldBuffer(keep_hz=5.0)
    buf.add(0, 0, 0.0, *_frame(1))
    assert buf.frames[0].trunks == {} and buf.frames[0].trunk_axis is None


def test_the_combination_of_frames_refined_on_its_spine_is_the_slow_models_bit_for_bit():
    buf, raw = _buffer(5)
    slow = fit_hold(raw, DOWN, ReverseTreeModel())
    # The same frames, refined on the spine of all five (what fit_hold refines them on).
    med = {
        part: np.median(np.stack([f.fits[part].center for f in buf.frames]), axis=0)
        for part in TRUNKS
    }
    spine = spine_axis(med["upper_trunk"], med["lower_trunk"], DOWN)
    on_final = []
    for f in buf.frames:
        trunks, yaws = refine_trunks(f.fits, f.points, DOWN, spine)
        on_final.append(
            FrameFits(
                f.frame_index, f.fits, f.points, f.forearm_distance_m, trunks, yaws, spine.copy()
            )
        )
    _same(combine_fits(on_final, DOWN, ReverseTreeModel()), slow)


def test_the_fast_model_keeps_the_slow_models_centres_and_spine():
    buf, raw = _buffer(6)
    slow = fit_hold(raw, DOWN, ReverseTreeModel())
    fast = combine_fits(buf.frames, DOWN, ReverseTreeModel())
    for part in TRUNKS:  # the median-yaw frame was refined on an earlier spine than the last
        y = np.array([f.trunk_yaw[part] for f in buf.frames])
        picked = buf.frames[median_index(y)]
        assert not np.array_equal(picked.trunk_axis, buf.frames[-1].trunk_axis)
    assert set(fast) == set(slow)
    for part in ("upper_trunk", "lower_trunk", "left_lower_arm", "right_lower_arm"):
        assert np.array_equal(fast[part].center, slow[part].center), part
    for part in TRUNKS:  # both trunks lie on the combined frames' spine, as in the slow model
        k = int(np.argmax(np.abs(fast[part].rotation.T @ DOWN)))
        ks = int(np.argmax(np.abs(slow[part].rotation.T @ DOWN)))
        assert abs(float(fast[part].rotation[:, k] @ slow[part].rotation[:, ks])) == (
            pytest.approx(1.0, abs=1e-12)
        )
        r = fast[part].rotation
        assert np.allclose(r.T @ r, np.eye(3), atol=1e-12) and np.linalg.det(r) > 0


def test_the_spread_reads_the_yaws_measured_on_arrival():
    buf, raw = _buffer(5)
    _, spread = fit_hold_with_spread(buf.frames, DOWN, ReverseTreeModel())
    lower = np.degrees([f.trunk_yaw["lower_trunk"] for f in buf.frames])
    assert spread.lower_trunk_deg == pytest.approx(float(np.std(lower, ddof=1)), abs=1e-12)
    assert spread.n_frames == 5 and spread.lower_trunk_deg > 0


def test_the_shoulder_weight_reaches_the_model_and_its_spread():
    # The blobs' trunks turn by ~12 deg while the upper arms stay side by side (a frontal line):
    # weight 0 reads the chest alone, in the model and in its spread alike.
    buf, _ = _buffer(5)
    surface = np.degrees([f.trunk_yaw["upper_trunk"] for f in buf.frames])
    tree = ReverseTreeModel()
    alone, alone_spread = fit_hold_with_spread(buf.frames, DOWN, tree, shoulder_weight=0.0)
    blended, blended_spread = fit_hold_with_spread(
        buf.frames, DOWN, tree, shoulder_max_pull_deg=90.0
    )
    bounded, bounded_spread = fit_hold_with_spread(buf.frames, DOWN, tree)
    y_alone = np.degrees(yaw(alone["upper_trunk"], DOWN))
    y_blended = np.degrees(yaw(blended["upper_trunk"], DOWN))
    y_bounded = np.degrees(yaw(bounded["upper_trunk"], DOWN))
    assert y_alone == pytest.approx(float(np.median(surface)), abs=0.5)
    assert abs(y_blended) < abs(y_alone) - 3.0  # halfway toward the arms' frontal line
    # by default the line pulls the chest's reading by SHOULDER_MAX_PULL_DEG at most (turned
    # onto a leaning spine, a set yaw reads back a few tenths of a degree off)
    assert abs(y_alone) - abs(y_bounded) == pytest.approx(SHOULDER_MAX_PULL_DEG, abs=0.5)
    assert alone_spread.upper_trunk_deg == pytest.approx(float(np.std(surface, ddof=1)))
    assert blended_spread.upper_trunk_deg != pytest.approx(alone_spread.upper_trunk_deg)
    # the spread shows the two cues' disagreement whatever the bound
    assert bounded_spread.upper_trunk_deg == pytest.approx(blended_spread.upper_trunk_deg)


def test_onto_axis_keeps_the_facing_and_takes_the_new_spine():
    p, lab = _frame(7, turn_deg=20.0)
    buf = HoldBuffer(keep_hz=5.0, down=DOWN)
    buf.add(0, 0, 0.0, p, lab)
    e = buf.frames[0].trunks["upper_trunk"]
    assert np.allclose(onto_axis(e, buf.frames[0].trunk_axis, DOWN).rotation, e.rotation)
    new_axis = np.array([0.05, -1.0, -0.12])  # leaning toward the camera and sideways
    r = onto_axis(e, new_axis, DOWN)
    k = int(np.argmax(np.abs(r.rotation.T @ DOWN)))
    assert abs(float(r.rotation[:, k] @ new_axis / np.linalg.norm(new_axis))) == pytest.approx(1)
    assert np.allclose(r.rotation.T @ r.rotation, np.eye(3), atol=1e-12)
    assert np.array_equal(r.center, e.center) and np.array_equal(r.axes, e.axes)

    def facing(x):  # the horizontal direction in the plane of the long axis and the normal
        rot = x.rotation
        kk = int(np.argmax(np.abs(rot.T @ DOWN)))
        jj = min((c for c in range(3) if c != kk), key=lambda c: x.axes[c])
        v, n = rot[:, kk], rot[:, jj]
        h = n - v * (n @ DOWN) / (v @ DOWN)
        return h / np.linalg.norm(h)

    assert np.allclose(facing(r), facing(e), atol=1e-12)
    assert abs(yaw(r, DOWN) - yaw(e, DOWN)) < np.radians(1.0)


def test_a_deferred_frame_is_fitted_first_by_the_next_add():
    raw = [_frame(200 + i) for i in range(4)]
    buf = HoldBuffer(keep_hz=5.0, down=DOWN)
    ref = HoldBuffer(keep_hz=5.0, down=DOWN)
    for i, (p, lab) in enumerate(raw):
        ref.add(0, 3 * i, 0.2 * i, p, lab)
        buf.add(0, 3 * i, 0.2 * i, p, lab, defer=i == 2)
        if i == 2:  # kept, not fitted: the model built now sees only the frames before it
            assert [f.frame_index for f in buf.since(0)] == [0, 3]
            assert buf.last_fit_ms == 0.0
    assert [f.frame_index for f in buf.frames] == [0, 3, 6, 9]
    for a, b in zip(buf.frames, ref.frames, strict=True):  # the same fits, the same spines
        _same(a.trunks, b.trunks)
        assert np.array_equal(a.trunk_axis, b.trunk_axis)


def test_a_deferred_frame_of_a_run_that_ended_is_dropped():
    buf = HoldBuffer(keep_hz=5.0, down=DOWN)
    buf.add(0, 0, 0.0, *_frame(1))
    buf.add(0, 3, 0.2, *_frame(2), defer=True)
    buf.add(None, 4, 0.27, *_frame(3))
    assert buf.frames == []
    buf.add(5, 5, 0.33, *_frame(4), defer=True)
    buf.add(9, 9, 0.6, *_frame(5))  # another run began: the deferred frame is not of it
    assert [f.frame_index for f in buf.frames] == [9]
    buf.add(9, 12, 0.8, *_frame(6), defer=True)
    buf.flush()
    assert [f.frame_index for f in buf.frames] == [9, 12] and buf.last_fit_ms > 0


def test_the_median_frame_of_an_even_count_is_the_earlier_middle_one_whatever_the_rounding():
    assert median_index(np.array([0.3, -0.1, 0.2])) == 2
    # Of an even count the two middle values are equally far from their mean: the earlier
    # frame is taken, in either order of the values.
    assert median_index(np.array([0.0, 0.4, 0.1, 0.3])) == 2
    assert median_index(np.array([0.0, 0.1, 0.4, 0.3])) == 1
    y = np.array([-0.27513, -0.30593, -0.39858, -0.40617, -0.38543, -0.32952])
    assert median_index(y) == 4 and median_index(y[::-1]) == 0
    assert median_index(np.array([0.5, 0.5])) == 0
    with pytest.raises(ValueError, match="no values"):
        median_index(np.array([]))
