"""The perception stages in order, the same code live (service.py) and offline (`accessibot eval`).

`PerceptionPipeline.process` is the list of stage calls of docs/perception.md, each timed under
its schemas.vocab STAGES name, on every frame (the paper: every tenth frame at 60 Hz), in two
calls: `process_parts` (background -> persons -> body model -> part segmentation -> static
pose), whose part boxes and events the service publishes at once, then `process_hold` (the hold
model, `ellipsoids`). Each stage's tuning is one frozen config (stage_config.py). The part
segmentation is pluggable (part_segmenter.PartSegmenter; by default the learned one; the paper's
skin -> regions -> segmentation is skin_region_segmenter.py). The hold model fits and refines
every kept frame of a still run on arrival, combines them (medians only) when a static pose is
declared, from the kept frames before the declaring one, and recombines them once a second
while the pose is held. Bad input never raises: `state` says what happened. Without an
empty-scene model the persons can be found above the floor instead (floor_foreground.py).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from schemas.rules import level_of
from services.geometry.camera import Intrinsics
from services.geometry.floor import floor_distance
from services.geometry.vertical import estimate_gravity, vertical

from .background import DepthBackgroundModel, update_background_rows
from .ellipsoids import Ellipsoid, ReverseTreeModel
from .floor_foreground import FloorForeground
from .frame_input import checked_frame
from .hold_model import HoldBuffer, frame_fits
from .hold_spread import HoldSpread, fit_hold_with_spread
from .model_reading import level_confidence_of, model_components, model_reading
from .part_labels import Segmentation
from .part_segmenter import PartSegmenter, UserView
from .persons import PersonDetection, PersonsResult
from .results import FrameResult, StaticPoseModel
from .segmenters import pipeline_segmenter
from .stage_config import PipelineConfig
from .stage_timing import stage_timer
from .static_pose import StaticPoseEvent, StillnessDetector, part_box_features
from .user_track import UserTrack
from .user_view import user_view

__all__ = ["FrameResult", "PerceptionPipeline", "StaticPoseModel"]

log = logging.getLogger(__name__)


class PerceptionPipeline:
    """The stages over one stream.

    intrinsics: a geometry.camera.Intrinsics or a mapping with width, height, fx, fy, cx, cy
    (pixels); fps: the stream's nominal rate (Hz); gravity: (3,) unit down vector in the camera
    frame, or None (the floor's normal once a background is set, else image +y); segmenter: the
    part segmentation stage (a PartSegmenter); None for the shipped learned segmenter or, when
    region_model (a regions.RegionModel or a path) is given, the paper's skin-region method
    built from it, adaptive_skin and min_region_m2. The other keywords are the stages' tuning
    (stage_config.PipelineConfig.from_keywords); `config` holds what they built.
    """

    def __init__(
        self,
        intrinsics: Intrinsics | Mapping,
        *,
        fps: float,
        gravity: np.ndarray | None = None,
        learn_background_s: float = 0.0,
        region_model=None,
        adaptive_skin: bool = True,
        min_region_m2: float = 0.002,
        min_hold_s: float = 4.0,
        bg_update_rows: int = 16,
        seg_scale: int = 2,
        persons_scale: int = 2,
        hold_keep_hz: float = 5.0,
        refit_s: float = 1.0,
        declare_frames: int = 4,
        refit_frames: int = 15,
        track_max_s: float = 30.0,
        shoulder_weight: float = 0.5,
        floor_foreground: bool = False,
        segmenter: PartSegmenter | None = None,
    ) -> None:
        self.camera = Intrinsics.from_mapping(intrinsics)
        if fps <= 0:
            raise ValueError(f"fps: must be > 0, got {fps}")
        self.config = PipelineConfig.from_keywords(
            learn_background_s=learn_background_s,
            min_hold_s=min_hold_s,
            bg_update_rows=bg_update_rows,
            seg_scale=seg_scale,
            persons_scale=persons_scale,
            hold_keep_hz=hold_keep_hz,
            refit_s=refit_s,
            declare_frames=declare_frames,
            refit_frames=refit_frames,
            track_max_s=track_max_s,
            shoulder_weight=shoulder_weight,
            floor_foreground=floor_foreground,
        )
        self.width, self.height = self.camera.width, self.camera.height
        #: The camera as the plain mapping persons, the floor and the debug images take.
        self.intrinsics = self.camera.as_dict()
        self.fps = float(fps)
        self.gravity = None if gravity is None else vertical(gravity)
        self.down = vertical(self.gravity)
        self.segmenter = pipeline_segmenter(
            segmenter, region_model, adaptive_skin=adaptive_skin, min_region_m2=min_region_m2
        )
        self.background = DepthBackgroundModel()
        self._above_floor = FloorForeground(self.camera)
        self._floor_try_t = -np.inf
        self._learn: list[np.ndarray] = []
        self._learn_t0: float | None = None
        self._bg_row = 0
        self.track = UserTrack(
            max_track_s=self.config.persons.track_max_s,
            switch_s=self.config.persons.user_switch_s,
        )
        self.floor_m: float | None = None
        self.stillness = StillnessDetector(**self.config.static_pose.detector_kwargs())
        self._last_features: np.ndarray | None = None
        self.tree = ReverseTreeModel()
        self.hold = HoldBuffer(keep_hz=self.config.hold.keep_hz, down=self.down)
        self.declare_frames = self.config.hold.declare_frames
        self.refit_frames = self.config.hold.refit_frames
        self._refit_t = 0.0
        self._model_level: tuple[str, int] | None = None
        #: The model of the static pose in progress; its end_frame is set when the pose ends.
        self.active_model: StaticPoseModel | None = None
        #: The frame process_parts returned and the view its hold stage takes, until process_hold.
        self._pending: tuple[FrameResult, UserView | None] | None = None

    # -- the frame, in stage order ------------------------------------------------------------
    def process(
        self, color_bgr: np.ndarray, depth_mm: np.ndarray, *, frame_index: int, time_s: float
    ) -> FrameResult:
        """One frame through every stage: `process_parts`, then `process_hold` on its result."""
        res = self.process_parts(color_bgr, depth_mm, frame_index=frame_index, time_s=time_s)
        return self.process_hold(res)

    def process_parts(
        self, color_bgr: np.ndarray, depth_mm: np.ndarray, *, frame_index: int, time_s: float
    ) -> FrameResult:
        """The frame up to and including the static-pose stage: color_bgr (H, W, 3) uint8,
        depth_mm (H, W) uint16 millimetres, time_s the stream clock (s). The result has its
        state, persons, user mask, part boxes and start/end events; `static_pose` is set by
        `process_hold(res)`, which must follow before the next frame (RuntimeError otherwise:
        the hold keeps this frame). Bad input never raises: `state` says why no pose was read,
        and stillness counts the frame as a missing measurement."""
        if self._pending is not None:
            raise RuntimeError(f"frame {self._pending[0].frame_index}: process_hold not called")
        res = FrameResult(int(frame_index), float(time_s), "ok")
        frame = checked_frame(color_bgr, depth_mm, (self.height, self.width))
        if isinstance(frame, str):
            res.state = frame
            return self._no_pose(res)
        color, depth = frame
        if not self._background_ready(depth, res):
            return self._no_pose(res)
        t = res.timings_ms
        with stage_timer(t, "background"):
            fg = self._foreground(depth)
        with stage_timer(t, "persons"):
            found = self.track.find(
                depth, fg, self.intrinsics, res.time_s, scale=self.config.persons.scale
            )
        user = self._user(found, res)
        if user is None:
            return self._no_pose(res)
        with stage_timer(t, "segmentation"):  # the user's points, head top and body model
            view = user_view(
                color,
                depth,
                user,
                found.user_mask,
                frame_index=res.frame_index,
                time_s=res.time_s,
                camera=self.camera,
                down=self.down,
                floor_m=self.floor_m,
                config=self.config.body_model,
                seg_scale=self.config.segmentation.scale,
            )
        self._segment(view, res)  # the segmenter times its own sub-stages
        with stage_timer(t, "static_pose"):
            res.events = self._static_pose(res)
        self._pending = (res, view)
        return res

    def process_hold(self, res: FrameResult) -> FrameResult:
        """The hold stage (`ellipsoids`) of the frame `process_parts` just returned as `res`:
        keeps and fits it while still, sets `res.static_pose` on a declaration or a refit that
        reads another level; nothing for a frame without a user. Returns `res`."""
        if self._pending is None or self._pending[0] is not res:
            raise RuntimeError(f"frame {res.frame_index}: not the last process_parts result")
        view, self._pending = self._pending[1], None
        if view is not None:
            with stage_timer(res.timings_ms, "ellipsoids"):
                self._hold_model(view, res)
        return res

    def _background_ready(self, depth: np.ndarray, res: FrameResult) -> bool:
        """Whether a background model exists or the floor fallback stands in (the floor sought
        once a second till found); learns one from the stream's start if so configured."""
        if self.has_background:
            return True
        learn_s = self.config.background.learn_s
        if learn_s <= 0:
            if not self.config.background.floor_fallback:
                res.state = "no_background"
                return False
            if self.floor_m is None and res.time_s >= self._floor_try_t + 1.0:
                self._floor_try_t = res.time_s
                self._floor_from(depth)
            return True
        if self._learn_t0 is None:
            self._learn_t0 = res.time_s
        self._learn.append(depth.copy())
        if res.time_s - self._learn_t0 >= learn_s - 1e-9:
            self.background.fit(self._learn)
            self._floor_from(self._learn[0])
            self._learn = []
        res.state = "learning_background"
        return False

    def _user(self, found: PersonsResult, res: FrameResult) -> PersonDetection | None:
        """The user among the persons found (tracked, flagged), or None with `state` no_user."""
        res.persons = found.persons
        if found.user_index is None or found.user_mask is None:
            res.state = "no_user"
            return None
        user = found.persons[found.user_index]
        self.track.update(user, res.time_s, found.persons)
        res.user_mask = found.user_mask
        if user.touches_border:
            res.state = "user_partial"
        res.flags = ("user_tie",) if found.tie else ()
        return user

    def _segment(self, view: UserView, res: FrameResult) -> None:
        """The part segmentation stage: labels, part boxes and (paper's method) skin regions."""
        parts = self.segmenter.segment(view, res.timings_ms)
        res.segmentation = parts.segmentation
        res.region_classes = parts.region_classes
        res.skin_regions = parts.skin_regions
        res.part_boxes = parts.segmentation.part_boxes()

    def _static_pose(self, res: FrameResult) -> list[StaticPoseEvent]:
        """Stillness of the parts' robust extents: this frame's start/end events."""
        ext = res.segmentation.part_extents(self.config.static_pose.box_trim)
        features, scale = part_box_features(ext, self._last_features)
        self._last_features = self._last_features if features is None else features
        return self.stillness.update(features, res.time_s, res.frame_index, scale=scale)

    def _hold_model(self, view: UserView, res: FrameResult) -> None:
        """Keep and fit this frame while still; the model on a start event, and a refit once
        every refit_s while the pose is held (published when its level changes).

        The declaring frame's model combines the kept frames already fitted; that frame's own
        fit is deferred to the next frame's hold stage (`HoldBuffer.add(defer=True)`), so it is
        off the pose -> level path and in the refits. Offline and live alike: it depends on
        the order of the frames only."""
        seg = res.segmentation
        k = seg.scale
        pts_s = view.points[::k, ::k]
        declaring = any(ev.kind == "start" for ev in res.events)
        self.hold.add(
            self.stillness.still_since_frame,
            res.frame_index,
            res.time_s,
            pts_s,
            seg.labels,
            defer=declaring,
        )
        for ev in res.events:
            if ev.kind == "start":
                res.static_pose, self._model_level = self._build_model(ev, pts_s, seg)
                self.active_model = res.static_pose
                self._refit_t = res.time_s
            else:
                self._close_model(ev)
        refit_s = self.config.hold.refit_s
        if (
            self.active_model is not None
            and res.static_pose is None
            and not res.events
            and refit_s > 0
            and res.time_s - self._refit_t >= refit_s - 1e-9
        ):
            res.static_pose = self._refit(res.time_s)

    # -- background -------------------------------------------------------------------------
    @property
    def has_background(self) -> bool:
        return self.background.mu_ is not None

    def set_background(self, depth_frames: list[np.ndarray]) -> None:
        """Learn the background from empty-scene frames, each (H, W) uint16 millimetres."""
        frames = [np.asarray(f) for f in depth_frames]
        for f in frames:
            if f.shape != (self.height, self.width):
                raise ValueError(
                    f"depth_frames: shape {f.shape} is not ({self.height}, {self.width})"
                )
        self.background.fit(frames)
        self._floor_from(frames[0])

    def _floor_from(self, depth: np.ndarray) -> None:
        """Floor distance (and, without a gravity vector, the vertical) from a background frame."""
        if self.gravity is None:
            est = estimate_gravity(depth, self.intrinsics)
            if est is not None:
                self.down = est
                self.hold.down = est
                log.info("vertical estimated from the floor: %s", np.round(est, 4))
        self.floor_m = floor_distance(depth, self.intrinsics, self.down)

    def _foreground(self, depth: np.ndarray) -> np.ndarray:
        """This frame's candidates (H, W) bool: the background model's, which then re-learns
        rows away from them; without a model (the floor fallback), the readings above the floor."""
        if not self.has_background:
            return self._above_floor(depth, self.down, self.floor_m)
        fg, cfg = self.background.foreground(depth), self.config.background
        if cfg.update_rows > 0:
            rows, margin = cfg.update_rows, cfg.update_margin_px
            self._bg_row = update_background_rows(
                self.background, depth, fg, self._bg_row, rows, margin_px=margin
            )
        return fg

    # -- helpers ----------------------------------------------------------------------------
    def points(self, depth_mm: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
        """(h, w, 3) float32 camera-frame metres over `box`; NaN where there is no reading."""
        return self.camera.backproject(depth_mm, box)

    def _no_pose(self, res: FrameResult) -> FrameResult:
        res.events = self.stillness.update(None, res.time_s, res.frame_index)
        for ev in res.events:
            self._close_model(ev)
        self._pending = (res, None)  # no hold stage for a frame without a user
        return res

    def _close_model(self, ev: StaticPoseEvent) -> None:
        """On an "end" event: the pose in progress gets its end frame and is no longer active."""
        if ev.kind == "end" and self.active_model is not None:
            self.active_model.end_frame = ev.end_frame
            self.active_model = None

    def combine(self, frames) -> tuple[dict[str, Ellipsoid], HoldSpread]:
        """The hold model of kept frames' fits (hold_model.FrameFits), and their spread."""
        w, pull = self.config.hold.shoulder_weight, self.config.hold.shoulder_max_pull_deg
        return fit_hold_with_spread(
            frames, self.down, self.tree, shoulder_weight=w, shoulder_max_pull_deg=pull
        )

    def _build_model(
        self, ev: StaticPoseEvent, pts: np.ndarray, seg: Segmentation
    ) -> tuple[StaticPoseModel, tuple[str, int] | None]:
        """The model over the hold so far (kept frames since stillness began, already fitted),
        and the (level, finer) it reads."""
        frames = self.hold.since(ev.start_frame, max_frames=self.declare_frames)
        if not frames:  # nothing kept before it: the declaring frame's own fit, now
            self.hold.flush()
            frames = self.hold.since(ev.start_frame, max_frames=self.declare_frames) or [
                frame_fits(pts, seg.labels, ev.frame_index)
            ]
        parts, spread = self.combine(frames)
        level, confidence = model_reading(parts, self.down, spread)
        model = StaticPoseModel(
            ev.pose_id,
            ev.start_frame,
            ev.frame_index,
            None,
            parts,
            self.down.copy(),
            ev.start_time_s,
            ev.time_s,
            spread,
            confidence,
        )
        return model, level

    def _refit(self, time_s: float) -> StaticPoseModel | None:
        """The held pose's model over more kept frames, when it reads another level than the
        last one published (same pose_id; nisa then publishes one level per model), else None."""
        am = self.active_model
        parts, spread = self.combine(self.hold.since(am.start_frame, max_frames=self.refit_frames))
        self._refit_t = time_s
        components = model_components(parts, self.down)
        level = None if components is None else level_of(*components.classes())
        if level == self._model_level:
            return None
        confidence = level_confidence_of(components, level, spread)
        self.active_model = replace(am, ellipsoids=parts, spread=spread, confidence=confidence)
        self._model_level = level
        return self.active_model
