"""Fit the level confidence's error model (services.nisa.confidence.Uncertainty) on eval reports.

    python bench/calibrate_confidence.py DEV.json [DEV2.json ...] [--check HELDOUT.json ...]

Each JSON is `accessibot eval ... --json` of the multimodal method on labelled sessions: every
detected pose carries its measured values and the hold's spread. Over the labelled poses matched
to a detection, the grid point (trunk floor, lean floor, arms floor, spread scale) of least log
loss of "level right" is printed with its decile table, beside the shipped CALIBRATION; then,
for that error model, the Platt scale and shift of the level's logit of least log loss. Fit on
development seeds only; `--check` scores the shipped and the fitted constants on reports of
another development set (no fitting on them).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from services.nisa.confidence import CALIBRATION, Uncertainty, level_confidence  # noqa: E402
from services.nisa.eval_calibration import decile_table, format_table  # noqa: E402

#: The arms pick only the finer point, never the level: its floor does not move the level's
#: confidence and is not fitted here (kept at the shipped value).
GRID = {
    "trunk_floor_deg": (0.5, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0),
    "lean_floor_deg": (0.5, 1.0, 2.0, 3.0, 4.0, 6.0),
    "arms_floor_m": (CALIBRATION.arms_floor_m,),
    "spread_scale": (0.0, 0.5, 1.0, 1.5, 2.0, 3.0, 4.0),
}
#: The Platt step may soften the error model's probabilities, never sharpen them: on a few
#: dozen poses a scale above 1 fits the development set's luck (on 9 poses it chose 2.0 and
#: doubled the log loss on another development set).
PLATT = {
    "logit_scale": tuple(k / 20 for k in range(0, 21)),
    "logit_shift": tuple(k / 10 for k in range(-20, 21)),
}


def matched_poses(report: dict) -> list[tuple[dict, str, bool]]:
    """(detected components with values and spread, detected level, right) per matched label."""
    out = []
    for s in report["per_session"]:
        if not s.get("labelled"):
            continue
        for lab, j in zip(s["labelled"], s["assigned"], strict=False):
            if j is None:
                continue
            det = s["detected"][j]
            if det.get("components") and "lower_trunk_angle_deg" in det["components"]:
                out.append((det["components"], det["level"], det["level"] == lab["level"]))
    return out


def log_loss(poses, model: Uncertainty) -> float:
    total = 0.0
    for comp, level, right in poses:
        c = min(1 - 1e-6, max(1e-6, level_confidence(comp, level, comp.get("spread"), model)))
        total -= math.log(c if right else 1.0 - c)
    return total / max(1, len(poses))


def table(poses, model: Uncertainty) -> dict:
    return decile_table(
        [(level_confidence(c, lv, c.get("spread"), model), ok) for c, lv, ok in poses]
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+", type=Path, help="eval JSON of development seeds")
    ap.add_argument(
        "--check",
        nargs="*",
        type=Path,
        default=[],
        help="eval JSON of held-out seeds: score the shipped constants only",
    )
    args = ap.parse_args(argv)
    try:
        dev = [p for r in args.reports for p in matched_poses(json.loads(r.read_text()))]
        held = [p for r in args.check for p in matched_poses(json.loads(r.read_text()))]
    except (OSError, ValueError, KeyError) as exc:
        print(f"bench/calibrate_confidence.py: error: {exc}", file=sys.stderr)
        return 2
    if not dev:
        print(
            "bench/calibrate_confidence.py: error: no matched poses with measured values",
            file=sys.stderr,
        )
        return 2
    best = None
    for values in itertools.product(*GRID.values()):
        model = Uncertainty(**dict(zip(GRID, values, strict=False)))
        loss = log_loss(dev, model)
        if best is None or loss < best[0]:
            best = (loss, model)
    loss, model = best
    # Then the Platt recalibration of the level's probability, on the same poses.
    for a, b in itertools.product(PLATT["logit_scale"], PLATT["logit_shift"]):
        m = replace(model, logit_scale=a, logit_shift=b)
        loss_m = log_loss(dev, m)
        if loss_m < best[0]:
            best = (loss_m, m)
    loss, model = best
    right = sum(ok for *_, ok in dev)
    base = right / len(dev)
    const = -(base * math.log(base) + (1 - base) * math.log(1 - base)) if 0 < base < 1 else 0.0
    print(
        f"development: {len(dev)} matched poses, {right} right (a constant {base:.2f}: log "
        f"loss {const:.4f})"
    )
    print(f"fitted  {model}  log loss {loss:.4f}")
    print(format_table(table(dev, model)))
    print(f"shipped {CALIBRATION}  log loss {log_loss(dev, CALIBRATION):.4f}")
    print(format_table(table(dev, CALIBRATION)))
    if held:
        for name, m in (("shipped", CALIBRATION), ("fitted", model)):
            print(
                f"check set: {len(held)} matched poses, {name} constants, log loss "
                f"{log_loss(held, m):.4f}"
            )
            print(format_table(table(held, m)))
            print(json.dumps(table(held, m)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
