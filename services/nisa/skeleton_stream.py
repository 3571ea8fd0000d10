"""Skeleton baseline over a joint stream: stillness -> held joints -> components -> level.

One class used by both the nisa service (method=skeleton, SkeletonFrame messages) and
`accessibot eval --method skeleton` (joints.csv arrays), so the two run the same code. Static
poses come from perception's generic StillnessDetector (static_pose.py) over the 20 joint positions
(hold >= 4 s of the stream's clock; start frame = where stillness began); each pose is classified
by skeleton.skeleton_components at the median joints of its held frames, once when declared and
again (over the whole hold) when it ends.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np

from schemas.vocab import KINECT_JOINTS
from services.nisa.components import PoseComponents, unit_down
from services.nisa.scale import nisa_level
from services.nisa.skeleton import skeleton_components
from services.perception.static_pose import StillnessDetector

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SkeletonLevel:
    """Level of one skeleton static pose; end_frame None while the pose is still held."""

    pose_id: int
    start_frame: int
    end_frame: int | None
    level: str
    finer: int
    components: PoseComponents
    frame_index: int  # frame whose update produced it
    time_s: float


class SkeletonLevelTracker:
    """Online skeleton baseline over (20, 3) joint arrays in KINECT_JOINTS order.

    Parameters
    ----------
    hold_s : least hold of a static pose, seconds of the stream's clock.
    tolerance_m : per-coordinate stillness tolerance, metres.
    max_held_frames : most recent held frames kept for the median (bounds memory on long holds).
    gravity : default "down" (3,) in the camera frame when a frame brings none.
    """

    def __init__(
        self,
        *,
        hold_s: float = 4.0,
        tolerance_m: float = 0.05,
        max_held_frames: int = 900,
        gravity: Any = (0.0, 1.0, 0.0),
    ) -> None:
        if not tolerance_m > 0:
            raise ValueError(f"tolerance_m must be > 0, got {tolerance_m!r}")
        self.detector = StillnessDetector(min_hold_s=hold_s, tolerance=tolerance_m)
        self.gravity = unit_down(gravity)
        self._held: deque[tuple[int, np.ndarray]] = deque(maxlen=max_held_frames)
        self._active: int | None = None  # pose id
        self._last_frame = -1
        self._last_time = 0.0
        self.classify_ms: list[float] = []  # duration of each classification (stage "nisa")

    def _classify(self, pose_id: int, start: int, end: int, *, final: bool, gravity: np.ndarray,
                  frame_index: int, time_s: float) -> SkeletonLevel | None:  # fmt: skip
        held = [j for f, j in self._held if start <= f <= end]
        if not held:
            return None
        t0 = time.perf_counter()
        median = np.median(np.stack(held), axis=0)
        comp = skeleton_components(dict(zip(KINECT_JOINTS, median, strict=False)), gravity=gravity)
        level, finer = nisa_level(comp.lower_trunk, comp.upper_trunk, comp.lean, comp.arms)
        self.classify_ms.append((time.perf_counter() - t0) * 1e3)
        return SkeletonLevel(pose_id, start, end if final else None, level, finer, comp,
                             frame_index, time_s)  # fmt: skip

    def update(
        self, frame_index: int, time_s: float, joints: np.ndarray | None, *, gravity: Any = None
    ) -> list[SkeletonLevel]:
        """Feed one frame's joints ((20, 3) metres, or None when untracked)."""
        g = self.gravity if gravity is None else unit_down(gravity)
        j = None
        if joints is not None:
            j = np.asarray(joints, dtype=np.float64)
            if j.shape != (len(KINECT_JOINTS), 3):
                raise ValueError(f"joints must be ({len(KINECT_JOINTS)}, 3), got {j.shape}")
            if not np.all(np.isfinite(j)):
                j = None
        if j is not None:
            self._held.append((frame_index, j))
        self._last_frame, self._last_time = frame_index, time_s
        out = []
        for ev in self.detector.update(None if j is None else j.ravel(), time_s, frame_index):
            if ev.kind == "start":
                self._active = ev.pose_id
                res = self._classify(ev.pose_id, ev.start_frame, frame_index, final=False,
                                     gravity=g, frame_index=frame_index, time_s=time_s)  # fmt: skip
            else:
                self._active = None
                res = self._classify(ev.pose_id, ev.start_frame, int(ev.end_frame), final=True,
                                     gravity=g, frame_index=frame_index, time_s=time_s)  # fmt: skip
            if res is not None:
                out.append(res)
        since = self.detector.still_since_frame
        while self._held and (since is None or self._held[0][0] < since):
            self._held.popleft()
        return out

    def finish(self, *, gravity: Any = None) -> list[SkeletonLevel]:
        """End of stream: the pose still held ends at the last frame fed."""
        if self._active is None or self.detector.still_since_frame is None:
            return []
        g = self.gravity if gravity is None else unit_down(gravity)
        res = self._classify(self._active, self.detector.still_since_frame, self._last_frame,
                             final=True, gravity=g, frame_index=self._last_frame,
                             time_s=self._last_time)  # fmt: skip
        self._active = None
        self.detector.reset()
        self._held.clear()
        return [] if res is None else [res]


class SkeletonLevels:
    """Adapter for the nisa service: SkeletonFrame messages in, `_publish` keyword dicts out."""

    def __init__(self, *, hold_s: float = 4.0, tolerance_m: float = 0.05) -> None:
        self.tracker = SkeletonLevelTracker(hold_s=hold_s, tolerance_m=tolerance_m)

    def update(self, frame: Any) -> dict[str, Any] | None:
        """One SkeletonFrame -> the latest level it produced (as the service's kwargs), or None."""
        joints = None
        if set(KINECT_JOINTS) <= set(frame.joints):
            joints = np.array([frame.joints[name] for name in KINECT_JOINTS], dtype=np.float64)
        results = self.tracker.update(frame.frame_index, frame.stream_time_s, joints,
                                      gravity=frame.gravity)  # fmt: skip
        if not results:
            return None
        r = results[-1]
        from .components import to_message

        return {
            "components": to_message(r.components),
            "level": r.level,
            "finer": r.finer,
            "pose_id": r.pose_id,
            "start_frame": r.start_frame,
            "end_frame": r.end_frame,
            "stream_time_s": float(frame.stream_time_s),
            "capture_time_s": float(frame.capture_time_s),
        }
