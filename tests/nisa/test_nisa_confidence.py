"""The level's confidence: a probability, high far from every threshold with a steady hold,
about even on a threshold that changes the level, monotone in the margin and the spread."""

from __future__ import annotations

import numpy as np
import pytest

from services.geometry.uncertainty import LOGIT_CLIP, confidence_features
from services.nisa.components import classify_components
from services.nisa.confidence import (
    CALIBRATION,
    MEASURES,
    RAW,
    Uncertainty,
    lean_open_probability,
    level_confidence,
    level_probabilities,
    margins,
)
from services.nisa.scale import nisa_level

STEADY = {
    "lower_trunk_deg": 0.2,
    "upper_trunk_deg": 0.2,
    "lean_toward_deg": 0.2,
    "lean_side_deg": 0.2,
    "arms_m": 0.002,
}


def pose(lower=0.0, upper=0.0, toward=0.0, side=0.0, arms=0.0) -> dict[str, float]:
    return dict(zip(MEASURES, (lower, upper, toward, side, arms), strict=False))


def level_of(v) -> str:
    c = classify_components(**v)
    return nisa_level(c.lower_trunk, c.upper_trunk, c.lean, c.arms)[0]


def test_far_from_every_threshold_and_steady_is_sure():
    v = pose(lower=40.0, upper=45.0, toward=0.0, side=0.0, arms=0.3)  # A, A, upright: level I
    assert level_of(v) == "I"
    assert level_confidence(v, "I", STEADY, RAW) > 0.95
    assert level_confidence(v, "IV", STEADY, RAW) < 0.01
    # The shipped, recalibrated mapping still ranks it above a pose on a threshold.
    assert level_confidence(v, "I", STEADY) > level_confidence(pose(upper=15.0), "IV", STEADY)


def test_on_a_threshold_that_changes_the_level_is_about_even():
    # Lower trunk toward; the upper trunk at 15 deg is N (level IV) or A (level II).
    v = pose(lower=0.0, upper=15.0)
    assert level_confidence(v, level_of(v), STEADY, RAW) <= 0.55
    # With small floors the other components are certain: exactly the threshold's even odds.
    sharp = Uncertainty(
        trunk_floor_deg=0.1, lean_floor_deg=0.1, arms_floor_m=0.001, spread_scale=1.0
    )
    assert level_confidence(v, level_of(v), STEADY, sharp) == pytest.approx(0.5, abs=0.02)


@pytest.mark.parametrize("model", [RAW, CALIBRATION], ids=["raw", "shipped"])
def test_monotone_in_the_margin_and_the_spread(model):
    by_margin = [
        level_confidence(pose(upper=a), "IV", STEADY, model) for a in (15.0, 13.0, 11.0, 9.0)
    ]
    assert all(b > a for a, b in zip(by_margin, by_margin[1:], strict=False))
    by_spread = [
        level_confidence(pose(upper=10.0), "IV", {**STEADY, "upper_trunk_deg": s}, model)
        for s in (0.0, 2.0, 4.0, 8.0)
    ]
    assert all(b < a for a, b in zip(by_spread, by_spread[1:], strict=False))
    # A lean near 10 deg sideways drops T/N from IV to III: the closer, the less sure.
    lean = [level_confidence(pose(upper=8.0, side=s), "IV", STEADY, model) for s in (9.5, 7.0, 3.0)]
    assert all(b > a for a, b in zip(lean, lean[1:], strict=False))


def test_probabilities_of_the_levels_sum_to_one_and_stay_in_range():
    rng = np.random.default_rng(3)
    for _ in range(50):
        v = pose(*rng.uniform([0, 0, -20, -20, -0.2], [60, 60, 20, 20, 0.2]))
        spread = dict(zip(STEADY, rng.uniform(0, [6, 6, 4, 4, 0.05]), strict=False))
        p = level_probabilities(v, spread)
        assert sum(p.values()) == pytest.approx(1.0)
        assert all(0.0 <= x <= 1.0 for x in p.values())
        assert 0.0 <= level_confidence(v, level_of(v), spread) <= 1.0


def test_lean_quadrature_matches_a_seeded_monte_carlo():
    rng = np.random.default_rng(11)
    for toward, side, st, ss in (
        (11.0, 4.0, 2.0, 3.0),
        (6.0, 9.0, 3.0, 2.5),
        (-12.0, 2.0, 2.0, 2.0),
    ):
        t = toward + st * rng.standard_normal(200_000)
        s = side + ss * rng.standard_normal(200_000)
        upright = np.maximum(np.abs(t), np.abs(s)) <= 10.0
        forward = (np.abs(t) > 10.0) & (np.abs(t) >= np.abs(s)) & (t > 0)
        mc = float(np.mean(upright | forward))
        assert lean_open_probability(toward, side, st, ss) == pytest.approx(mc, abs=0.005)


def test_margins_and_bad_input():
    m = margins(pose(lower=5.0, upper=20.0, toward=12.0, side=2.0, arms=-0.05))
    assert m["lower_trunk_deg"] == pytest.approx(2.0)
    assert m["upper_trunk_deg"] == pytest.approx(5.0)
    assert m["lean_deg"] == pytest.approx(2.0)
    assert m["arms_m"] == pytest.approx(0.03)
    with pytest.raises(ValueError, match="lean_toward_deg"):
        level_confidence(pose(toward=float("nan")), "IV")
    with pytest.raises(ValueError, match="level"):
        level_confidence(pose(), "V")
    with pytest.raises(ValueError, match="spread"):
        level_confidence(pose(), "IV", {"arms_m": -1.0})
    with pytest.raises(ValueError):
        Uncertainty(trunk_floor_deg=0.0, lean_floor_deg=1.0, arms_floor_m=0.01, spread_scale=1.0)
    assert CALIBRATION.spread_scale >= 0


def test_the_recalibration_by_hand():
    # Far from every threshold with tiny floors: the error model is sure, its logit clipped.
    sharp = Uncertainty(
        trunk_floor_deg=0.1,
        lean_floor_deg=0.1,
        arms_floor_m=0.001,
        spread_scale=1.0,
        logit_scale=0.5,
        logit_shift=-1.0,
        level_ii_coef=-1.0,
    )
    v = pose(lower=40.0, upper=45.0, arms=0.3)  # A, A, upright: level I
    f = confidence_features(v, "I", STEADY, sharp)
    assert f == pytest.approx({"logit_p": LOGIT_CLIP, "reads_ii": 0.0})
    z = -1.0 + 0.5 * 6.0  # 2.0
    assert level_confidence(v, "I", STEADY, sharp) == pytest.approx(1 / (1 + np.exp(-z)))
    # A, T: level II, which lowers it by its weight.
    w = pose(lower=30.0, upper=0.0, arms=0.3)
    assert level_of(w) == "II"
    z = -1.0 + 0.5 * 6.0 - 1.0  # 1.0
    assert level_confidence(w, "II", STEADY, sharp) == pytest.approx(1 / (1 + np.exp(-z)))
    # The wrong level: the error model's logit is clipped at -LOGIT_CLIP.
    assert confidence_features(w, "IV", STEADY, sharp)["logit_p"] == -LOGIT_CLIP


def test_the_shipped_model_rises_with_the_margin():
    # Lower trunk toward; the upper trunk from its 15 deg threshold (A above: level II) out to
    # 9 deg (N: level IV). The shipped weight on the error model's logit is positive.
    assert CALIBRATION.logit_scale > 0
    conf = [level_confidence(pose(upper=a), "IV", STEADY) for a in (14.9, 14.0, 12.0, 9.0)]
    assert all(b > a for a, b in zip(conf, conf[1:], strict=False))
    assert all(0.0 < c < 1.0 for c in conf)
