"""Per-component scores of an evaluation: agreement of each Table I component with the coder,
and the signed error of each measured value against the synthetic generator's truth.

Pairs are (label, detection or None, truth values or None) per labelled pose, where label and
detection carry `.components` (classes, and for detections the measured values of
services.geometry.measures.PoseComponents). Errors are measured - truth: for the trunks the
absolute angles (degrees; the classes read |angle|, so + means the trunk read as turned further
from the camera than it is); the lean tilts signed (degrees; + toward the camera, + to the
person's own left); the arms offset in metres (+ means the forearms read farther than they
are). Truth values are the medians over the labelled pose's frames of truth/frames.csv
(world/truth.py's measure of the rendered body). Names: schemas.rules.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from schemas.rules import COMPONENTS, MEASURES

#: The measured values compared with truth/frames.csv's: every Table I measure.
TRUTH_VALUES: tuple[str, ...] = MEASURES
_ABSOLUTE = ("lower_trunk_angle_deg", "upper_trunk_angle_deg")

Pair = tuple[Any, Any, Mapping[str, float] | None]


def truth_medians(
    rows: Mapping[int, Mapping[str, Any]] | None, start: int, end: int
) -> dict[str, float] | None:
    """Median true values over frames start..end (inclusive) of truth/frames.csv rows (frame
    index -> row), or None when none of those frames has a row."""
    if not rows:
        return None
    got = [rows[f] for f in range(start, end + 1) if f in rows]
    if not got:
        return None
    return {k: float(np.median([float(r[k]) for r in got])) for k in TRUTH_VALUES}


def component_agreement(pairs: Sequence[Pair]) -> dict[str, float] | None:
    """Component -> fraction of labelled poses whose detection has the coder's class (a missed
    pose disagrees); None when no label has components."""
    labelled = [(lab, det) for lab, det, _ in pairs if lab.components]
    if not labelled:
        return None
    out = {}
    for c in COMPONENTS:
        hits = sum(
            det is not None
            and bool(det.components)
            and det.components.get(c) == lab.components.get(c)
            for lab, det in labelled
        )
        out[c] = hits / len(labelled)
    return out


def signed_error(key: str, measured: float, truth: float) -> float:
    """measured - truth of one value (absolute angles for the trunks, see the module doc)."""
    if key in _ABSOLUTE:
        return abs(float(measured)) - abs(float(truth))
    return float(measured) - float(truth)


def component_errors(pairs: Sequence[Pair]) -> dict[str, dict[str, float | int]] | None:
    """Value -> {"median": signed error, "p95_abs": 95th percentile of |error|, "n": poses}
    over the detected labelled poses with truth; None when there are none."""
    errs: dict[str, list[float]] = {k: [] for k in TRUTH_VALUES}
    for _, det, truth in pairs:
        if det is None or not det.components or truth is None:
            continue
        for k in TRUTH_VALUES:
            if k in det.components and k in truth:
                errs[k].append(signed_error(k, det.components[k], truth[k]))
    out = {
        k: {
            "median": float(np.median(v)),
            "p95_abs": float(np.percentile(np.abs(v), 95)),
            "n": len(v),
        }
        for k, v in errs.items()
        if v
    }
    return out or None


def component_rows(
    agreement: Mapping[str, float] | None, errors: Mapping[str, Mapping[str, float]] | None
) -> list[str]:
    """Text lines of the two tables (empty when there is nothing to show)."""
    rows = []
    if agreement:
        rows.append(
            "components agreeing with the coder: "
            + ", ".join(
                f"{c.replace('_', ' ')} {100 * agreement[c]:.1f}%"
                for c in COMPONENTS
                if c in agreement
            )
        )
    if errors:

        def unit(k: str) -> str:
            return "m" if k.endswith("_m") else "deg"

        rows.append(
            "measured - truth, median / p95 of |error|: "
            + ", ".join(
                f"{k.rsplit('_', 1)[0].replace('_', ' ')} {e['median']:+.3g} / {e['p95_abs']:.3g} "
                f"{unit(k)}"
                for k, e in errors.items()
            )
        )
    return rows
