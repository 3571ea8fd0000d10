"""Is the level's confidence calibrated? A table per confidence decile, scored against labels.

A pose's confidence (services.geometry.uncertainty) is the probability that its level is right;
over the labelled poses it was computed for, the poses with confidence in [0.7, 0.8) should be
right about 75 % of the time. Deciles are fixed-width bins of the confidence (0-0.1, ...,
0.9-1.0). Only matched poses count (a missed pose has no confidence, a spurious one no label).
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from typing import Any

from services.geometry.uncertainty import level_confidence

from .scoring import SessionResult, match_poses


def with_confidence(components: dict[str, Any], level: str, spread: Any) -> dict[str, Any]:
    """A pose's components dict (services.geometry.measures.PoseComponents.as_dict) with the
    level's "confidence" and the hold's "spread" (a HoldSpread or None) added, for the eval
    report."""
    sp = None if spread is None else spread.as_dict()
    return {**components, "spread": sp, "confidence": level_confidence(components, level, sp)}


def calibration_pairs(results: Sequence[SessionResult]) -> list[tuple[float, bool]]:
    """(confidence, level right) of every labelled pose matched to a detection with one."""
    out = []
    for r in results:
        if r.labelled is None:
            continue
        for lab, j in zip(r.labelled, match_poses(r.labelled, r.detected), strict=False):
            if j is None:
                continue
            det = r.detected[j]
            conf = (det.components or {}).get("confidence")
            if conf is not None:
                out.append((float(conf), det.level == lab.level))
    return out


def decile_table(
    pairs: Sequence[tuple[float, bool]],
    *,
    min_count: int = 10,
    tolerance: float = 0.10,
    keep: float = 0.8,
) -> dict[str, Any]:
    """Calibration of (confidence in [0, 1], right) pairs.

    Returns "deciles": per bin [k/10, (k+1)/10) (the last one closed) its count, mean
    confidence and accuracy (None when empty); "testable": how many bins hold >= `min_count`
    poses; "calibrated": every such bin's accuracy within `tolerance` of its mean confidence
    (None when no bin is testable); "top_accuracy": the accuracy of the most confident `keep`
    share of the poses (ties kept in input order); "poses", "accuracy", "mean_confidence" over
    all of them, the Brier score, the log loss (natural log, confidences clipped to
    [1e-6, 1 - 1e-6]) and "auc": how often a right pose is more confident than a wrong one
    (ties count half; None without both).
    """
    for c, _ in pairs:
        if not (math.isfinite(c) and 0.0 <= c <= 1.0):
            raise ValueError(f"confidence must be within [0, 1], got {c!r}")
    if not 0.0 < keep <= 1.0:
        raise ValueError(f"keep must be in (0, 1], got {keep!r}")
    bins: list[list[tuple[float, bool]]] = [[] for _ in range(10)]
    for c, ok in pairs:
        bins[min(9, int(c * 10.0))].append((c, bool(ok)))
    deciles = []
    verdicts = []
    for k, b in enumerate(bins):
        n = len(b)
        mean_c = sum(c for c, _ in b) / n if n else None
        acc = sum(ok for _, ok in b) / n if n else None
        deciles.append(
            {
                "lo": k / 10.0,
                "hi": (k + 1) / 10.0,
                "count": n,
                "mean_confidence": mean_c,
                "accuracy": acc,
            }
        )
        if n >= min_count:
            verdicts.append(abs(acc - mean_c) <= tolerance + 1e-12)
    n = len(pairs)
    ranked = sorted(pairs, key=lambda p: -p[0])
    top = ranked[: max(1, math.ceil(keep * n))] if n else []
    return {
        "poses": n,
        "accuracy": sum(ok for _, ok in pairs) / n if n else None,
        "mean_confidence": sum(c for c, _ in pairs) / n if n else None,
        "brier": sum((c - float(ok)) ** 2 for c, ok in pairs) / n if n else None,
        "log_loss": _log_loss(pairs),
        "auc": _auc(pairs),
        "deciles": deciles,
        "min_count": min_count,
        "tolerance": tolerance,
        "testable": len(verdicts),
        "calibrated": all(verdicts) if verdicts else None,
        "top_share": keep,
        "top_count": len(top),
        "top_accuracy": sum(ok for _, ok in top) / len(top) if top else None,
    }


def _log_loss(pairs: Sequence[tuple[float, bool]]) -> float | None:
    if not pairs:
        return None
    clip = [(min(1.0 - 1e-6, max(1e-6, c)), ok) for c, ok in pairs]
    return -sum(math.log(c if ok else 1.0 - c) for c, ok in clip) / len(clip)


def _auc(pairs: Sequence[tuple[float, bool]]) -> float | None:
    right = sorted(c for c, ok in pairs if ok)
    wrong = sorted(c for c, ok in pairs if not ok)
    if not right or not wrong:
        return None
    won = sum(
        bisect.bisect_left(wrong, c)
        + 0.5 * (bisect.bisect_right(wrong, c) - bisect.bisect_left(wrong, c))
        for c in right
    )
    return won / (len(right) * len(wrong))


def format_table(table: Mapping[str, Any]) -> str:
    """The decile table as text lines (for the eval's console report)."""
    lines = [
        f"confidence calibration over {table['poses']} matched poses "
        f"(deciles with >= {table['min_count']} poses within "
        f"{100 * table['tolerance']:.0f} points: {table['calibrated']}, "
        f"{table['testable']} testable)"
    ]
    for d in table["deciles"]:
        if d["count"]:
            lines.append(
                f"  {d['lo']:.1f}-{d['hi']:.1f}: {d['count']:3d} poses, mean confidence "
                f"{d['mean_confidence']:.2f}, accuracy {d['accuracy']:.2f}"
            )
    if table["top_accuracy"] is not None:
        lines.append(
            f"  most confident {100 * table['top_share']:.0f} % ({table['top_count']} "
            f"poses): accuracy {table['top_accuracy']:.2f}, all: {table['accuracy']:.2f}"
        )
    if table.get("log_loss") is not None:
        auc = table.get("auc")
        lines.append(
            f"  log loss {table['log_loss']:.3f}, Brier {table['brier']:.3f}, AUC "
            + ("n/a" if auc is None else f"{auc:.2f}")
        )
    return "\n".join(lines)
