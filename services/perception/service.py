"""The perception service: RGB-D frames in, persons, part boxes and static poses out.

Reads  sensor/rgbd (RgbdFrame, latest-only; every frame with --reliable)
       sensor/background (BackgroundFrame), answers to our perception/background_request
Writes perception/parts (FrameParts) every processed frame, perception/mask (UserMask, a few Hz),
       perception/static_pose_event (start/end), perception/static_pose (StaticPose, latched),
       perception/background_request (BackgroundRequest) until a background model exists.
A frame's events, part boxes and mask go out after the pipeline's process_parts, its static
pose after process_hold (the hold model), so that no frame's parts wait for the hold stage.
The algorithm is services.perception.pipeline; this module only wires it to the bus (the
conversions to and from messages are messages.py).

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
    RgbdFrame,
    StaticPoseEvent,
    UserMask,
    topics,
)
from services.runtime import Service, ServiceSettings, run_service
from services.runtime.bus import MessageRejected
from services.sensor.codecs import decode_depth

from .messages import decode_frame, to_frame_parts, to_static_pose
from .pipeline import FrameResult, PerceptionPipeline
from .segmenters import SegmenterName, make_segmenter

__all__ = [
    "PerceptionService",
    "PerceptionSettings",
    "decode_frame",
    "main",
    "to_frame_parts",
    "to_static_pose",
]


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
    floor_foreground: bool = Field(
        False,
        description="until the sensor sends an empty scene, find the persons above the floor "
        "instead of reading no frame (a recording or camera without background frames)",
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
            floor_foreground=self.settings.floor_foreground,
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
            res = self.pipeline.process_parts(
                color, depth, frame_index=frame.frame_index, time_s=frame.stream_time_s
            )
            res.timings_ms = {"decode": decode_ms, **res.timings_ms}
            declaring = any(ev.kind == "start" for ev in res.events)
            if declaring:
                # The frame that declares a pose is on the pose -> level path: its model goes
                # out right after its start event, and its part boxes after the model.
                self.pipeline.process_hold(res)
                self._publish_events(frame, res)
                if res.static_pose is not None:
                    self.pose_pub.put(to_static_pose(frame, res.static_pose))
                self._publish_parts(frame, res)
            else:
                # Any other frame's part boxes go out before the hold stage, which a kept
                # frame's latency then no longer includes; the lock stays held, as the pipeline
                # takes one frame at a time, and the hold stage runs even if publishing fails
                # (the pipeline waits for it).
                try:
                    self._publish_events(frame, res)
                    self._publish_parts(frame, res)
                finally:
                    self.pipeline.process_hold(res)
        self.health.record_stages(res.timings_ms)
        self.health.set_state("ok" if res.state in ("ok", "no_user") else "degraded", res.state)
        self.health.increment("frames")
        if res.static_pose is not None and not declaring:  # a refit
            self.pose_pub.put(to_static_pose(frame, res.static_pose))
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

    def _publish_events(self, frame: RgbdFrame, res: FrameResult) -> None:
        """The frame's static-pose events; a start event comes before its frame's parts, so
        they say in pose."""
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

    def _publish_parts(self, frame: RgbdFrame, res: FrameResult) -> None:
        """The frame's part boxes (their timings: the stages run so far) and the user mask."""
        self.parts_pub.put(to_frame_parts(frame, res, self._in_pose))
        self._publish_mask(frame, res)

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
