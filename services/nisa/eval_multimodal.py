"""The multimodal method over one session folder, offline: perception's PerceptionPipeline on
every frame (the same code the perception service runs, without the bus), then
services.geometry.measures.pose_components + schemas.rules.level_of (stage "nisa") on every
static-pose model it declares or updates; a pose's level is the one of its last model.

Two hold protocols come out of the one pass: detect-then-match (the pipeline's own static poses,
scored by overlap) and the coder's timing (the paper's protocol: the same hold model,
hold_model.fit_hold over up to `refit_frames` of the frames kept at the pipeline's keep rate,
run over each labelled pose's frames, poses.csv start to end; nothing else of the label is
read). The segmentation is the pipeline's own ("pipeline") or the oracle ("truth":
perception.truth_segmenter over the frame's truth/labels image, and no other truth).
"""

from __future__ import annotations

import logging
import time
from collections import defaultdict
from typing import Any

import numpy as np

from schemas.rules import level_of
from services.geometry.measures import pose_components, unit_down
from services.nisa.eval_calibration import with_confidence
from services.nisa.eval_parts import PartIoU, full_image_labels
from services.nisa.scoring import ScoredPose, SessionResult
from services.nisa.session_io import (
    EvalError,
    Session,
    read_background,
    session_gravity,
)

log = logging.getLogger(__name__)

StageTimes = dict[str, list[float]]
SEGMENTATIONS = ("pipeline", "truth")


class CurrentLabels:
    """The oracle's only view of the truth: the label image of the frame being processed, put
    here by the loop from truth/labels (frame index -> (H, W) uint8, None for any other)."""

    def __init__(self) -> None:
        self.index: int | None = None
        self.labels: np.ndarray | None = None

    def set(self, index: int, labels: np.ndarray | None) -> None:
        self.index, self.labels = int(index), labels

    def __call__(self, frame_index: int) -> np.ndarray | None:
        return self.labels if frame_index == self.index else None


def _progress(iterable: Any, *, total: int, desc: str) -> Any:
    import sys

    from tqdm import tqdm

    return tqdm(
        iterable, total=total, desc=desc, file=sys.stderr, unit="frame", disable=None, leave=False
    )


def _pipeline(
    session: Session,
    segmentation: str,
    labels: CurrentLabels,
    segmenter: str,
    *,
    background: bool = True,
):
    """The session's pipeline; without background frames, one that finds the persons above the
    floor (the session format makes background/ optional)."""
    try:
        from services.perception.pipeline import PerceptionPipeline
    except ImportError as exc:
        raise EvalError(f"--method multimodal needs services.perception.pipeline ({exc})") from exc
    if segmentation not in SEGMENTATIONS:
        raise EvalError(f"--segmentation must be truth or pipeline, got {segmentation!r}")
    m = session.meta
    intrinsics = session.reader.intrinsics
    kwargs: dict[str, Any] = {"floor_foreground": not background}
    if segmentation == "truth":
        from services.perception.truth_segmenter import SHOULDER_WEIGHT, TruthSegmenter

        if not (session.root / "truth" / "labels").is_dir():
            raise EvalError(
                f"session {session.root}: --segmentation truth needs truth/labels "
                "(synthetic sessions only)"
            )
        kwargs["segmenter"] = TruthSegmenter(labels)
        kwargs["shoulder_weight"] = SHOULDER_WEIGHT
    else:
        from services.perception.segmenters import SEGMENTER_NAMES, make_segmenter

        if segmenter not in SEGMENTER_NAMES:
            raise EvalError(
                f"--segmenter must be one of {', '.join(SEGMENTER_NAMES)}, got {segmenter!r}"
            )
        kwargs["segmenter"] = make_segmenter(segmenter)
    return PerceptionPipeline(intrinsics, fps=float(m["fps"]), gravity=session.gravity, **kwargs)


class _CoderHolds:
    """Frames of each labelled pose at the pipeline's keep rate, fitted when the pose ends."""

    def __init__(self, poses: list[ScoredPose] | None, pipe: Any) -> None:
        from services.perception.hold_model import HoldBuffer

        self.pipe = pipe
        self.poses = list(poses or [])
        # The pipeline's vertical: each kept frame's trunks are refined on arrival, as the live
        # pipeline's refits do.
        self.buffers = [
            HoldBuffer(keep_hz=pipe.hold.keep_hz, max_frames=400, down=pipe.down)
            for _ in self.poses
        ]
        self.done: dict[int, ScoredPose | None] = {}

    def add(self, frame_index: int, time_s: float, depth_mm: np.ndarray, seg: Any) -> None:
        for k, lab in enumerate(self.poses):
            if lab.start_frame <= frame_index <= lab.end_frame and seg is not None:
                pts = self.pipe.points(depth_mm, seg.box)[:: seg.scale, :: seg.scale]
                self.buffers[k].add(lab.start_frame, frame_index, time_s, pts, seg.labels)
            if frame_index >= lab.end_frame and k not in self.done:
                self.done[k] = self._fit(k)

    def _fit(self, k: int) -> ScoredPose | None:
        lab, buf = self.poses[k], self.buffers[k]
        frames = buf.since(lab.start_frame, max_frames=self.pipe.refit_frames)
        buf.clear()
        if not frames:
            return None
        try:
            parts, spread = self.pipe.combine(frames)
            comp = pose_components(parts, gravity=unit_down(self.pipe.down))
        except ValueError as exc:
            log.info("pose at frames %d-%d: no model (%s)", lab.start_frame, lab.end_frame, exc)
            return None
        level, finer = level_of(*comp.classes())
        return ScoredPose(
            lab.start_frame,
            lab.end_frame,
            level,
            finer,
            with_confidence(comp.as_dict(), level, spread),
        )

    def finish(self) -> list[ScoredPose]:
        for k in range(len(self.poses)):
            if k not in self.done:
                self.done[k] = self._fit(k)
        return [p for k, p in sorted(self.done.items()) if p is not None]


def run_multimodal_protocols(
    session: Session,
    *,
    segmentation: str = "pipeline",
    stage_ms: StageTimes | None = None,
    iou: PartIoU | None = None,
    segmenter: str = "learned",
) -> tuple[SessionResult, SessionResult | None]:
    """(detect-then-match result, coder's-timing result or None without poses.csv) of one
    session. iou: accumulates the segmentation's part IoU on frames with truth labels;
    segmenter: the pipeline's part segmenter ("learned" or "paper") when segmentation is
    "pipeline"."""
    stage_ms = stage_ms if stage_ms is not None else defaultdict(list)
    labels = CurrentLabels()
    background = read_background(session)  # millimetres, like the frames
    pipe = _pipeline(session, segmentation, labels, segmenter, background=bool(background))
    if background:
        pipe.set_background(background)
    else:
        log.warning(
            "%s: no background/ frames: the persons are found above the floor instead "
            "(furniture touching the participant may be taken for them)",
            session.name,
        )
    coder = _CoderHolds(session.poses, pipe) if session.poses is not None else None
    fallback_gravity: np.ndarray | None = None
    open_poses: dict[Any, dict[str, Any]] = {}
    detected: list[ScoredPose] = []

    def close(pose_id: Any, end_frame: int) -> None:
        pose = open_poses.pop(pose_id, None)
        if pose is None or "level" not in pose:
            log.warning("%s: static pose %s ended without a model", session.name, pose_id)
            return
        detected.append(
            ScoredPose(
                int(pose["start"]), int(end_frame), pose["level"], pose["finer"], pose["components"]
            )
        )

    def classify(model: Any) -> None:
        nonlocal fallback_gravity
        t = time.perf_counter()
        gravity = getattr(model, "gravity", None)
        if gravity is None:
            if fallback_gravity is None:
                fallback_gravity = session_gravity(session)
            gravity = fallback_gravity
        comp = pose_components(model.ellipsoids, gravity=unit_down(gravity))
        level, finer = level_of(*comp.classes())
        stage_ms["nisa"].append((time.perf_counter() - t) * 1e3)
        pose = open_poses.setdefault(model.pose_id, {"start": model.start_frame})
        spread = getattr(model, "spread", None)
        pose.update(
            level=level, finer=finer, components=with_confidence(comp.as_dict(), level, spread)
        )

    last_frame = -1
    reader = session.reader
    desc = f"{session.name} multimodal" + (" oracle" if segmentation == "truth" else "")
    for i in _progress(range(len(reader)), total=len(reader), desc=desc):
        t = time.perf_counter()
        frame = reader[i]  # BGR uint8, depth in mm (SessionReader converts depth_scale)
        stage_ms["decode"].append((time.perf_counter() - t) * 1e3)
        labels.set(frame.index, frame.labels)
        res = pipe.process(
            frame.color_bgr, frame.depth_mm, frame_index=frame.index, time_s=frame.timestamp_s
        )
        labels.set(frame.index, None)
        for stage, ms in (getattr(res, "timings_ms", None) or {}).items():
            stage_ms[stage].append(float(ms))
        seg = getattr(res, "segmentation", None)
        if iou is not None and frame.labels is not None:
            iou.add(full_image_labels(seg, frame.labels.shape), frame.labels)
        if coder is not None:
            coder.add(frame.index, frame.timestamp_s, frame.depth_mm, seg)
        models = [getattr(res, "static_pose", None)]
        for ev in getattr(res, "events", None) or []:
            models.append(getattr(ev, "static_pose", None))
            if ev.kind == "start":
                open_poses.setdefault(ev.pose_id, {"start": ev.start_frame})
        for model in models:
            if model is not None:
                classify(model)
        for ev in getattr(res, "events", None) or []:
            if ev.kind == "end":
                close(ev.pose_id, ev.end_frame)
        last_frame = frame.index
    for pose_id in list(open_poses):
        close(pose_id, last_frame)
    detected.sort(key=lambda p: p.start_frame)
    result = SessionResult(
        session.name, session.frame_count, detected, session.poses, session.times_s
    )
    at_labels = None
    if coder is not None:
        at_labels = SessionResult(
            session.name, session.frame_count, coder.finish(), session.poses, session.times_s
        )
    return result, at_labels


def run_multimodal(
    session: Session,
    *,
    stage_ms: StageTimes | None = None,
    segmentation: str = "pipeline",
    segmenter: str = "learned",
) -> SessionResult:
    """Multimodal detections of one session (detect-then-match protocol)."""
    return run_multimodal_protocols(
        session, stage_ms=stage_ms, segmentation=segmentation, segmenter=segmenter
    )[0]
