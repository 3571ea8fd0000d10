"""The confidence decile table of eval, on hand-made poses; the fit of
bench/calibrate_confidence.py on inputs whose true relation is known."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import cv2
import numpy as np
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


def _report(poses: list[tuple[float, float, str, str]]) -> dict:
    """An eval JSON of one session: (lower, upper trunk deg, detected level, coder's level)."""
    detected, labelled = [], []
    for k, (lo, up, got, want) in enumerate(poses):
        comp = {
            "lower_trunk_angle_deg": lo,
            "upper_trunk_angle_deg": up,
            "lean_toward_deg": 0.0,
            "lean_side_deg": 0.0,
            "arms_offset_m": 0.0,
            "spread": {"lower_trunk_deg": 0.5, "upper_trunk_deg": 0.5},
        }
        detected.append(
            {
                "start_frame": 100 * k,
                "end_frame": 100 * k + 50,
                "level": got,
                "finer": 5,
                "components": comp,
            }
        )
        labelled.append(
            {
                "start_frame": 100 * k,
                "end_frame": 100 * k + 50,
                "level": want,
                "finer": 5,
                "components": None,
            }
        )
    return {
        "per_session": [
            {
                "name": "s",
                "detected": detected,
                "labelled": labelled,
                "assigned": list(range(len(poses))),
            }
        ]
    }


BENCH = Path(__file__).resolve().parents[2] / "bench" / "calibrate_confidence.py"


def _bench_module():
    spec = importlib.util.spec_from_file_location("calibrate_confidence", BENCH)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_fit_recovers_a_known_logistic_model():
    bench = _bench_module()
    rng = np.random.default_rng(21)
    n = 4000
    # Columns as feature_matrix gives them: ones, the error model's logit, reads II.
    x = np.column_stack(
        [np.ones(n), rng.uniform(-6.0, 6.0, n), (rng.uniform(size=n) < 0.4).astype(float)]
    )
    truth = np.array([1.0, 0.6, -1.2])
    right = rng.uniform(size=n) < 1.0 / (1.0 + np.exp(-(x @ truth)))
    w = bench.fit_weights(x, right)
    assert w == pytest.approx(truth, abs=0.2)
    # An input left out gets weight 0; the others take up what it explained.
    w2 = bench.fit_weights(x, right, use=("logit_p",))
    assert w2[2] == 0.0 and w2[1] > 0.3
    # A truth sharper than the propagation (weight 2 on its logit): held at 1, never sharpened.
    sharp = np.array([0.0, 2.0, 0.0])
    right = rng.uniform(size=n) < 1.0 / (1.0 + np.exp(-(x @ sharp)))
    assert bench.fit_weights(x, right)[1] == pytest.approx(1.0)
    # The model the weights make gives the logistic's probabilities.
    m = bench.with_weights(bench.CALIBRATION, truth)
    assert (m.logit_shift, m.logit_scale, m.level_ii_coef) == tuple(truth)


def test_auc_log_loss_and_brier_by_hand():
    # Right poses at 0.9, 0.8, 0.6; wrong at 0.7, 0.6: pairs won 2 + 2 + 0.5 of 6.
    conf, right = [0.9, 0.8, 0.6, 0.7, 0.6], [True, True, True, False, False]
    t = decile_table(list(zip(conf, right, strict=True)))
    assert t["auc"] == pytest.approx(4.5 / 6)
    assert decile_table([(0.5, True), (0.6, True)])["auc"] is None
    want = -(np.log(0.9) + np.log(0.8) + np.log(0.6) + np.log(0.3) + np.log(0.4)) / 5
    assert t["log_loss"] == pytest.approx(want)
    assert t["brier"] == pytest.approx((0.01 + 0.04 + 0.16 + 0.49 + 0.36) / 5)


def test_bench_fits_on_one_set_checks_on_another_and_never_sharpens(tmp_path):
    import json
    import re
    import subprocess
    import sys

    bench = BENCH
    # Far from 3 deg: right; near it: wrong half the time. A sharper Platt scale than 1 would
    # fit these few poses better; the fit must not take it.
    far = [(30.0, 30.0, "I", "I")] * 6
    near = [(3.5, 30.0, "II", "II"), (3.5, 30.0, "II", "III")] * 3
    dev, other = tmp_path / "dev.json", tmp_path / "other.json"
    dev.write_text(json.dumps(_report(far + near)))
    other.write_text(json.dumps(_report(near + far[:2])))
    plot = tmp_path / "reliability.png"
    r = subprocess.run(
        [sys.executable, str(bench), str(dev), "--check", str(other), "--plot", str(plot)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    fitted = re.search(r"fitted .*logit_scale=([0-9.]+)", r.stdout)
    assert fitted and 0.0 <= float(fitted.group(1)) <= 1.0
    assert "development: 12 matched poses, 9 right" in r.stdout
    assert "check set: 8 matched poses, 5 right" in r.stdout
    assert "check set, fitted model: log loss" in r.stdout
    assert "check set, constant 0.750 (development's accuracy)" in r.stdout
    img = cv2.imread(str(plot))
    assert img is not None and img.shape[0] > 200 and img.shape[1] > 200
    # --check alone scores the shipped model and fits nothing.
    only = subprocess.run(
        [sys.executable, str(bench), "--check", str(other)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert only.returncode == 0, only.stderr
    assert "check set, shipped model" in only.stdout and "fitted" not in only.stdout
    bad = subprocess.run(
        [sys.executable, str(bench), str(tmp_path / "none.json")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1


def test_the_fit_recovers_the_floor_and_the_weights_poses_were_drawn_from():
    from services.geometry.uncertainty import Uncertainty, level_confidence
    from services.nisa.components import classify_components
    from services.nisa.scale import nisa_level

    bench = _bench_module()
    truth = Uncertainty(
        trunk_floor_deg=2.0,
        upper_trunk_floor_deg=8.0,
        lean_floor_deg=0.5,
        arms_floor_m=0.03,
        spread_scale=0.5,
        logit_scale=1.0,
        logit_shift=0.5,
        level_ii_coef=-1.0,
    )
    rng = np.random.default_rng(5)
    poses = []
    for k in range(1200):
        v = dict(
            zip(
                ("lower_trunk_angle_deg", "upper_trunk_angle_deg", "lean_toward_deg"),
                rng.uniform([0.0, 0.0, -15.0], [40.0, 40.0, 15.0]),
                strict=True,
            ),
            lean_side_deg=float(rng.uniform(-15.0, 15.0)),
            arms_offset_m=float(rng.uniform(-0.2, 0.2)),
        )
        c = classify_components(**v)
        level = nisa_level(c.lower_trunk, c.upper_trunk, c.lean, c.arms)[0]
        spread = dict(
            zip(("lower_trunk_deg", "upper_trunk_deg"), rng.uniform(0, 3, 2), strict=True)
        )
        comp = {**v, "spread": spread}
        right = bool(rng.uniform() < level_confidence(v, level, spread, truth))
        poses.append((comp, level, right, f"s{k % 12}"))
    grid = {
        "trunk_floor_deg": (2.0,),
        "upper_trunk_floor_deg": (2.0, 8.0),
        "lean_floor_deg": (0.5,),
        "spread_scale": (0.5,),
    }
    model, _ = bench.fit(poses, grid=grid)
    assert model.upper_trunk_floor_deg == 8.0
    assert model.logit_scale == pytest.approx(1.0, abs=0.25)
    assert model.logit_shift == pytest.approx(0.5, abs=0.6)
    assert model.level_ii_coef == pytest.approx(-1.0, abs=0.4)
