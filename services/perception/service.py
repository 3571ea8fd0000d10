"""The perception service: RGB-D frames in, persons, part boxes and static poses out.

Reads  sensor/rgbd (RgbdFrame, latest-only; every frame with --reliable)
       sensor/background (BackgroundFrame), answers to our perception/background_request
Writes perception/parts (FrameParts) every processed frame, perception/mask (UserMask, a few Hz),
       perception/static_pose_event (start/end), perception/static_pose (StaticPose, latched),
       perception/background_request (BackgroundRequest) until a background model exists.
The algorithm is services.perception.pipeline; this module only wires it to the bus.

Hostile or broken input is bounded: images above ``max_frame_pixels`` are refused from their
header, before decoding; background frames must belong to our request, with an index below its
total, a total no larger than we asked for and one resolution (at most ``background_frames``
held); a frame at another resolution than the stream's is refused until
``resolution_confirm_frames`` of them arrive in a row (one stray frame does not rebuild the
pipeline and drop a held pose). Each refusal raises MessageRejected: counted as malformed in
health, logged once per burst.
"""

from __future__ import annotations

import threading
import time
import uuid
from pathlib import Path

import cv2
import numpy as np
from pydantic import Field

from schemas import (
    BackgroundFrame,
    BackgroundRequest,
    BBox,
    Ellipsoid,
    FrameParts,
    Person,
    RgbdFrame,
    StaticPose,
    StaticPoseEvent,
    UserMask,
    topics,
)
from schemas.perception import HoldSpread
from services.runtime import Service, ServiceSettings, run_service
from services.runtime.bus import MessageRejected
from services.sensor.codecs import decode_color, decode_depth

from .pipeline import FrameResult, PerceptionPipeline
from .segmenters import SegmenterName, make_segmenter


class PerceptionSettings(ServiceSettings):
    """Settings of the perception service."""

    background_frames: int = Field(30, ge=1, le=300, description="empty-scene frames to request")
    learn_background_s: float = Field(
        0.0,
        ge=0,
        le=60,
        description="learn the background from the first S s "
        "of the stream instead of asking the sensor",
    )
    reliable: bool = Field(False, description="process every frame in order (equivalence runs)")
    mask_rate_hz: float = Field(5.0, ge=0, le=30, description="user mask publish rate (0 = off)")
    mask_scale: float = Field(0.25, gt=0, le=1, description="user mask downscale factor")
    debug_images: Path | None = Field(None, description="write Fig. 5-like overlays here")
    segmenter: SegmenterName = Field(
        "learned",
        description="body-part segmentation: the "
        "shipped learned model, or the paper's skin-region method",
    )
    adaptive_skin: bool = Field(
        True, description="paper segmenter: adapt the skin range to the user's face"
    )
    max_frame_pixels: int = Field(
        1 << 21, ge=1, le=1 << 24, description="largest frame decoded, pixels (colour and depth)"
    )
    resolution_confirm_frames: int = Field(
        30,
        ge=1,
        le=100_000,
        description="frames in a row at a new resolution before the "
        "pipeline is rebuilt for it (others are refused)",
    )


def decode_frame(frame: RgbdFrame, *, max_pixels: int = 1 << 21) -> tuple[np.ndarray, np.ndarray]:
    """Colour (H, W, 3) uint8 BGR and depth (H, W) uint16 millimetres of a frame message.

    ValueError if either image is corrupt, above ``max_pixels`` or not of the intrinsics' size.
    """
    intr = frame.intrinsics
    if intr.width * intr.height > max_pixels:
        raise ValueError(
            f"frame {frame.frame_index}: {intr.width}x{intr.height} exceeds the "
            f"cap of {max_pixels} pixels"
        )
    try:
        color = decode_color(frame.color, max_pixels=max_pixels)
    except ValueError as exc:
        raise ValueError(
            f"frame {frame.frame_index}: colour is not a valid {frame.color_codec} ({exc})"
        ) from None
    if color.shape[:2] != (intr.height, intr.width):
        raise ValueError(
            f"frame {frame.frame_index}: colour is {color.shape[1]}x"
            f"{color.shape[0]}, intrinsics say {intr.width}x{intr.height}"
        )
    depth = decode_depth(
        frame.depth, frame.depth_codec, (intr.height, intr.width), max_pixels=max_pixels
    )
    if abs(intr.depth_scale - 0.001) > 1e-9:  # the pipeline works in millimetres
        depth = np.clip(depth.astype(np.float64) * intr.depth_scale * 1000.0, 0, 65535)
        depth = depth.astype(np.uint16)
    return color, depth


def _bbox(box) -> BBox | None:
    if box is None:
        return None
    x0, y0, x1, y1 = (int(max(0, v)) for v in box)
    return BBox(x0=x0, y0=y0, x1=max(x0, x1), y1=max(y0, y1))


def to_frame_parts(frame: RgbdFrame, res: FrameResult, in_pose: bool) -> FrameParts:
    persons = [
        Person(
            bbox=_bbox(p.bbox),
            centroid=tuple(float(c) for c in p.centroid),
            distance_m=float(max(0.0, p.distance_m)),
            n_pixels=int(p.n_pixels),
            is_user=bool(p.is_user),
        )
        for p in res.persons[:32]
    ]
    user = next((i for i, p in enumerate(persons) if p.is_user), None)
    parts = {k: _bbox(v) for k, v in res.part_boxes.items() if v is not None}
    return FrameParts(
        frame_index=frame.frame_index,
        stream_time_s=frame.stream_time_s,
        capture_time_s=frame.capture_time_s,
        state=res.state,
        persons=persons,
        user=user,
        parts=parts,
        in_static_pose=in_pose,
        timings_ms={k: float(v) for k, v in res.timings_ms.items()},
    )


def to_static_pose(frame: RgbdFrame, model) -> StaticPose:
    ellipsoids = []
    for part, e in model.ellipsoids.items():
        rot = np.asarray(e.rotation, dtype=float).reshape(3, 3)
        ellipsoids.append(
            Ellipsoid(
                part=part,
                center=tuple(float(v) for v in e.center),
                # a part seen edge-on can fit a flat ellipsoid; keep every semi-axis >= 1 mm
                axes=tuple(max(1e-3, float(abs(v))) for v in e.axes),
                rotation=tuple(float(v) for v in rot.reshape(-1)),
                n_points=int(getattr(e, "n_points", 0)),
                estimated=bool(getattr(e, "estimated", False)),
            )
        )
    return StaticPose(
        pose_id=model.pose_id,
        start_frame=model.start_frame,
        declared_frame=model.declared_frame,
        end_frame=model.end_frame,
        start_time_s=float(model.start_time_s),
        declared_time_s=float(model.declared_time_s),
        capture_time_s=frame.capture_time_s,
        ellipsoids=ellipsoids,
        gravity=tuple(float(v) for v in model.gravity),
        spread=(None if model.spread is None else HoldSpread(**model.spread.as_dict())),
        confidence=model.confidence,
    )


class PerceptionService(Service):
    name = "perception"
    Settings = PerceptionSettings

    def setup(self) -> None:
        s = self.settings
        self._lock = threading.Lock()
        self.pipeline: PerceptionPipeline | None = None
        self._shape: tuple[int, int] | None = None
        self._bg_request_id = ""
        self._bg_frames: dict[int, np.ndarray] = {}
        self._bg_total = 0
        self._new_shape: tuple[int, int] | None = None  # a resolution waiting to be confirmed
        self._new_shape_frames = 0
        self._background: list[np.ndarray] | None = None
        self._last_mask_t = 0.0
        self._in_pose = False
        self.parts_pub = self.bus.publisher(topics.FRAME_PARTS, reliable=s.reliable or None)
        self.mask_pub = self.bus.publisher(topics.USER_MASK)
        self.event_pub = self.bus.publisher(topics.STATIC_POSE_EVENT)
        self.pose_pub = self.bus.publisher(topics.STATIC_POSE)
        self.bg_req_pub = self.bus.publisher(topics.BACKGROUND_REQUEST)
        self.bus.subscribe(topics.BACKGROUND_FRAME, self.on_background)
        self.bus.subscribe(topics.RGBD_FRAME, self.on_frame, latest=False if s.reliable else None)
        if s.learn_background_s <= 0:
            self.request_background()
            self.every(2.0, self._retry_background, name="background-request")
        if s.debug_images is not None:
            Path(s.debug_images).mkdir(parents=True, exist_ok=True)

    # --- background ----------------------------------------------------------------------
    def request_background(self) -> None:
        self._bg_request_id = uuid.uuid4().hex[:12]
        self._bg_frames.clear()
        self._bg_total = 0
        self.bg_req_pub.put(
            BackgroundRequest(
                request_id=self._bg_request_id,
                count=self.settings.background_frames,
                requester=self.health.instance,
            )
        )

    def _retry_background(self) -> None:
        with self._lock:
            have = self._background is not None and (
                self.pipeline is None or self.pipeline.has_background
            )
        if not have:
            self.request_background()

    def _check_background(self, msg: BackgroundFrame) -> np.ndarray:
        """The frame's depth, or MessageRejected: bounded in index, count, size, one shape."""
        s = self.settings
        where = f"background frame {msg.index} of {msg.total}"
        if msg.total > s.background_frames or msg.index >= msg.total:
            raise MessageRejected(f"{where}: we asked for {s.background_frames}")
        if self._bg_total and msg.total != self._bg_total:
            raise MessageRejected(f"{where}: earlier frames of this request said {self._bg_total}")
        shape = (msg.intrinsics.height, msg.intrinsics.width)
        first = next(iter(self._bg_frames.values()), None)
        expected = first.shape if first is not None else self._shape
        if expected is not None and shape != expected:
            raise MessageRejected(
                f"{where}: {shape[1]}x{shape[0]}, expected {expected[1]}x{expected[0]}"
            )
        try:
            return decode_depth(msg.depth, msg.depth_codec, shape, max_pixels=s.max_frame_pixels)
        except ValueError as exc:
            raise MessageRejected(f"{where}: {exc}") from None

    def on_background(self, msg: BackgroundFrame) -> None:
        if msg.request_id != self._bg_request_id:  # another requester's, or an old request's
            self.health.increment("background_other_request")
            return
        try:
            depth = self._check_background(msg)
        except MessageRejected:
            self.health.increment("background_rejected")
            raise
        self._bg_total = msg.total
        self._bg_frames[msg.index] = depth  # a repeated index replaces: never more than total
        if len(self._bg_frames) < msg.total:
            return
        frames = [self._bg_frames[i] for i in sorted(self._bg_frames)]
        self._bg_frames.clear()
        with self._lock:
            # kept until the first frame tells the pipeline its frame rate (same as offline)
            self._background = frames
            if self.pipeline is not None and self._shape == frames[0].shape:
                with self.health.stage("background"):
                    self.pipeline.set_background(frames)
        self.health.increment("backgrounds")
        self.health.set_counter("background_frames", len(frames))
        self.log.info("background of %d empty-scene frames received", len(frames))

    # --- frames ----------------------------------------------------------------------------
    def _segmenter(self):
        if self.settings.segmenter == "paper":
            return make_segmenter("paper", adaptive_skin=self.settings.adaptive_skin)
        return make_segmenter("learned")

    def _ensure_pipeline(self, intr, gravity, fps: float) -> None:
        shape = (intr.height, intr.width)
        if self.pipeline is not None and self._shape == shape:
            return
        if self.pipeline is not None:
            self.log.warning("resolution changed to %s: new pipeline, background needed", shape)
        self.pipeline = PerceptionPipeline(
            {
                "width": intr.width,
                "height": intr.height,
                "fx": intr.fx,
                "fy": intr.fy,
                "cx": intr.cx,
                "cy": intr.cy,
            },
            fps=fps,
            gravity=None if gravity is None else np.asarray(gravity, dtype=float),
            learn_background_s=self.settings.learn_background_s,
            segmenter=self._segmenter(),
        )
        self._shape = shape
        if self._background is not None and self._background[0].shape == shape:
            with self.health.stage("background"):
                self.pipeline.set_background(self._background)
        elif self.settings.learn_background_s <= 0:
            self._background = None
            self.request_background()  # a new resolution needs a new empty-scene model

    def _resolution_confirmed(self, shape: tuple[int, int]) -> bool:
        """Whether a frame of ``shape`` may be processed (call with the lock held)."""
        if self._shape is None or shape == self._shape:
            self._new_shape, self._new_shape_frames = None, 0
            return True
        if shape != self._new_shape:
            self._new_shape, self._new_shape_frames = shape, 0
        self._new_shape_frames += 1
        if self._new_shape_frames >= self.settings.resolution_confirm_frames:
            self._new_shape, self._new_shape_frames = None, 0
            return True
        return False

    def on_frame(self, frame: RgbdFrame) -> None:
        t0 = time.perf_counter()
        try:
            color, depth = decode_frame(frame, max_pixels=self.settings.max_frame_pixels)
        except ValueError as exc:
            raise MessageRejected(str(exc)) from None
        decode_ms = (time.perf_counter() - t0) * 1e3
        with self._lock:
            if not self._resolution_confirmed(depth.shape):
                self.health.increment("frames_other_resolution")
                raise MessageRejected(
                    f"frame {frame.frame_index}: {depth.shape[1]}x{depth.shape[0]}, the stream "
                    f"is {self._shape[1]}x{self._shape[0]} ({self._new_shape_frames} of "
                    f"{self.settings.resolution_confirm_frames} in a row to switch)"
                )
            self._ensure_pipeline(frame.intrinsics, frame.gravity, frame.fps)
            res = self.pipeline.process(
                color, depth, frame_index=frame.frame_index, time_s=frame.stream_time_s
            )
        res.timings_ms = {"decode": decode_ms, **res.timings_ms}
        self.health.record_stages(res.timings_ms)
        self.health.set_state("ok" if res.state in ("ok", "no_user") else "degraded", res.state)
        self.health.increment("frames")
        for ev in res.events:
            self._in_pose = ev.kind == "start"
            self.event_pub.put(
                StaticPoseEvent(
                    event=ev.kind,
                    pose_id=ev.pose_id,
                    start_frame=ev.start_frame,
                    end_frame=ev.end_frame,
                    frame_index=frame.frame_index,
                    stream_time_s=frame.stream_time_s,
                    capture_time_s=frame.capture_time_s,
                )
            )
        if res.static_pose is not None:
            self.pose_pub.put(to_static_pose(frame, res.static_pose))
        self.parts_pub.put(to_frame_parts(frame, res, self._in_pose))
        self._publish_mask(frame, res)
        if self.settings.debug_images is not None and (
            res.static_pose is not None or frame.frame_index % 30 == 0
        ):
            from .debug_images import write_debug_image

            write_debug_image(
                Path(self.settings.debug_images) / f"{frame.frame_index:06d}.png",
                color,
                res,
                self.pipeline.intrinsics,
            )

    def _publish_mask(self, frame: RgbdFrame, res: FrameResult) -> None:
        rate = self.settings.mask_rate_hz
        now = time.monotonic()
        if rate <= 0 or res.user_mask is None or now - self._last_mask_t < 1.0 / rate:
            return
        self._last_mask_t = now
        scale = self.settings.mask_scale
        small = cv2.resize(
            res.user_mask.astype(np.uint8) * 255,
            None,
            fx=scale,
            fy=scale,
            interpolation=cv2.INTER_NEAREST,
        )
        ok, png = cv2.imencode(".png", small)
        if ok:
            self.mask_pub.put(
                UserMask(
                    frame_index=frame.frame_index,
                    stream_time_s=frame.stream_time_s,
                    width=small.shape[1],
                    height=small.shape[0],
                    scale=scale,
                    mask=png.tobytes(),
                )
            )


def main(argv: list[str] | None = None) -> int:
    return run_service(PerceptionService, argv)
