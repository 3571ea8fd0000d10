"""Scoring detected static poses against coder labels (paper IV.C-D, Table V).

Matching: a detected pose matches a labelled one when their frame intervals (inclusive) overlap
in at least half of the labelled interval's frames. Assignment is one-to-one: all candidate
pairs are taken greedily by greatest overlap (ties: earlier label, then earlier detection).
Agreement is over LABELLED poses: a label without a detection ("missed") counts as a
disagreement, as the category "missed" in Cohen's kappa and as the extra confusion column.
Detected poses left unassigned are "spurious" (a second detection of an already matched label
included). Sessions without labels contribute their detections only.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from schemas.vocab import LEVELS
from services.nisa.eval_components import (
    component_agreement,
    component_errors,
    component_rows,
)

MISSED = "missed"

#: Published Table V (coder agreement over 223 poses) and the kappas of IV.D.
PAPER_TABLE_V: Mapping[str, Mapping[str, float]] = {
    "multimodal": {"level_agreement": 0.88, "finer_agreement": 0.86, "kappa_level": 0.78},
    "skeleton": {"level_agreement": 0.63, "finer_agreement": 0.57, "kappa_level": 0.31},
}


@dataclass(frozen=True)
class ScoredPose:
    """One static pose: frames inclusive; level "I".."IV"; finer 1..12. components: the Table I
    classes (schemas.rules.COMPONENTS) and, for a measured pose, the measured values
    (services.geometry.measures.PoseComponents.as_dict), or None."""

    start_frame: int
    end_frame: int
    level: str
    finer: int
    components: Mapping[str, Any] | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if self.end_frame < self.start_frame:
            raise ValueError(f"end_frame {self.end_frame} is before start_frame {self.start_frame}")
        if self.level not in LEVELS:
            raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {self.level!r}")


def overlap_frames(a: ScoredPose, b: ScoredPose) -> int:
    """Number of frames two inclusive intervals share."""
    return max(0, min(a.end_frame, b.end_frame) - max(a.start_frame, b.start_frame) + 1)


def match_poses(
    labelled: Sequence[ScoredPose], detected: Sequence[ScoredPose], *, min_cover: float = 0.5
) -> list[int | None]:
    """For each label, the index of its assigned detection, or None (missed)."""
    pairs = []
    for i, lab in enumerate(labelled):
        need = min_cover * (lab.end_frame - lab.start_frame + 1)
        for j, det in enumerate(detected):
            ov = overlap_frames(lab, det)
            if ov > 0 and ov >= need:
                pairs.append((-ov, i, j))
    assigned: list[int | None] = [None] * len(labelled)
    used: set[int] = set()
    for _, i, j in sorted(pairs):
        if assigned[i] is None and j not in used:
            assigned[i] = j
            used.add(j)
    return assigned


def cohen_kappa(a: Sequence[Any], b: Sequence[Any]) -> float:
    """Cohen's kappa of two raters' labels (any hashable categories); NaN when undefined."""
    if len(a) != len(b):
        raise ValueError("a and b must have the same length")
    if not a:
        return math.nan
    cats = sorted({*map(str, a), *map(str, b)})
    index = {c: k for k, c in enumerate(cats)}
    m = np.zeros((len(cats), len(cats)))
    for x, y in zip(a, b, strict=False):
        m[index[str(x)], index[str(y)]] += 1
    n = m.sum()
    p_o = np.trace(m) / n
    p_e = float(m.sum(axis=1) @ m.sum(axis=0)) / (n * n)
    if p_e >= 1.0:
        return math.nan
    return float((p_o - p_e) / (1.0 - p_e))


@dataclass
class SessionResult:
    """One evaluated session: `labelled` is None for sessions without poses.csv."""

    name: str
    frames: int
    detected: list[ScoredPose]
    labelled: list[ScoredPose] | None = None
    times_s: list[float] | None = None  # frame index -> timestamp, for plots
    #: Per labelled pose, the generator's true measured values over its frames (medians of
    #: truth/frames.csv, eval_components.TRUTH_VALUES), or None; None without truth.
    truth_values: list[dict[str, float] | None] | None = None


def _nan_to_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


@dataclass
class Report:
    """Table V-like scores of one method over one or more sessions (fractions in 0..1)."""

    method: str
    sessions: int
    frames: int
    labelled: int
    detected: int
    matched: int
    spurious: int
    recall: float | None
    level_agreement: float | None
    finer_agreement: float | None
    kappa_level: float | None
    kappa_finer: float | None
    confusion_level: list[list[int]]  # rows coder I..IV, columns detected I..IV + missed
    per_stage_ms: dict[str, float]
    ms_per_frame: float | None
    variant: str = ""
    session_names: list[str] = field(default_factory=list)
    per_session: list[dict[str, Any]] = field(default_factory=list)
    #: "detect" (detect-then-match, the default) or "labels" (at the coder's hold timing).
    holds: str = "detect"
    #: the multimodal method's segmentation: "learned" or "paper" (the pipeline's part segmenter)
    #: or "oracle"; None for the skeleton baseline.
    segmentation: str | None = None
    #: Component -> agreement with the coder over labelled poses (a missed pose disagrees).
    component_agreement: dict[str, float] | None = None
    #: Measured value -> {"median", "p95_abs", "n"} of its signed error against the truth.
    component_errors: dict[str, dict[str, float | int]] | None = None
    #: Part -> pooled pixel IoU of the segmentation against truth/labels, and "mean"; None
    #: (left out of the JSON) when no session has labels.
    part_iou: dict[str, float] | None = None
    #: Protocol ("detect", "labels") -> its scores, when both were computed.
    protocols: dict[str, dict[str, Any]] | None = None
    #: The level's confidence per decile against the labels (eval_calibration.decile_table);
    #: None (left out of the JSON) for a method without confidences.
    calibration: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("part_iou", "calibration"):
            if d[k] is None:
                del d[k]
        return d

    def summary(self) -> dict[str, Any]:
        """The protocol-dependent scores (for `protocols`)."""
        keys = (
            "labelled",
            "detected",
            "matched",
            "spurious",
            "recall",
            "level_agreement",
            "finer_agreement",
            "kappa_level",
            "kappa_finer",
            "confusion_level",
            "component_agreement",
            "component_errors",
            "per_session",
        )
        return {k: getattr(self, k) for k in keys}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def table_v(self) -> str:
        """Text rendering beside the paper's published figures."""

        def pct(x: float | None) -> str:
            return "   -  " if x is None else f"{100 * x:5.1f}%"

        def kap(x: float | None) -> str:
            return "  -  " if x is None else f"{x:5.2f}"

        seg = {
            "oracle": "oracle segmentation",
            "learned": "learned parts",
            "paper": "paper's skin-region parts",
        }.get(self.segmentation or "", "")
        tags = [
            t
            for t in (self.variant, seg, "coder's hold timing" if self.holds == "labels" else "")
            if t
        ]
        name = f"{self.method}{' (' + ', '.join(tags) + ')' if tags else ''}: this run"
        rows = [
            "Table V: agreement with the coder over labelled static poses",
            f"{'technique':<44}{'level':>8}{'finer':>8}{'kappa':>8}",
            f"{name:<44}{pct(self.level_agreement):>8}{pct(self.finer_agreement):>8}"
            f"{kap(self.kappa_level):>8}",
        ]
        for method, title in (
            ("multimodal", "multimodal ellipsoid model"),
            ("skeleton", "Kinect SDK skeleton"),
        ):
            p = PAPER_TABLE_V[method]
            rows.append(
                f"{'paper (223 poses): ' + title:<44}{pct(p['level_agreement']):>8}"
                f"{pct(p['finer_agreement']):>8}{kap(p['kappa_level']):>8}"
            )
        recall = "-" if self.recall is None else f"{100 * self.recall:.1f}%"
        rows.append(
            f"sessions {self.sessions}, frames {self.frames}, labelled {self.labelled}, detected "
            f"{self.detected}, matched {self.matched} (recall {recall}), spurious {self.spurious}, "
            f"kappa finer {kap(self.kappa_finer).strip()}"
        )
        rows += component_rows(self.component_agreement, self.component_errors)
        if self.part_iou:
            rows.append(
                "part IoU (pooled pixels): "
                + ", ".join(f"{k} {v:.2f}" for k, v in self.part_iou.items())
            )
        if self.per_stage_ms:
            stages = ", ".join(f"{k} {v:.2f}" for k, v in self.per_stage_ms.items())
            per_frame = "-" if self.ms_per_frame is None else f"{self.ms_per_frame:.2f}"
            rows.append(f"median ms per stage: {stages}; ms per frame {per_frame}")
        return "\n".join(rows)


def build_report(
    method: str,
    results: Sequence[SessionResult],
    *,
    stage_ms: Mapping[str, Sequence[float]] | None = None,
    total_ms: float | None = None,
    variant: str = "",
    holds: str = "detect",
    segmentation: str | None = None,
) -> Report:
    """Score sessions and aggregate.

    stage_ms : stage -> every measured duration of that stage (ms); the report keeps medians.
    total_ms : all processing time (ms), for ms_per_frame.
    """
    coder_lv: list[str] = []
    got_lv: list[str] = []
    coder_fi: list[int] = []
    got_fi: list[str] = []
    confusion = np.zeros((len(LEVELS), len(LEVELS) + 1), dtype=int)
    pairs: list[tuple[ScoredPose, ScoredPose | None, dict[str, float] | None]] = []
    matched = spurious = n_labelled = n_detected = frames = 0
    per_session = []
    for r in results:
        frames += r.frames
        n_detected += len(r.detected)
        entry: dict[str, Any] = {
            "name": r.name,
            "frames": r.frames,
            "detected": [asdict(d) for d in r.detected],
        }
        if r.labelled is None:
            entry["labelled"] = None
            per_session.append(entry)
            continue
        assigned = match_poses(r.labelled, r.detected)
        n_labelled += len(r.labelled)
        used = {j for j in assigned if j is not None}
        matched += len(used)
        spurious += len(r.detected) - len(used)
        truths = r.truth_values or [None] * len(r.labelled)
        for lab, j, tv in zip(r.labelled, assigned, truths, strict=False):
            det = None if j is None else r.detected[j]
            pairs.append((lab, det, tv))
            coder_lv.append(lab.level)
            coder_fi.append(lab.finer)
            got_lv.append(MISSED if det is None else det.level)
            got_fi.append(MISSED if det is None else str(det.finer))
            col = len(LEVELS) if det is None else LEVELS.index(det.level)
            confusion[LEVELS.index(lab.level), col] += 1
        entry["labelled"] = [asdict(lab) for lab in r.labelled]
        entry["assigned"] = assigned
        # the generator's values per labelled pose (synthetic sessions, read after inference):
        # what each reading is compared with in component_errors, pose by pose
        entry["truth"] = list(truths) if r.truth_values else None
        per_session.append(entry)
    n = len(coder_lv)
    level_hits = sum(c == g for c, g in zip(coder_lv, got_lv, strict=False))
    finer_hits = sum(str(c) == g for c, g in zip(coder_fi, got_fi, strict=False))
    medians = {k: float(np.median(v)) for k, v in (stage_ms or {}).items() if len(v)}
    return Report(
        method=method,
        sessions=len(results),
        frames=frames,
        labelled=n_labelled,
        detected=n_detected,
        matched=matched,
        spurious=spurious,
        recall=matched / n if n else None,
        level_agreement=level_hits / n if n else None,
        finer_agreement=finer_hits / n if n else None,
        kappa_level=_nan_to_none(cohen_kappa(coder_lv, got_lv)) if n else None,
        kappa_finer=_nan_to_none(cohen_kappa(coder_fi, got_fi)) if n else None,
        confusion_level=confusion.tolist(),
        per_stage_ms=medians,
        ms_per_frame=(total_ms / frames) if (total_ms is not None and frames) else None,
        variant=variant,
        session_names=[r.name for r in results],
        per_session=per_session,
        holds=holds,
        segmentation=segmentation,
        component_agreement=component_agreement(pairs) if n else None,
        component_errors=component_errors(pairs) if n else None,
    )
