"""Fit the level confidence (services.geometry.uncertainty.Uncertainty) on eval reports.

    python bench/calibrate_confidence.py DEV.json [DEV2.json ...] [--check OTHER.json ...]
    python bench/calibrate_confidence.py --check OTHER.json ...     # score the shipped model
    ... --plot reliability.png                                     # reliability diagram

Each JSON is `accessibot eval ... --json` of the multimodal method on labelled sessions: every
detected pose carries its measured values and the hold's spread. Over the labelled poses
matched to a detection ("level right" or not), for every grid point of the error model (lower
and upper trunk floors, lean floor, spread scale) the fit takes the logistic recalibration of
least penalised log loss (intercept, the error model's logit, uncertainty.FEATURES; the logit's
weight kept within [0, 1]: it may soften the propagation, never sharpen it), and keeps the grid
point of least leave-one-session-out log loss, so the grid cannot pick a point that only fits
its own poses. It prints log loss, Brier, AUC (how often a right pose is more confident than a
wrong one), the decile table and the most confident 80 % against all poses, beside a constant
confidence (the development set's accuracy). `--check` scores the shipped and the fitted model
on other reports, fitting nothing there.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from services.geometry.uncertainty import (  # noqa: E402
    CALIBRATION,
    FEATURES,
    Uncertainty,
    confidence_features,
    level_confidence,
)
from services.nisa.eval_calibration import decile_table, format_table  # noqa: E402

#: The arms pick only the finer point, never the level: their floor does not move the level's
#: confidence and is not fitted (kept at the shipped value). The spread scale stays >= 0.5: a
#: hold whose frames scatter must not read surer than a steady one (on seed 1500 a scale of 0
#: scored a leave-one-session-out log loss 0.002 lower, within the noise of 6 wrong poses).
GRID = {
    "trunk_floor_deg": (0.5, 1.0, 2.0, 4.0, 8.0),
    "upper_trunk_floor_deg": (1.0, 2.0, 4.0, 8.0, 12.0),
    "lean_floor_deg": (0.5, 1.0, 2.0, 4.0),
    "spread_scale": (0.5, 1.0, 2.0),
}
#: L2 penalty on the recalibration's weights (not the intercept), in units of the log loss
#: summed over poses: with a few wrong poses per set an unpenalised weight runs off to fit them.
RIDGE = 1.0
#: The recalibration's inputs, in the order of its weights after the intercept.
INPUTS = ("logit_p", *FEATURES)
#: Uncertainty field of each input's weight.
FIELD_OF = {"logit_p": "logit_scale", "reads_ii": "level_ii_coef"}

Pose = tuple[dict, str, bool, str]  # components (values, spread), level read, right, session


def matched_poses(report: dict, source: str = "") -> list[Pose]:
    """(detected components with values and spread, level read, right, session) per label
    matched to a detection that has measured values."""
    out = []
    for s in report["per_session"]:
        if not s.get("labelled"):
            continue
        for lab, j in zip(s["labelled"], s["assigned"], strict=False):
            if j is None:
                continue
            det = s["detected"][j]
            if det.get("components") and "lower_trunk_angle_deg" in det["components"]:
                right = det["level"] == lab["level"]
                out.append((det["components"], det["level"], right, f"{source}:{s['name']}"))
    return out


def feature_matrix(poses: Sequence[Pose], model: Uncertainty) -> np.ndarray:
    """(n, 1 + len(INPUTS)): a column of ones, then INPUTS of each pose under `model`'s error
    model."""
    rows = []
    for comp, level, _, _ in poses:
        f = confidence_features(comp, level, comp.get("spread"), model)
        rows.append([1.0, *(f[k] for k in INPUTS)])
    return np.asarray(rows, float).reshape(len(rows), 1 + len(INPUTS))


def _sigmoid(z: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(z, -30.0, 30.0)))


def _newton(x: np.ndarray, y: np.ndarray, fixed: dict[int, float], ridge: float) -> np.ndarray:
    """Weights of least penalised log loss with the columns in `fixed` held at their values
    (Newton's method, each step halved until the loss falls: a plain step can overshoot when
    the poses are nearly separable)."""
    w = np.zeros(x.shape[1])
    for k, v in fixed.items():
        w[k] = v
    free = [k for k in range(x.shape[1]) if k not in fixed]
    pen = np.array([0.0 if k == 0 else ridge for k in free])

    def objective(v: np.ndarray) -> float:
        z = np.clip(x @ v, -30.0, 30.0)
        return float(np.sum(np.logaddexp(0.0, z) - y * z) + 0.5 * np.sum(pen * v[free] ** 2))

    loss = objective(w)
    for _ in range(100):
        p = _sigmoid(x @ w)
        xf = x[:, free]
        grad = xf.T @ (p - y) + pen * w[free]
        hess = (xf * (p * (1 - p))[:, None]).T @ xf + np.diag(pen) + 1e-9 * np.eye(len(free))
        step = np.linalg.solve(hess, grad)
        for _ in range(30):
            trial = w.copy()
            trial[free] -= step
            new = objective(trial)
            if new <= loss:
                break
            step = step / 2.0
        else:
            break
        w, gain, loss = trial, loss - new, new
        if gain < 1e-12:
            break
    return w


def fit_weights(
    x: np.ndarray, right: np.ndarray, *, ridge: float = RIDGE, use: Sequence[str] = INPUTS
) -> np.ndarray:
    """Logistic weights (intercept, then INPUTS) of least penalised log loss of `right` on the
    columns of x (feature_matrix's); inputs not in `use` get 0, and the logit's weight is kept
    within [0, 1] (held at the bound it crosses)."""
    y = np.asarray(right, float)
    fixed = {1 + k: 0.0 for k, name in enumerate(INPUTS) if name not in use}
    w = _newton(x, y, fixed, ridge)
    if "logit_p" in use and not 0.0 <= w[1] <= 1.0:
        w = _newton(x, y, {**fixed, 1: min(1.0, max(0.0, float(w[1])))}, ridge)
    return w


def with_weights(model: Uncertainty, w: np.ndarray) -> Uncertainty:
    return replace(
        model,
        logit_shift=float(w[0]),
        **{FIELD_OF[name]: float(w[1 + k]) for k, name in enumerate(INPUTS)},
    )


def _loss(p: np.ndarray, y: np.ndarray) -> float:
    p = np.clip(p, 1e-6, 1 - 1e-6)
    return float(-np.mean(y * np.log(p) + (1 - y) * np.log(1 - p)))


def confidences(poses: Sequence[Pose], model: Uncertainty) -> list[float]:
    return [level_confidence(c, lv, c.get("spread"), model) for c, lv, _, _ in poses]


def scores(conf: Sequence[float], right: Sequence[bool]) -> dict:
    """decile_table of (confidence, right): with its log loss and AUC."""
    return decile_table(list(zip(conf, right, strict=True)))


def fit(
    poses: Sequence[Pose], *, grid: dict = GRID, use: Sequence[str] = INPUTS
) -> tuple[Uncertainty, float]:
    """The model of least leave-one-session-out log loss over the grid (weights refitted on
    every pose at the chosen point) and that cross-validated loss."""
    y = np.array([ok for *_, ok, _ in poses], float)
    sessions = sorted({s for *_, s in poses})
    groups = np.array([sessions.index(s) for *_, s in poses])
    best = None
    for values in itertools.product(*grid.values()):
        model = replace(CALIBRATION, **dict(zip(grid, values, strict=True)))
        x = feature_matrix(poses, model)
        if len(sessions) >= 2:
            p = np.empty(len(y))
            for g in range(len(sessions)):
                out = groups == g
                w = fit_weights(x[~out], y[~out], use=use)
                p[out] = _sigmoid(x[out] @ w)
            cv = _loss(p, y)
        else:
            w = fit_weights(x, y, use=use)
            cv = _loss(_sigmoid(x @ w), y)
        if best is None or cv < best[0] - 1e-12:
            best = (cv, model, x)
    cv, model, x = best
    return with_weights(model, fit_weights(x, y, use=use)), cv


def describe(name: str, t: dict) -> str:
    auc_s = "n/a" if t["auc"] is None else f"{t['auc']:.3f}"
    return (
        f"{name}: log loss {t['log_loss']:.4f}, Brier {t['brier']:.4f}, AUC {auc_s}, mean "
        f"confidence {t['mean_confidence']:.3f}, accuracy {t['accuracy']:.3f}, most confident "
        f"{100 * t['top_share']:.0f} % {t['top_accuracy']:.3f}\n" + format_table(t)
    )


def plot_reliability(path: Path, curves: dict[str, dict]) -> None:
    """Reliability diagram: per decile with poses, accuracy against mean confidence (marker
    area by count), the diagonal and its +-10 point band; one curve per table."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.0, 5.0))
    ax.fill_between([0, 1], [-0.1, 0.9], [0.1, 1.1], color="0.9", label="within 10 points")
    ax.plot([0, 1], [0, 1], color="0.5", lw=1)
    for name, t in curves.items():
        pts = [d for d in t["deciles"] if d["count"]]
        xs = [d["mean_confidence"] for d in pts]
        ys = [d["accuracy"] for d in pts]
        (line,) = ax.plot(xs, ys, "-", lw=1, label=f"{name} ({t['poses']} poses)")
        ax.scatter(xs, ys, s=[12 * d["count"] for d in pts], color=line.get_color(), alpha=0.6)
        for x, yv, d in zip(xs, ys, pts, strict=True):
            ax.annotate(str(d["count"]), (x, yv), textcoords="offset points", xytext=(4, -10))
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("mean confidence of the decile")
    ax.set_ylabel("accuracy of the level")
    ax.legend(loc="upper left", fontsize=8)
    fig.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(fig)


def _read(paths: Sequence[Path]) -> list[Pose]:
    return [p for r in paths for p in matched_poses(json.loads(r.read_text()), r.stem)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="*", type=Path, help="eval JSON of development seeds")
    ap.add_argument(
        "--check",
        nargs="*",
        type=Path,
        default=[],
        help="eval JSON of other seeds: score the shipped (and the fitted) model only",
    )
    ap.add_argument("--plot", type=Path, help="reliability diagram (PNG)")
    ap.add_argument(
        "--features",
        default=",".join(INPUTS),
        help=f"recalibration inputs to fit, comma-separated (default: {','.join(INPUTS)})",
    )
    args = ap.parse_args(argv)
    use = [f for f in args.features.split(",") if f]
    bad = [f for f in use if f not in INPUTS]
    if bad:
        print(f"bench/calibrate_confidence.py: error: unknown feature {bad[0]!r}", file=sys.stderr)
        return 2
    try:
        dev = _read(args.reports)
        held = _read(args.check)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        print(f"bench/calibrate_confidence.py: error: {exc}", file=sys.stderr)
        return 2
    if not dev and not held:
        print(
            "bench/calibrate_confidence.py: error: no matched poses with measured values",
            file=sys.stderr,
        )
        return 2
    curves: dict[str, dict] = {}
    models = {"shipped": CALIBRATION}
    base = None
    if dev:
        right = [ok for *_, ok, _ in dev]
        base = sum(right) / len(right)
        model, cv = fit(dev, use=use)
        models["fitted"] = model
        print(f"development: {len(dev)} matched poses, {sum(right)} right")
        print(f"fitted  {model}  leave-one-session-out log loss {cv:.4f}")
        for name, m in models.items():
            print(describe(f"development, {name}", scores(confidences(dev, m), right)))
        print(describe(f"development, constant {base:.3f}", scores([base] * len(dev), right)))
        curves["development, fitted"] = scores(confidences(dev, model), right)
    if held:
        right = [ok for *_, ok, _ in held]
        print(f"check set: {len(held)} matched poses, {sum(right)} right")
        for name, m in models.items():
            t = scores(confidences(held, m), right)
            print(describe(f"check set, {name} model", t))
            curves[f"check set, {name}"] = t
        if base is not None:
            t = scores([base] * len(held), right)
            print(describe(f"check set, constant {base:.3f} (development's accuracy)", t))
    if args.plot:
        plot_reliability(args.plot, curves)
        print(f"reliability diagram: {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
