"""Matching, agreement, Cohen's kappa and the report's JSON."""

import json

import numpy as np
import pytest
from sklearn.metrics import cohen_kappa_score

from services.nisa.scoring import (
    ScoredPose,
    SessionResult,
    build_report,
    cohen_kappa,
    match_poses,
)

P = ScoredPose


def test_exact_half_coverage_matches_and_just_below_does_not():
    label = P(100, 199, "IV", 12)  # 100 frames
    assert match_poses([label], [P(150, 260, "IV", 12)]) == [0]  # frames 150..199: 50
    assert match_poses([label], [P(151, 260, "IV", 12)]) == [None]  # 49


def test_greatest_overlap_wins_and_the_other_is_spurious():
    labels = [P(0, 99, "II", 5)]
    dets = [P(0, 59, "II", 4), P(40, 99, "II", 5)]  # 60 and 60: tie -> earlier detection
    assert match_poses(labels, dets) == [0]
    dets = [P(0, 52, "II", 4), P(45, 99, "II", 5)]  # 53 vs 55 frames
    assert match_poses(labels, dets) == [1]
    r = build_report("skeleton", [SessionResult("s", 100, dets, labels)])
    assert (r.matched, r.spurious, r.detected, r.labelled) == (1, 1, 2, 1)
    assert r.finer_agreement == 1.0 and r.level_agreement == 1.0


def test_one_detection_spanning_two_labels_is_assigned_once():
    labels = [P(0, 99, "IV", 11), P(110, 149, "III", 8)]
    dets = [P(20, 149, "IV", 11)]  # covers 80 of the first, all 40 of the second
    assert match_poses(labels, dets) == [0, None]
    r = build_report("multimodal", [SessionResult("s", 150, dets, labels)])
    assert r.confusion_level[3] == [0, 0, 0, 1, 0]
    assert r.confusion_level[2] == [0, 0, 0, 0, 1]  # missed column
    assert r.level_agreement == 0.5 and r.recall == 0.5


def test_missed_counts_against_agreement_and_kappa():
    labels = [P(0, 49, "IV", 12), P(60, 99, "II", 5), P(120, 169, "I", 2), P(200, 249, "II", 6)]
    dets = [P(0, 49, "IV", 12), P(60, 99, "II", 4), P(300, 340, "I", 1)]  # last is spurious
    r = build_report("skeleton", [SessionResult("s", 400, dets, labels)])
    assert (r.labelled, r.detected, r.matched, r.spurious) == (4, 3, 2, 1)
    assert r.level_agreement == pytest.approx(2 / 4)
    assert r.finer_agreement == pytest.approx(1 / 4)
    expected = cohen_kappa_score(["IV", "II", "I", "II"], ["IV", "II", "missed", "missed"])
    assert r.kappa_level == pytest.approx(expected)
    expected_f = cohen_kappa_score(["12", "5", "2", "6"], ["12", "4", "missed", "missed"])
    assert r.kappa_finer == pytest.approx(expected_f)
    assert np.array(r.confusion_level).sum() == 4


@pytest.mark.parametrize("seed", range(5))
def test_kappa_matches_sklearn(seed):
    rng = np.random.default_rng(seed)
    cats = ["I", "II", "III", "IV", "missed"]
    a = list(rng.choice(cats[:4], size=60))
    b = [x if rng.random() < 0.6 else rng.choice(cats) for x in a]
    assert cohen_kappa(a, b) == pytest.approx(cohen_kappa_score(a, b))


def test_kappa_undefined_is_nan_and_null_in_json():
    assert np.isnan(cohen_kappa(["II", "II"], ["II", "II"]))
    r = build_report("skeleton", [SessionResult("s", 10, [P(0, 9, "II", 5)], [P(0, 9, "II", 5)])])
    assert r.level_agreement == 1.0 and r.kappa_level is None
    assert r.per_session[0]["truth"] is None  # labels but no generator's truth (a real session)
    assert json.loads(r.to_json())["kappa_level"] is None


def test_unlabelled_sessions_give_detections_only():
    r = build_report("multimodal", [SessionResult("real", 300, [P(0, 120, "II", 5)], None)])
    assert (r.labelled, r.detected, r.matched, r.spurious) == (0, 1, 0, 0)
    assert r.level_agreement is None and r.recall is None
    assert r.per_session[0]["labelled"] is None and len(r.per_session[0]["detected"]) == 1


def test_json_keys_and_table_text():
    labels = [P(0, 49, "IV", 12), P(60, 99, "II", 5)]
    dets = [P(2, 49, "IV", 11), P(60, 99, "I", 2)]
    r = build_report(
        "skeleton",
        [SessionResult("a", 100, dets, labels), SessionResult("b", 50, [], None)],
        stage_ms={"static_pose": [0.1, 0.3, 0.2], "nisa": [1.0]},
        total_ms=75.0,
    )
    d = json.loads(r.to_json())
    need = {
        "method",
        "sessions",
        "frames",
        "labelled",
        "detected",
        "matched",
        "spurious",
        "level_agreement",
        "finer_agreement",
        "kappa_level",
        "kappa_finer",
        "confusion_level",
        "per_stage_ms",
        "ms_per_frame",
    }
    assert need <= set(d)
    assert d["sessions"] == 2 and d["frames"] == 150
    assert d["per_stage_ms"] == {"static_pose": pytest.approx(0.2), "nisa": 1.0}
    assert d["ms_per_frame"] == pytest.approx(0.5)
    assert len(d["confusion_level"]) == 4 and all(len(row) == 5 for row in d["confusion_level"])
    assert 0.0 <= d["level_agreement"] <= 1.0
    text = r.table_v()
    assert "88.0%" in text and "63.0%" in text and "0.78" in text and "0.31" in text
    assert " 50.0%" in text  # this run's level agreement


def test_bad_pose_rejected():
    with pytest.raises(ValueError, match="end_frame 3 is before start_frame 5"):
        P(5, 3, "II", 5)
    with pytest.raises(ValueError, match="level must be"):
        P(0, 3, "V", 5)
