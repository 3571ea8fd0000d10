"""The demo's pure summary: agreement with ground truth, holds, latency statistics."""

from __future__ import annotations

from schemas.nisa import AccessibilityLevel
from services.demo.observer import describe_action, describe_pose
from services.demo.summary import (
    Observed,
    detected_holds,
    format_summary,
    scored_holds,
    summarise,
    truth_holds,
    truth_of_pose,
)


def _truth(spec):
    """[(first, last, level, finer, held)] -> frame -> (level, finer, held)."""
    out = {}
    for a, b, lv, fi, held in spec:
        for k in range(a, b + 1):
            out[k] = (lv, fi, held)
    return out


TRUTH = _truth(
    [
        (0, 9, "II", 5, False),
        (10, 79, "IV", 12, True),
        (80, 89, "II", 5, False),
        (90, 159, "I", 2, True),
    ]
)


def test_truth_holds_are_runs_of_held_frames():
    assert truth_holds(TRUTH) == [(10, 79, "IV", 12), (90, 159, "I", 2)]


def test_truth_of_pose_is_the_majority_of_held_frames():
    assert truth_of_pose(TRUTH, 5, 70) == ("IV", 12)  # transition frames do not vote
    assert truth_of_pose(TRUTH, 70, 150) == ("I", 2)  # 61 frames of I against 10 of IV
    assert truth_of_pose(TRUTH, 0, 9) is None


def test_summary_scores_the_last_level_of_each_pose():
    obs = Observed(fps=10.0, truth=TRUTH)
    obs.levels = [
        {"level": "III", "finer": 9, "pose_id": 1, "start_frame": 12, "latency_ms": 40.0},
        {
            "level": "IV",
            "finer": 12,
            "pose_id": 1,
            "start_frame": 12,
            "latency_ms": 30.0,
        },  # revised
        {"level": "II", "finer": 5, "pose_id": 2, "start_frame": 95, "latency_ms": 50.0},
    ]
    obs.pose_ends = {1: 78, 2: 150}
    obs.actions = [
        {"valence": "neutral", "rule": "VI.positive", "latency_ms": 10.0},
        {"valence": "negative", "rule": "VII.I.negative", "latency_ms": None},
    ]
    obs.frames_published, obs.frames_processed = 200, 190
    s = summarise(obs)
    assert s["poses_scored"] == 2
    assert s["level_agreement"] == 0.5 and s["finer_agreement"] == 0.5
    assert s["levels_held"]["IV"] == {"poses": 1, "seconds": 6.7}
    assert s["levels_held"]["II"]["poses"] == 1 and s["levels_held"]["III"]["poses"] == 0
    assert s["actions_by_valence"]["negative"] == 1 and s["actions"] == 2
    assert s["latency"]["pose_to_level"]["n"] == 3
    assert s["latency"]["speech_to_action"] == {"n": 1, "median_ms": 10.0, "p95_ms": 10.0}
    assert s["frames"]["processed_share"] == 0.95
    assert detected_holds(obs) == [(12, 78, "IV", 12), (95, 150, "II", 5)]


def test_a_missed_hold_counts_against_agreement_and_short_holds_are_not_scored():
    truth = _truth(
        [
            (0, 69, "IV", 12, True),
            (70, 79, "II", 5, False),
            (80, 159, "I", 2, True),
            (160, 179, "III", 8, True),
        ]
    )  # the last hold is 2 s: never declarable
    obs = Observed(fps=10.0, truth=truth)
    obs.levels = [{"level": "IV", "finer": 12, "pose_id": 1, "start_frame": 2, "latency_ms": 1.0}]
    obs.pose_ends = {1: 66}
    s = summarise(obs)
    assert s["poses_scored"] == 2 and s["poses_found"] == 1 and s["poses_spurious"] == 0
    assert s["level_agreement"] == 0.5
    assert [h for h, _ in scored_holds(obs)] == [(0, 69, "IV", 12), (80, 159, "I", 2)]
    text = format_summary(s)
    assert "IV: 1 pose / 6 s" in text and "I: 0 poses" in text
    assert "over its 2 holds of 4 s or more" in text and "1 found, 1 missed" in text


def test_plain_words_for_actions_and_poses():
    from tests.foundation.test_schemas import EXAMPLES

    action = next(m for m in EXAMPLES if m.KIND == "interaction.robot_action.v1")
    level = next(m for m in EXAMPLES if m.KIND == AccessibilityLevel.KIND)
    line = describe_action(action)
    assert line.startswith('robot: "Italian food sounds great!"') and "[" not in line
    assert "open mouth smile face" in line and "nod and clap" in line
    once = describe_pose(level, 1, level.start_frame + 59, 15.0)
    assert once.startswith("pose 1: level IV (finer 12 of 12), held 4.0 s;")
    assert "refined" not in once
    assert "refined 1 time while held" in describe_pose(level, 2, None, 15.0)
