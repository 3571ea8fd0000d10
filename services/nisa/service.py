"""The nisa service: static poses (or skeletons) in, accessibility levels out.

Reads  perception/static_pose (StaticPose)            -> components -> Table III
       sensor/skeleton (SkeletonFrame), method=skeleton
Writes nisa/level (AccessibilityLevel, latched for late joiners) when a static pose is declared
and whenever its level changes.
"""

from __future__ import annotations

import threading
from typing import Literal

import numpy as np
from pydantic import Field

from schemas import AccessibilityLevel, PoseComponents, SkeletonFrame, StaticPose, topics
from schemas.rules import level_of
from services.geometry.measures import pose_components
from services.geometry.uncertainty import level_confidence, margins
from services.runtime import Service, ServiceSettings, run_service
from services.runtime.bus import MessageRejected

from .components import to_message


class NisaSettings(ServiceSettings):
    """Settings of the nisa service."""

    method: Literal["multimodal", "skeleton"] = Field(
        "multimodal", description="multimodal: ellipsoid model; skeleton: Kinect joints baseline"
    )
    skeleton_hold_s: float = Field(4.0, gt=0, description="skeleton stillness to declare a pose, s")


class _EllipsoidView:
    """Adapts a schema Ellipsoid to the (center, axes, rotation) arrays the rules read."""

    __slots__ = ("center", "axes", "rotation", "estimated")

    def __init__(self, e) -> None:
        self.center = np.asarray(e.center, dtype=float)
        self.axes = np.asarray(e.axes, dtype=float)
        self.rotation = np.asarray(e.rotation, dtype=float).reshape(3, 3)
        self.estimated = e.estimated


def level_of_static_pose(pose: StaticPose) -> tuple[PoseComponents, str, int, float]:
    """Components (with their margins and the hold's spread), level, finer scale and the
    level's confidence of a declared static pose (pure). Without a spread (a producer that
    sends none) the confidence rests on the calibrated floors alone."""
    ellipsoids = {e.part: _EllipsoidView(e) for e in pose.ellipsoids}
    comp = pose_components(ellipsoids, gravity=np.asarray(pose.gravity, dtype=float))
    level, finer = level_of(*comp.classes())
    spread = None if pose.spread is None else pose.spread.model_dump()
    m = margins(comp)
    wire = PoseComponents(
        **to_message(comp).model_dump(exclude_none=True),
        lower_trunk_margin_deg=m["lower_trunk_deg"],
        upper_trunk_margin_deg=m["upper_trunk_deg"],
        lean_margin_deg=m["lean_deg"],
        arms_margin_m=m["arms_m"],
        spread=pose.spread,
    )
    return wire, level, finer, level_confidence(comp, level, spread)


class NisaService(Service):
    name = "nisa"
    Settings = NisaSettings

    def setup(self) -> None:
        self._lock = threading.Lock()
        self._last: dict[int, tuple[str, int]] = {}
        self.level_pub = self.bus.publisher(topics.LEVEL)
        if self.settings.method == "multimodal":
            self.bus.subscribe(topics.STATIC_POSE, self.on_static_pose)
        else:
            from .skeleton_stream import SkeletonLevels

            self._skeleton = SkeletonLevels(hold_s=self.settings.skeleton_hold_s)
            self.bus.subscribe(topics.SKELETON, self.on_skeleton, latest=False)

    def _publish(
        self,
        *,
        components: PoseComponents,
        level: str,
        finer: int,
        pose_id: int,
        start_frame: int,
        end_frame: int | None,
        stream_time_s: float,
        capture_time_s: float,
        method: str,
        confidence: float | None = None,
    ) -> None:
        with self._lock:
            if self._last.get(pose_id) == (level, finer) and end_frame is None:
                return  # unchanged: publish only when declared and whenever it changes
            self._last[pose_id] = (level, finer)
            if len(self._last) > 1000:
                self._last.pop(next(iter(self._last)))
        self.level_pub.put(
            AccessibilityLevel(
                level=level,
                finer=finer,
                components=components,
                method=method,
                pose_id=pose_id,
                start_frame=start_frame,
                end_frame=end_frame,
                stream_time_s=stream_time_s,
                capture_time_s=capture_time_s,
                confidence=confidence,
            )
        )
        self.health.set_counter("last_finer", finer)

    def on_static_pose(self, pose: StaticPose) -> None:
        try:
            with self.health.stage("nisa"):
                components, level, finer, confidence = level_of_static_pose(pose)
        except ValueError as exc:  # NaN or degenerate ellipsoids: the pose cannot be scored
            raise MessageRejected(f"static pose {pose.pose_id}: {exc}") from None
        self._publish(
            components=components,
            level=level,
            finer=finer,
            pose_id=pose.pose_id,
            confidence=confidence,
            start_frame=pose.start_frame,
            end_frame=pose.end_frame,
            stream_time_s=pose.declared_time_s,
            capture_time_s=pose.capture_time_s,
            method="multimodal",
        )

    def on_skeleton(self, frame: SkeletonFrame) -> None:
        try:
            with self.health.stage("nisa"):
                result = self._skeleton.update(frame)
        except ValueError as exc:
            raise MessageRejected(f"skeleton frame {frame.frame_index}: {exc}") from None
        if result is not None:
            self._publish(method="skeleton", **result)


def main(argv: list[str] | None = None) -> int:
    return run_service(NisaService, argv)
