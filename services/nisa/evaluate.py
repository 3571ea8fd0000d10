"""`accessibot eval`: run the pose pipeline offline over session folders and score it.

    accessibot eval SESSION... [--method multimodal|skeleton] [--noise none|kinect]
                    [--segmentation pipeline|truth] [--segmenter learned|paper]
                    [--holds detect|labels] [--seed N] [--json FILE] [--plots DIR]

multimodal: eval_multimodal (perception's PerceptionPipeline on every frame, then the ellipsoid
components and the NISA scale), its part segmentation the shipped learned one or, with
`--segmenter paper`, the paper's skin-region method; `--segmentation truth` runs it on the oracle
segmentation (the
session's truth/labels, nothing else of truth/; reported as "oracle"). skeleton: joints.csv ->
skeleton_stream.SkeletonLevelTracker (the nisa service's code: perception's StillnessDetector
over the 20 joints, hold >= 4 s of the stream's clock, then skeleton.skeleton_components at the
held frames' median joints -> schemas.rules.level_of); `--noise kinect` degrades the joints first
(joint_noise), without it the synthetic joints are exact and the score is the "oracle skeleton"
ceiling.

Scores against poses.csv (scoring.py); sessions without it give detections only. Both hold
protocols are scored in one pass: detect-then-match (default) and the coder's hold timing
(`--holds labels` makes it the headline; JSON "protocols" has both). Per-component agreement,
signed errors against truth/frames.csv (after inference) and the segmentation's part IoU against
truth/labels come beside the Table V figures. Prints the Table V-like text to stdout; errors are
one line on stderr with exit code 2.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from schemas.rules import level_of
from schemas.vocab import KINECT_JOINTS
from services.nisa.eval_calibration import calibration_pairs, decile_table
from services.nisa.eval_calibration import format_table as format_calibration
from services.nisa.eval_components import truth_medians
from services.nisa.eval_multimodal import (
    _progress,
    run_multimodal,
    run_multimodal_protocols,
)
from services.nisa.eval_parts import PartIoU
from services.nisa.joint_noise import add_kinect_noise
from services.nisa.scoring import Report, ScoredPose, SessionResult, build_report
from services.nisa.session_io import (
    EvalError,
    Session,
    load_session,
    read_joints,
    read_truth,
    session_gravity,
)
from services.nisa.skeleton import skeleton_components
from services.nisa.skeleton_stream import SkeletonLevelTracker

__all__ = ["evaluate", "main", "run_multimodal", "run_skeleton", "session_gravity"]

log = logging.getLogger(__name__)

StageTimes = dict[str, list[float]]


# --- skeleton baseline ------------------------------------------------------------------------


def run_skeleton(
    session: Session,
    *,
    noise: str = "none",
    seed: int | np.random.Generator = 0,
    hold_s: float = 4.0,
    tolerance_m: float = 0.05,
    stage_ms: StageTimes | None = None,
) -> tuple[SessionResult, SessionResult | None]:
    """Skeleton-baseline results of one session: (detect-then-match with the nisa service's
    SkeletonLevelTracker, the coder's timing or None without poses.csv). At the coder's timing
    a pose is classified at the median joints of its labelled frames."""
    stage_ms = stage_ms if stage_ms is not None else defaultdict(list)
    t0 = time.perf_counter()
    frames, times, stream = read_joints(session)
    if len(frames):
        stage_ms["decode"] += [(time.perf_counter() - t0) * 1e3 / len(frames)] * len(frames)
    if noise == "kinect":
        stream = add_kinect_noise(stream, seed=seed)
    elif noise != "none":
        raise EvalError(f"--noise must be none or kinect, got {noise!r}")
    tracker = SkeletonLevelTracker(
        hold_s=hold_s, tolerance_m=tolerance_m, gravity=session_gravity(session)
    )
    finals = []
    for k in _progress(range(len(frames)), total=len(frames), desc=f"{session.name} skeleton"):
        n_before = len(tracker.classify_ms)
        t = time.perf_counter()
        joints = stream[k] if np.all(np.isfinite(stream[k])) else None
        out = tracker.update(int(frames[k]), float(times[k]), joints)
        spent = (time.perf_counter() - t) * 1e3 - sum(tracker.classify_ms[n_before:])
        stage_ms["static_pose"].append(spent)
        finals += [r for r in out if r.end_frame is not None]
    finals += tracker.finish()
    stage_ms["nisa"] += tracker.classify_ms
    detected = [
        ScoredPose(r.start_frame, int(r.end_frame), r.level, r.finer, r.components.as_dict())
        for r in finals
    ]
    result = SessionResult(
        session.name, session.frame_count, detected, session.poses, session.times_s
    )
    if session.poses is None:
        return result, None
    gravity = session_gravity(session)
    at_labels = []
    for lab in session.poses:
        sel = (frames >= lab.start_frame) & (frames <= lab.end_frame)
        held = stream[sel]
        held = held[np.all(np.isfinite(held), axis=(1, 2))]
        if not len(held):
            continue
        comp = skeleton_components(
            dict(zip(KINECT_JOINTS, np.median(held, axis=0), strict=False)), gravity=gravity
        )
        level, finer = level_of(*comp.classes())
        at_labels.append(ScoredPose(lab.start_frame, lab.end_frame, level, finer, comp.as_dict()))
    return result, SessionResult(
        session.name, session.frame_count, at_labels, session.poses, session.times_s
    )


# --- CLI --------------------------------------------------------------------------------------


def evaluate(
    sessions: Sequence[str | Path],
    *,
    method: str = "multimodal",
    noise: str = "none",
    seed: int = 0,
    segmentation: str = "pipeline",
    holds: str = "detect",
    segmenter: str = "learned",
) -> tuple[Report, list[SessionResult]]:
    """Run one method over session folders and score it at both hold protocols; the report's
    headline figures are those of `holds` ("detect" or "labels"). segmenter: the pipeline's
    part segmenter ("learned", the default, or "paper") where segmentation is "pipeline"."""
    if method not in ("multimodal", "skeleton"):
        raise EvalError(f"--method must be multimodal or skeleton, got {method!r}")
    if noise != "none" and method != "skeleton":
        raise EvalError("--noise applies to --method skeleton only")
    if segmentation not in ("pipeline", "truth"):
        raise EvalError(f"--segmentation must be pipeline or truth, got {segmentation!r}")
    if segmentation != "pipeline" and method != "multimodal":
        raise EvalError("--segmentation applies to --method multimodal only")
    if segmenter not in ("learned", "paper"):
        raise EvalError(f"--segmenter must be learned or paper, got {segmenter!r}")
    if holds not in ("detect", "labels"):
        raise EvalError(f"--holds must be detect or labels, got {holds!r}")
    loaded = [load_session(p) for p in sessions]  # fail on a bad folder before any long run
    if holds == "labels" and all(s.poses is None for s in loaded):
        raise EvalError("--holds labels needs sessions with poses.csv")
    if segmentation == "truth":
        for s in loaded:
            if not (s.root / "truth" / "labels").is_dir():
                raise EvalError(
                    f"session {s.root}: --segmentation truth needs truth/labels "
                    "(synthetic sessions only)"
                )
    stage_ms: StageTimes = defaultdict(list)
    iou = PartIoU()
    detect, coder = [], []
    for k, s in enumerate(loaded):
        if method == "skeleton":
            d, c = run_skeleton(
                s, noise=noise, seed=np.random.default_rng([seed, k]), stage_ms=stage_ms
            )
        else:
            d, c = run_multimodal_protocols(
                s, segmentation=segmentation, stage_ms=stage_ms, iou=iou, segmenter=segmenter
            )
        if s.poses is not None:  # scoring only, after the method has run
            rows = read_truth(s)
            d.truth_values = [truth_medians(rows, p.start_frame, p.end_frame) for p in s.poses]
            c.truth_values = d.truth_values
        detect.append(d)
        coder.append(
            c if c is not None else SessionResult(s.name, s.frame_count, [], None, s.times_s)
        )
    total = float(sum(sum(v) for v in stage_ms.values()))
    variant = (
        ("kinect noise" if noise == "kinect" else "oracle joints") if method == "skeleton" else ""
    )
    seg = None if method == "skeleton" else ("oracle" if segmentation == "truth" else segmenter)
    reports = {
        name: build_report(
            method,
            results,
            stage_ms=stage_ms,
            total_ms=total,
            variant=variant,
            holds=name,
            segmentation=seg,
        )
        for name, results in (("detect", detect), ("labels", coder))
    }
    report = reports[holds]
    if report.labelled:
        report.protocols = {name: r.summary() for name, r in reports.items()}
    report.part_iou = iou.result()
    pairs = calibration_pairs(coder if holds == "labels" else detect)
    report.calibration = decile_table(pairs) if pairs else None
    return report, (coder if holds == "labels" else detect)


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="accessibot eval", description="Score static-pose accessibility on sessions.")
    p.add_argument("sessions", nargs="+", metavar="SESSION", help="session folder(s)")
    p.add_argument("--method", choices=("multimodal", "skeleton"), default="multimodal")
    p.add_argument("--noise", choices=("none", "kinect"), default="none",
                   help="skeleton only: Kinect v1 tracker error model on the joints")  # fmt: skip
    p.add_argument("--segmentation", choices=("pipeline", "truth"), default="pipeline",
                   help="multimodal only: the pipeline's segmentation, or the oracle made from "
                        "truth/labels (synthetic sessions)")  # fmt: skip
    p.add_argument(
        "--segmenter",
        choices=("learned", "paper"),
        default="learned",
        help="multimodal, pipeline segmentation: the shipped learned part segmenter, "
        "or the paper's skin-region method (default: %(default)s)",
    )
    p.add_argument(
        "--holds",
        choices=("detect", "labels"),
        default="detect",
        help="headline protocol: detect-then-match, or the coder's hold timing",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the noise model")
    p.add_argument("--json", type=Path, metavar="FILE", help="write the report as JSON")
    p.add_argument("--plots", type=Path, metavar="DIR", help="write PNG figures here")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help (0) or a bad argument (2, message already printed)
        return int(exc.code or 0)
    # flags that would fail only after a long run fail first
    problem = None
    if args.seed < 0:
        problem = f"--seed must be >= 0, got {args.seed}"
    elif args.json is not None and args.json.is_dir():
        problem = f"--json {args.json}: is a folder"
    elif args.plots is not None and args.plots.exists() and not args.plots.is_dir():
        problem = f"--plots {args.plots}: exists and is not a folder"
    if problem:
        print(f"accessibot eval: error: {problem}", file=sys.stderr)
        return 2
    try:
        report, results = evaluate(
            args.sessions,
            method=args.method,
            noise=args.noise,
            seed=args.seed,
            segmentation=args.segmentation,
            holds=args.holds,
            segmenter=args.segmenter,
        )
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(report.to_json() + "\n")
        if args.plots:
            _write_plots(args.plots, report, results)
    except (EvalError, ValueError, OSError) as exc:
        print(f"accessibot eval: error: {exc}", file=sys.stderr)
        return 2
    print(report.table_v())
    if report.calibration is not None:
        print(format_calibration(report.calibration))
    return 0


def _write_plots(folder: Path, report: Report, results: Sequence[SessionResult]) -> None:
    from services.nisa.plots import plot_confusion, plot_levels

    folder.mkdir(parents=True, exist_ok=True)
    tag = (
        report.method
        + ("-noise" if "noise" in report.variant else "")
        + ("-oracle" if report.segmentation == "oracle" else "")
        + ("-paper" if report.segmentation == "paper" else "")
        + ("-coder-holds" if report.holds == "labels" else "")
    )
    if report.labelled:
        plot_confusion(
            folder / f"confusion_{tag}.png", report.confusion_level, title=f"{tag}: level confusion"
        )
    for r in results:
        times = r.times_s or [float(i) for i in range(r.frames)]
        plot_levels(folder / f"levels_{r.name}_{tag}.png", times_s=times, detected=r.detected,
                    labelled=r.labelled, title=f"{r.name} ({tag})")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
