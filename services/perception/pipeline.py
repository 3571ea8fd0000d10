"""The perception stages in order, the same code live (service.py) and offline (`accessibot eval`).

background -> persons -> body model -> part segmentation -> static_pose -> ellipsoids, on every
frame (the paper: every tenth frame at 60 Hz). The part segmentation is a pluggable stage
(part_segmenter.PartSegmenter; by default the learned one, learned_segmenter.py; the paper's
skin -> regions -> segmentation is skin_region_segmenter.py). The hold model fits each kept
frame's ellipsoids when it arrives, combines them when a static pose is declared (with their
spread and the level's confidence) and recombines them once a second while the pose is held.
Bad input never raises: the result's `state` says what happened, and the next good frame
recovers.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from schemas.rules import level_of
from schemas.vocab import PARTS
from services.geometry.floor import floor_distance
from services.geometry.measures import pose_components
from services.geometry.uncertainty import level_confidence
from services.geometry.vertical import estimate_gravity, vertical

from .background import DepthBackgroundModel
from .body_model import init_body_model
from .ellipsoids import Ellipsoid, ReverseTreeModel
from .hold_model import HoldBuffer, frame_fits
from .hold_spread import HoldSpread, fit_hold_with_spread
from .part_segmenter import PartSegmenter, UserView
from .persons import PersonDetection, find_persons
from .segmentation import Segmentation
from .segmenters import make_segmenter
from .skin_region_segmenter import SkinRegionSegmenter
from .static_pose import StaticPoseEvent, StillnessDetector, part_box_features
from .user_track import UserTrack

log = logging.getLogger(__name__)

STATES = (
    "ok",
    "no_background",
    "learning_background",
    "no_user",
    "empty_depth",
    "bad_resolution",
    "user_partial",
)


@dataclass
class StaticPoseModel:
    """The reverse-tree ellipsoid model of one declared static pose."""

    pose_id: int
    start_frame: int
    declared_frame: int
    end_frame: int | None
    ellipsoids: dict[str, Ellipsoid]
    gravity: np.ndarray
    start_time_s: float = 0.0
    declared_time_s: float = 0.0
    #: The measurements' spread over the kept frames the model combined.
    spread: HoldSpread | None = None
    #: Probability of the level the model reads (services.nisa.confidence), None without one.
    confidence: float | None = None


@dataclass
class FrameResult:
    frame_index: int
    time_s: float
    state: str
    persons: list[PersonDetection] = field(default_factory=list)
    user_mask: np.ndarray | None = None
    part_boxes: dict[str, tuple[int, int, int, int] | None] = field(
        default_factory=lambda: {p: None for p in PARTS}
    )
    timings_ms: dict[str, float] = field(default_factory=dict)
    events: list[StaticPoseEvent] = field(default_factory=list)
    static_pose: StaticPoseModel | None = None
    flags: tuple[str, ...] = ()
    segmentation: Segmentation | None = None
    region_classes: list[str] = field(default_factory=list)
    #: Skin regions of the user (for training and debugging): label image over the user's box
    #: (h, w) int32, the kept region ids and their (R, 9) Table II features.
    skin_regions: tuple[np.ndarray, list[int], np.ndarray] | None = None


class PerceptionPipeline:
    """Stages over one stream. intrinsics: dict(width, height, fx, fy, cx, cy) in pixels; fps the
    stream's nominal rate; gravity (3,) unit down vector in the camera frame or None (image +y);
    learn_background_s: learn the background from the stream's first seconds when no model is
    set; segmenter: the body-part segmentation stage (a PartSegmenter); None for the shipped
    learned segmenter, or, when region_model (a RegionClassifier or a path) is given, the
    paper's skin-region method built from it, adaptive_skin and min_region_m2."""

    def __init__(
        self,
        intrinsics: dict,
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
        segmenter: PartSegmenter | None = None,
    ) -> None:
        for k in ("width", "height", "fx", "fy", "cx", "cy"):
            if k not in intrinsics:
                raise ValueError(f"intrinsics: missing {k!r}")
        if fps <= 0:
            raise ValueError(f"fps: must be > 0, got {fps}")
        self.K = {k: float(intrinsics[k]) for k in ("fx", "fy", "cx", "cy")}
        self.width, self.height = int(intrinsics["width"]), int(intrinsics["height"])
        self.intrinsics = {**self.K, "width": self.width, "height": self.height}
        self.fps = float(fps)
        self.gravity = None if gravity is None else vertical(gravity)
        self.down = vertical(self.gravity)
        self.learn_background_s = float(learn_background_s)
        if segmenter is None:
            # The shipped learned segmenter, unless a region model asks for the paper's method.
            segmenter = (
                make_segmenter("learned")
                if region_model is None
                else SkinRegionSegmenter(
                    region_model=region_model,
                    adaptive_skin=adaptive_skin,
                    min_region_m2=min_region_m2,
                )
            )
        elif not isinstance(segmenter, PartSegmenter):
            raise ValueError(f"segmenter: {segmenter!r} is not a PartSegmenter")
        self.segmenter = segmenter
        self.bg_update_rows = int(bg_update_rows)
        if seg_scale not in (1, 2, 3, 4):
            raise ValueError(f"seg_scale: must be 1..4, got {seg_scale}")
        self.seg_scale = int(seg_scale)
        self.persons_scale = int(persons_scale)
        self.background = DepthBackgroundModel()
        self._learn: list[np.ndarray] = []
        self._learn_t0: float | None = None
        # One box per part (x, y, w, h): one jittering part is not movement.
        self.stillness = StillnessDetector(
            min_hold_s=min_hold_s,
            rel_tolerance=0.2,
            min_tolerance=5.0,
            group_size=4,
            max_moving_groups=1,
            outlier_frac=0.34,
            anchor_frames=15,
            multimodal_anchor=True,
        )
        self.tree = ReverseTreeModel()
        self.hold = HoldBuffer(keep_hz=hold_keep_hz)
        self.refit_s = float(refit_s)
        # The declaring frame fits few kept frames (it sits on the pose -> level latency path);
        # the refits once a second, off that path, fit more.
        if declare_frames < 1 or refit_frames < 1:
            raise ValueError("declare_frames and refit_frames must be >= 1")
        self.declare_frames = int(declare_frames)
        self.refit_frames = int(refit_frames)
        self._refit_t = 0.0
        self._model_level: tuple[str, int] | None = None
        self._last_features: np.ndarray | None = None
        self._bg_row = 0
        self.track = UserTrack(max_track_s=track_max_s)
        self.floor_m: float | None = None
        #: The model of the static pose in progress; its end_frame is set when the pose ends.
        self.active_model: StaticPoseModel | None = None
        u = (np.arange(self.width) - self.K["cx"]) / self.K["fx"]
        v = (np.arange(self.height) - self.K["cy"]) / self.K["fy"]
        self._ray_u = u.astype(np.float32)
        self._ray_v = v.astype(np.float32)

    # -- background -------------------------------------------------------------------------
    @property
    def has_background(self) -> bool:
        return self.background.mu_ is not None

    def set_background(self, depth_frames: list[np.ndarray]) -> None:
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
                log.info("vertical estimated from the floor: %s", np.round(est, 4))
        self.floor_m = floor_distance(depth, self.intrinsics, self.down)

    # -- helpers ----------------------------------------------------------------------------
    def points(self, depth_mm: np.ndarray, box: tuple[int, int, int, int]) -> np.ndarray:
        """(h, w, 3) float32 camera-frame metres over `box`; NaN where there is no reading."""
        x0, y0, x1, y1 = box
        z = depth_mm[y0:y1, x0:x1].astype(np.float32) * 1e-3
        z[z <= 0] = np.nan
        return np.stack([z * self._ray_u[None, x0:x1], z * self._ray_v[y0:y1, None], z], axis=2)

    def _no_pose(self, res: FrameResult) -> FrameResult:
        res.events = self.stillness.update(None, res.time_s, res.frame_index)
        for ev in res.events:
            self._close_model(ev)
        return res

    def _close_model(self, ev: StaticPoseEvent) -> None:
        """On an "end" event: the pose in progress gets its end frame and is no longer active."""
        if ev.kind == "end" and self.active_model is not None:
            self.active_model.end_frame = ev.end_frame
            self.active_model = None

    # -- main -------------------------------------------------------------------------------
    def process(
        self, color_bgr: np.ndarray, depth_mm: np.ndarray, *, frame_index: int, time_s: float
    ) -> FrameResult:
        res = FrameResult(int(frame_index), float(time_s), "ok")
        t = res.timings_ms
        depth = np.asarray(depth_mm)
        color = np.asarray(color_bgr)
        if (
            depth.shape != (self.height, self.width)
            or color.shape[:2] != (self.height, self.width)
            or color.ndim != 3
        ):
            res.state = "bad_resolution"
            return self._no_pose(res)
        if depth.dtype != np.uint16:
            depth = depth.astype(np.uint16)
        if color.dtype != np.uint8:
            color = np.clip(color, 0, 255).astype(np.uint8)
        if cv2.countNonZero(depth) < 0.01 * depth.size:
            res.state = "empty_depth"
            return self._no_pose(res)
        if not self.has_background:
            if self.learn_background_s > 0:
                if self._learn_t0 is None:
                    self._learn_t0 = res.time_s
                self._learn.append(depth.copy())
                if res.time_s - self._learn_t0 >= self.learn_background_s - 1e-9:
                    self.background.fit(self._learn)
                    self._floor_from(self._learn[0])
                    self._learn = []
                res.state = "learning_background"
            else:
                res.state = "no_background"
            return self._no_pose(res)

        t0 = time.perf_counter()
        fg = self.background.foreground(depth)
        t1 = time.perf_counter()
        t["background"] = (t1 - t0) * 1e3
        pr = find_persons(
            depth, fg, self.intrinsics, scale=self.persons_scale, prior=self.track.prior(res.time_s)
        )
        t2 = time.perf_counter()
        t["persons"] = (t2 - t1) * 1e3
        self._update_background(depth, fg)
        t["background"] += (time.perf_counter() - t2) * 1e3
        res.persons = pr.persons
        if pr.user_index is None or pr.user_mask is None:
            res.state = "no_user"
            return self._no_pose(res)
        user = pr.persons[pr.user_index]
        self.track.update(user, res.time_s)
        res.user_mask = pr.user_mask
        flags = []
        if pr.tie:
            flags.append("user_tie")
        if user.touches_border:
            res.state = "user_partial"
        res.flags = tuple(flags)

        t2 = time.perf_counter()
        box = user.bbox
        hs = user.head
        umask = pr.user_mask[box[1] : box[3], box[0] : box[2]]
        pts = self.points(depth, box)
        head_top = self._head_top(pts, umask, hs, box)
        body = init_body_model(
            head_top,
            gravity=self.down,
            floor_m=self.floor_m,
            shoulder_drop_m=(hs.shoulder_y - hs.top_y) * head_top[2] / self.K["fy"],
            shoulder_width_m=None,
        )
        view = UserView(
            res.frame_index,
            res.time_s,
            color,
            depth,
            box,
            umask,
            pts,
            hs,
            body,
            float(user.median_depth_m),
            self.K["fx"],
            self.K["fy"],
            self.seg_scale,
        )
        t["segmentation"] = (time.perf_counter() - t2) * 1e3
        parts = self.segmenter.segment(view, t)
        seg = parts.segmentation
        res.region_classes = parts.region_classes
        res.skin_regions = parts.skin_regions
        res.segmentation = seg
        res.part_boxes = seg.part_boxes()
        k = seg.scale
        pts_s = pts[::k, ::k]
        t5 = time.perf_counter()
        feats_pose, scale = part_box_features(res.part_boxes, self._last_features)
        if feats_pose is not None:
            self._last_features = feats_pose
        res.events = self.stillness.update(feats_pose, res.time_s, res.frame_index, scale=scale)
        t6 = time.perf_counter()
        t["static_pose"] = (t6 - t5) * 1e3
        self.hold.add(
            self.stillness.still_since_frame, res.frame_index, res.time_s, pts_s, seg.labels
        )
        for ev in res.events:
            if ev.kind == "start":
                res.static_pose = self._build_model(ev, pts_s, seg)
                self.active_model = res.static_pose
                self._refit_t = res.time_s
                self._model_level = _level_of(res.static_pose.ellipsoids, self.down)
            else:
                self._close_model(ev)
        if (
            self.active_model is not None
            and res.static_pose is None
            and not res.events
            and self.refit_s > 0
            and res.time_s - self._refit_t >= self.refit_s - 1e-9
        ):
            # Keep refining while the pose is held: the model of more frames replaces the last
            # (same pose_id), published only when its level changes (nisa then publishes one
            # level per model).
            am = self.active_model
            parts, spread = self._combine(
                self.hold.since(am.start_frame, max_frames=self.refit_frames)
            )
            self._refit_t = res.time_s
            level = _level_of(parts, self.down)
            if level != self._model_level:
                res.static_pose = replace(
                    am,
                    ellipsoids=parts,
                    spread=spread,
                    confidence=_confidence(parts, self.down, spread),
                )
                self.active_model = res.static_pose
                self._model_level = level
        t["ellipsoids"] = (time.perf_counter() - t6) * 1e3
        return res

    def _head_top(self, pts: np.ndarray, umask: np.ndarray, hs, box) -> np.ndarray:
        """(3,) top of the head on the head's centre plane, camera frame metres."""
        r = hs.top_y - box[1]
        rows = max(4, int(0.15 * self.K["fy"] / max(float(np.nanmedian(pts[..., 2][umask])), 0.3)))
        band = pts[r : r + rows, :, 2][umask[r : r + rows]]
        band = band[np.isfinite(band)]
        z = float(np.median(band)) if band.size else float(np.nanmedian(pts[..., 2][umask]))
        u = (hs.head_cx - self.K["cx"]) / self.K["fx"]
        v = (hs.top_y - self.K["cy"]) / self.K["fy"]
        # The median over the head band is the face/skull front; the top of the head lies on the
        # head's centre plane, about 6 cm behind it.
        z = z + 0.06
        return np.array([u * z, v * z, z])

    def _update_background(self, depth: np.ndarray, fg: np.ndarray) -> None:
        n = self.bg_update_rows
        if n <= 0:
            return
        r0 = self._bg_row
        rows = slice(r0, min(r0 + n, self.height))
        # Background pixels: not candidates, with a margin (a person's edge is not background).
        band = fg[max(0, r0 - 8) : min(self.height, r0 + n + 8)].view(np.uint8)
        grown = cv2.dilate(band, np.ones((17, 17), np.uint8)).astype(bool)
        off = r0 - max(0, r0 - 8)
        bgm = np.zeros(depth.shape, bool)
        bgm[rows] = ~grown[off : off + (rows.stop - rows.start)]
        self.background.update(depth, bgm, rows=rows)
        self._bg_row = 0 if rows.stop >= self.height else rows.stop

    def _combine(self, frames) -> tuple[dict[str, Ellipsoid], HoldSpread]:
        """The hold model of kept frames' fits (hold_model.FrameFits) and their spread."""
        return fit_hold_with_spread(frames, self.down, self.tree)

    def _build_model(
        self, ev: StaticPoseEvent, pts: np.ndarray, seg: Segmentation
    ) -> StaticPoseModel:
        """The model over the hold so far (kept frames since stillness began, already fitted)."""
        frames = self.hold.since(ev.start_frame, max_frames=self.declare_frames) or [
            frame_fits(pts, seg.labels, ev.frame_index)
        ]
        parts, spread = self._combine(frames)
        return StaticPoseModel(
            ev.pose_id,
            ev.start_frame,
            ev.frame_index,
            None,
            parts,
            self.down.copy(),
            ev.start_time_s,
            ev.time_s,
            spread,
            _confidence(parts, self.down, spread),
        )


def _level_of(parts: dict[str, Ellipsoid], down: np.ndarray) -> tuple[str, int] | None:
    """(level, finer) of a model by the rules the nisa service applies, or None when its
    ellipsoids give no Table I measures."""
    try:
        c = pose_components(parts, gravity=down)
    except ValueError:
        return None
    return level_of(*c.classes())


def _confidence(parts: dict[str, Ellipsoid], down: np.ndarray, spread: HoldSpread) -> float | None:
    """Probability of the level a model reads, or None when it reads none."""
    try:
        c = pose_components(parts, gravity=down)
    except ValueError:
        return None
    level, _ = level_of(*c.classes())
    return level_confidence(c.as_dict(), level, spread.as_dict())
