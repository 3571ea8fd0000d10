"""StillnessDetector: fps-aware, start frame, sway, missing frames, end on movement."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.static_pose import StillnessDetector


def _run(fps: float, n: int, feats, det=None):
    det = det or StillnessDetector(min_hold_s=4.0, tolerance=3.0)
    events = []
    for i in range(n):
        events += det.update(feats(i), i / fps, i)
    return events


@pytest.mark.parametrize("fps", [6.0, 30.0])
def test_declared_after_four_seconds_of_stream_time(fps):
    move_until = int(2 * fps)

    def feats(i):
        return np.array([100.0 + (10.0 * i if i < move_until else 10.0 * move_until), 50.0])

    ev = _run(fps, int(10 * fps), feats)
    starts = [e for e in ev if e.kind == "start"]
    assert len(starts) == 1
    s = starts[0]
    assert abs(s.start_frame - move_until) <= 1
    assert s.time_s - s.start_frame / fps == pytest.approx(4.0, abs=1.5 / fps)


def test_sway_tolerated_and_movement_ends():
    rng = np.random.default_rng(0)

    def feats(i):
        base = np.array([200.0, 120.0, 40.0, 60.0])
        if i >= 200:
            base = base + (i - 199) * 2.0
        return base + rng.normal(0, 0.7, 4)

    ev = _run(30.0, 260, feats)
    kinds = [e.kind for e in ev]
    assert kinds == ["start", "end"]
    end = ev[1]
    assert end.start_frame == 0
    assert 198 <= end.end_frame <= 201


def test_single_missing_frames_and_one_outlier_do_not_end():
    def feats(i):
        if i % 17 == 5:
            return None
        if i == 60:
            return np.array([500.0, 500.0])
        return np.array([10.0, 10.0])

    ev = _run(30.0, 200, feats)
    assert [e.kind for e in ev] == ["start"]


def test_long_gap_ends_pose():
    def feats(i):
        return None if 150 <= i < 170 else np.array([1.0, 2.0])

    ev = _run(30.0, 400, feats)
    assert [e.kind for e in ev] == ["start", "end", "start"]
    assert ev[2].start_frame == 170


def test_relative_tolerance_scales_with_box_size():
    det = StillnessDetector(
        min_hold_s=1.0, rel_tolerance=0.1, min_tolerance=1.0, still_quantile=1.0
    )
    ev = []
    for i in range(60):
        f = np.array([100.0 + (6.0 if i % 2 else 0.0)])
        ev += det.update(f, i / 30, i, scale=np.array([100.0]))
    assert any(e.kind == "start" for e in ev)  # 6 px jitter < 10 % of a 100 px box
    det = StillnessDetector(
        min_hold_s=1.0, rel_tolerance=0.1, min_tolerance=1.0, still_quantile=1.0
    )
    ev = []
    for i in range(60):
        f = np.array([100.0 + (6.0 if i % 2 else 0.0)])
        ev += det.update(f, i / 30, i, scale=np.array([20.0]))
    assert not any(e.kind == "start" for e in ev)


def test_bad_parameters():
    with pytest.raises(ValueError, match="min_hold_s"):
        StillnessDetector(min_hold_s=0)


def test_one_jittery_group_tolerated_two_moving_groups_end():
    rng = np.random.default_rng(2)
    det = StillnessDetector(min_hold_s=2.0, tolerance=2.0, group_size=4, max_moving_groups=1)
    ev = []
    for i in range(150):
        f = np.zeros(12)
        f[4:8] = rng.normal(0, 10, 4)  # one part's box jumps around
        if i >= 120:
            f[0:4] += (i - 119) * 3.0  # two parts move together
            f[8:12] += (i - 119) * 3.0
        ev += det.update(f, i / 30.0, i)
    assert [e.kind for e in ev] == ["start", "end"]
    assert ev[0].start_frame == 0 and 118 <= ev[1].end_frame <= 121


def _flicker_features(i: int, rng) -> np.ndarray:
    """Three parts (4 numbers each): part 0 flips between two segmentation states on random
    frames, part 1 jitters now and then, part 2 holds; parts 0 and 2 move from frame 200."""
    f = np.zeros(12)
    if rng.random() < 0.5:
        f[0:4] = [0.0, 12.0, 0.0, 20.0]  # e.g. a hand at the chin given to the head
    if rng.random() < 0.3:
        f[4:8] = rng.normal(0, 10, 4)
    if i >= 200:
        f[0:4] += (i - 199) * 3.0
        f[8:12] += (i - 199) * 3.0
    return f


@pytest.mark.parametrize("multimodal", [False, True])
def test_flickering_part_holds_with_multimodal_anchor_only(multimodal):
    rng = np.random.default_rng(5)
    det = StillnessDetector(
        min_hold_s=4.0,
        tolerance=2.0,
        group_size=4,
        max_moving_groups=1,
        outlier_frac=0.34,
        anchor_frames=15,
        multimodal_anchor=multimodal,
    )
    ev = []
    for i in range(240):
        ev += det.update(_flicker_features(i, rng), i / 15.0, i)
    starts = [e for e in ev if e.kind == "start"]
    if not multimodal:
        # The flip and the jitter coincide on ~15 % of frames: runs keep breaking.
        assert not any(e.start_frame < 60 for e in starts)
        return
    assert [e.kind for e in ev] == ["start", "end"]
    assert ev[0].start_frame <= 2  # stillness began at the stream's start
    assert 198 <= ev[1].end_frame <= 201  # the real movement still ends it


#: One frame's part boxes (x0, y0, x1, y1 px), every part seen.
BOXES = {
    "head": (10, 0, 30, 20),
    "upper_trunk": (0, 20, 40, 60),
    "lower_trunk": (0, 60, 40, 90),
    "left_upper_arm": (40, 20, 50, 50),
    "right_upper_arm": (-10, 20, 0, 50),
    "left_lower_arm": (30, 40, 45, 50),
    "right_lower_arm": (0, 45, 20, 55),
}


def test_part_box_features_union_of_forearms_and_missing_parts():
    from services.perception.static_pose import part_box_features

    boxes = BOXES
    f, s = part_box_features(boxes, None)
    assert f.shape == s.shape == (24,)
    assert list(f[20:]) == [22.5, 47.5, 45.0, 15.0]  # the forearms' union (0, 40)-(45, 55)
    assert list(s[:4]) == [20, 20, 20, 20]
    # One part missing: its last value is kept; three missing: a missing frame.
    f2, _ = part_box_features({**boxes, "head": None}, f)
    assert list(f2[:4]) == list(f[:4])
    # Missing with nothing before it (hidden from the stream's first frame): 0, scale 1.
    f3, s3 = part_box_features({**boxes, "right_upper_arm": None}, None)
    assert list(f3[16:20]) == [0.0] * 4 and list(s3[16:20]) == [1.0] * 4
    assert list(f3[:16]) == list(f[:16]) and list(f3[20:]) == list(f[20:])
    gone = {**boxes, "head": None, "upper_trunk": None, "lower_trunk": None}
    assert part_box_features(gone, f) == (None, None)
    assert part_box_features(gone, None) == (None, None)


def test_a_part_hidden_from_the_first_frame_does_not_stop_a_hold():
    # A far upper arm behind a trunk turned away is not in any frame of the hold: the hold is
    # still declared. Before, every frame was a missing one until the part was first seen.
    from services.perception.stage_config import StaticPoseConfig
    from services.perception.static_pose import StillnessDetector, part_box_features

    boxes = {**BOXES, "right_upper_arm": None, "right_lower_arm": None}
    det = StillnessDetector(**StaticPoseConfig().detector_kwargs())
    last, events = None, []
    for i in range(60):
        f, scale = part_box_features(boxes, last)
        last = last if f is None else f
        events += det.update(f, i / 10.0, i, scale=scale)
    assert [e.kind for e in events] == ["start"] and events[0].start_frame == 0
    # the arm coming into view, upper arm and forearm (two parts: one is jitter), is a movement
    seen = {**boxes, "right_upper_arm": (-10, 20, 0, 50), "right_lower_arm": (-20, 45, 0, 75)}
    for i in range(60, 70):
        f, scale = part_box_features(seen, last)
        events += det.update(f, i / 10.0, i, scale=scale)
    assert [e.kind for e in events] == ["start", "end"]
