"""Messages published by the nisa service."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from .base import FrameIndex, Message, StreamTime, Struct, WallTime
from .perception import HoldSpread, Probability
from .rules import ARMS_MARGIN_M, FINER_RANGE, LEAN_MIN_DEG, NEUTRAL_MAX_DEG, TOWARD_MAX_DEG
from .vocab import Lean, Level, Method, Orientation


class PoseComponents(Struct):
    """Trunk orientations, lean and arms with the measurements that explain them (Table I).

    Its fields are named by schemas.rules: COMPONENTS, MEASURES, and each of MARGINS as
    `<component>_margin_<unit>`."""

    lower_trunk: Orientation
    upper_trunk: Orientation
    lean: Lean
    arms: Orientation
    lower_trunk_angle_deg: float = Field(
        ge=0, le=180, description="|horizontal angle| lower-trunk normal vs line of sight, deg"
    )
    upper_trunk_angle_deg: float = Field(ge=0, le=180)
    lean_toward_deg: float = Field(
        description="hip->shoulder tilt toward the camera, deg (+ toward)"
    )
    lean_side_deg: float = Field(description="sideways tilt, deg (+ person's own left)")
    arms_offset_m: float = Field(
        description="mean forearm distance minus upper trunk's, m (- nearer)"
    )
    lower_trunk_margin_deg: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description=f"distance to the nearer of {TOWARD_MAX_DEG:g} and {NEUTRAL_MAX_DEG:g} deg",
    )
    upper_trunk_margin_deg: float | None = Field(None, ge=0, allow_inf_nan=False)
    lean_margin_deg: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description=f"distance to the {LEAN_MIN_DEG:g} deg tilt or, leaning, to the toward = "
        "sideways diagonal",
    )
    arms_margin_m: float | None = Field(
        None,
        ge=0,
        allow_inf_nan=False,
        description=f"distance to -{ARMS_MARGIN_M:g} or +{ARMS_MARGIN_M:g} m",
    )
    spread: HoldSpread | None = Field(None, description="the measurements' spread over the hold")


class AccessibilityLevel(Message):
    """NISA position accessibility of the user for one static pose (Table III), and how sure
    it is.

    v2 (v1 + confidence, components' margins and spread): a v1 reader refuses the new fields."""

    kind: Literal["nisa.level.v2"] = "nisa.level.v2"
    level: Level
    finer: int = Field(ge=1, le=12, description="finer scale, 1 least to 12 most accessible")
    components: PoseComponents
    method: Method
    pose_id: int = Field(ge=0, description="the static pose it came from")
    start_frame: FrameIndex
    end_frame: FrameIndex | None = None
    stream_time_s: StreamTime = Field(description="stream time of the declaring frame")
    capture_time_s: WallTime = Field(description="capture time of the declaring frame (latency)")
    confidence: Probability | None = Field(
        None,
        description="probability of `level` (services.nisa.confidence); None: unknown "
        "(the skeleton baseline)",
    )

    @model_validator(mode="after")
    def _finer_in_level(self) -> "AccessibilityLevel":
        if self.finer not in FINER_RANGE[self.level]:
            raise ValueError(f"finer {self.finer} not within level {self.level}")
        return self
