"""Messages published by the perception service."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from .base import FrameIndex, Message, StreamTime, Struct, Vec3, WallTime
from .vocab import PARTS, Part

PerceptionState = Literal[
    "ok",
    "no_background",
    "learning_background",
    "no_user",
    "empty_depth",
    "bad_resolution",
    "user_partial",
    "decode_error",
]


class BBox(Struct):
    """Axis-aligned box in pixels, inclusive-exclusive: x0 <= x < x1, y0 <= y < y1."""

    x0: int = Field(ge=0)
    y0: int = Field(ge=0)
    x1: int = Field(ge=0)
    y1: int = Field(ge=0)

    @model_validator(mode="after")
    def _ordered(self) -> "BBox":
        if self.x1 < self.x0 or self.y1 < self.y0:
            raise ValueError("bbox corners out of order")
        return self


class Person(Struct):
    """A person found in the depth image."""

    bbox: BBox
    centroid: Vec3 = Field(description="centroid of the person's points, metres, camera frame")
    distance_m: float = Field(ge=0, description="distance of the centroid from the camera, m")
    n_pixels: int = Field(ge=0)
    is_user: bool = Field(description="the closest person: the one the robot interacts with")


class FrameParts(Message):
    """Per-frame perception output: persons, the user and the seven part boxes."""

    kind: Literal["perception.frame_parts.v1"] = "perception.frame_parts.v1"
    frame_index: FrameIndex
    stream_time_s: StreamTime
    capture_time_s: WallTime = Field(description="capture time of the source frame (latency)")
    state: PerceptionState
    persons: list[Person] = Field(default_factory=list, max_length=32)
    user: int | None = Field(None, description="index into persons of the user")
    parts: dict[Part, BBox] = Field(default_factory=dict, description="boxes of the found parts")
    in_static_pose: bool = False
    timings_ms: dict[str, float] = Field(default_factory=dict, description="stage -> ms")


class UserMask(Message):
    """The user's silhouette for the operator's view (PNG, possibly downscaled)."""

    kind: Literal["perception.user_mask.v1"] = "perception.user_mask.v1"
    frame_index: FrameIndex
    stream_time_s: StreamTime
    codec: Literal["png"] = "png"
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    scale: float = Field(1.0, gt=0, le=1, description="mask pixels per source pixel")
    mask: bytes = Field(description="PNG 8-bit, 255 = user")


class Ellipsoid(Struct):
    """One body part of the ellipsoid model (camera frame, metres)."""

    part: Part
    center: Vec3 = Field(description="centre, metres, camera frame")
    axes: Vec3 = Field(description="semi-axis lengths a, b, c, metres")
    rotation: tuple[float, float, float, float, float, float, float, float, float] = Field(
        description="3x3 rotation, row-major; its COLUMNS are the axis directions of a, b, c"
    )
    n_points: int = Field(0, ge=0, description="3-D points the fit used")
    estimated: bool = Field(False, description="occluded: estimated from last fit and neighbours")


#: A probability in [0, 1]; NaN and infinities are refused.
Probability = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
_Spread = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]


class HoldSpread(Struct):
    """Standard deviation of each Table I measurement over the hold's kept frames (deg, m)."""

    lower_trunk_deg: _Spread
    upper_trunk_deg: _Spread
    lean_toward_deg: _Spread
    lean_side_deg: _Spread
    arms_m: _Spread
    n_frames: int = Field(ge=0, description="kept frames the spreads were measured over")


class StaticPose(Message):
    """A declared static pose (held >= 4 s) with its seven-ellipsoid reverse-tree model, the
    spread of its measurements over the hold and the probability of the level it reads.

    v2 (v1 + spread, confidence): a v1 reader refuses the new fields (strict models)."""

    kind: Literal["perception.static_pose.v2"] = "perception.static_pose.v2"
    pose_id: int = Field(ge=0)
    start_frame: FrameIndex = Field(description="frame at which the stillness began")
    declared_frame: FrameIndex = Field(description="frame at which the pose was declared")
    end_frame: FrameIndex | None = Field(None, description="last still frame, once it ended")
    start_time_s: StreamTime
    declared_time_s: StreamTime
    capture_time_s: WallTime = Field(description="capture time of the declaring frame")
    ellipsoids: list[Ellipsoid] = Field(min_length=7, max_length=7)
    gravity: Vec3 = Field(description="unit 'down' vector used, camera frame")
    spread: HoldSpread | None = Field(None, description="the measurements' spread over the hold")
    confidence: Probability | None = Field(
        None, description="probability of the level this model reads (services.nisa.confidence)"
    )

    @model_validator(mode="after")
    def _all_parts(self) -> "StaticPose":
        if sorted(e.part for e in self.ellipsoids) != sorted(PARTS):
            raise ValueError("ellipsoids must hold each of the seven parts once")
        if self.declared_frame < self.start_frame:
            raise ValueError("declared_frame before start_frame")
        return self

    def ellipsoid(self, part: str) -> Ellipsoid:
        """The ellipsoid of ``part``."""
        for e in self.ellipsoids:
            if e.part == part:
                return e
        raise KeyError(part)


class StaticPoseEvent(Message):
    """Start (declared) or end of a static pose."""

    kind: Literal["perception.static_pose_event.v1"] = "perception.static_pose_event.v1"
    event: Literal["start", "end"]
    pose_id: int = Field(ge=0)
    start_frame: FrameIndex
    end_frame: FrameIndex | None = None
    frame_index: FrameIndex = Field(description="frame at which the event was detected")
    stream_time_s: StreamTime
    capture_time_s: WallTime
