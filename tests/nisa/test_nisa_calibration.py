"""The confidence decile table of eval, on hand-made poses."""

from __future__ import annotations

import pytest

from services.nisa.eval_calibration import calibration_pairs, decile_table, format_table
from services.nisa.scoring import ScoredPose, SessionResult


def test_decile_table_counts_means_accuracies_and_top_share():
    # 10 poses at 0.95, 9 right; 10 at 0.55, 3 right (22 points off); 2 at 0.15, none right.
    pairs = (
        [(0.95, k < 9) for k in range(10)]
        + [(0.55, k < 3) for k in range(10)]
        + [(0.15, False), (0.15, False)]
    )
    t = decile_table(pairs)
    d = {round(x["lo"], 1): x for x in t["deciles"]}
    assert d[0.9]["count"] == 10 and d[0.9]["accuracy"] == pytest.approx(0.9)
    assert d[0.9]["mean_confidence"] == pytest.approx(0.95)
    assert d[0.5]["count"] == 10 and d[0.5]["accuracy"] == pytest.approx(0.3)
    assert d[0.1]["count"] == 2 and d[0.3]["count"] == 0 and d[0.3]["accuracy"] is None
    assert t["testable"] == 2 and t["calibrated"] is False  # the 0.5 decile is 25 points off
    # most confident 80 % of 22 poses = 18 (ceil 17.6): the ten 0.95 and eight 0.55
    assert t["top_count"] == 18
    assert t["top_accuracy"] == pytest.approx((9 + 3) / 18)
    assert t["poses"] == 22 and t["accuracy"] == pytest.approx(12 / 22)
    assert "0.9-1.0" in format_table(t)


def test_a_calibrated_list_passes_and_few_poses_are_untestable():
    pairs = [(0.75, k < 7) for k in range(10)] + [(1.0, True)] * 3
    t = decile_table(pairs)
    assert t["calibrated"] is True and t["testable"] == 1
    assert t["deciles"][9]["count"] == 3  # 1.0 falls in the last, closed decile
    assert decile_table(pairs[:5])["calibrated"] is None
    with pytest.raises(ValueError, match="confidence"):
        decile_table([(float("nan"), True)])


def test_calibration_pairs_use_matched_poses_only():
    labelled = [
        ScoredPose(0, 99, "IV", 11),
        ScoredPose(200, 299, "II", 5),
        ScoredPose(400, 499, "I", 2),
    ]
    detected = [
        ScoredPose(10, 99, "IV", 11, {"confidence": 0.8}),
        ScoredPose(200, 290, "III", 8, {"confidence": 0.4}),
        ScoredPose(600, 700, "I", 2, {"confidence": 0.9}),
    ]  # spurious; pose 3 missed
    r = SessionResult("s", 800, detected, labelled, None)
    assert calibration_pairs([r]) == [(0.8, True), (0.4, False)]
