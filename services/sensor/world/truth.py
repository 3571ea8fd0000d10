"""Ground truth of a rendered frame: Table I components by the spec's rules, Table III level.

Measured on the rendered primitives in the camera frame (metres), with the true "down" vector:
- trunk angle: horizontal angle between the trunk primitive's frontal axis and the line of
  sight from that primitive's centre to the camera; T < 3 deg, N 3..15 deg, A > 15 deg;
- lean: HipCenter -> ShoulderCenter joint vector against vertical; tilt toward the camera
  (horizontal line of sight from the hip centre) and sideways (+ = person's own left); a tilt
  must exceed 10 deg, the larger wins;
- arms: mean camera distance of the two forearm capsules' centres minus the upper trunk
  centre's: below -0.08 m T, above +0.08 m A, otherwise N.

This is an independent reference: it does not import the perception or nisa measuring code,
only the rules: the Table I thresholds and the Table III mapping (schemas.rules).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields

import numpy as np

from schemas.rules import ARMS_MARGIN_M, LEAN_MIN_DEG, NEUTRAL_MAX_DEG, TOWARD_MAX_DEG, level_of


@dataclass(frozen=True)
class PoseTruth:
    """Components, level and the measured values of one frame.

    Signed angles (degrees): trunk angles are right-handed about "up" from the line of sight
    to the frontal axis; lean_toward_deg > 0 toward the camera, lean_side_deg > 0 toward the
    person's left. arms_offset_m < 0: forearms nearer than the upper trunk. user_distance_m:
    camera to upper trunk centre."""

    lower_trunk: str
    upper_trunk: str
    lean: str
    arms: str
    level: str
    finer: int
    lower_trunk_angle_deg: float
    upper_trunk_angle_deg: float
    lean_toward_deg: float
    lean_side_deg: float
    arms_offset_m: float
    user_distance_m: float

    def as_dict(self) -> dict:
        return asdict(self)


def _h(v: np.ndarray, down: np.ndarray) -> np.ndarray:
    return v - down * float(v @ down)


def signed_trunk_angle(front: np.ndarray, centre: np.ndarray, down: np.ndarray) -> float:
    """Signed horizontal angle (deg) from the line of sight (centre -> camera) to `front`."""
    f = _h(front, down)
    s = _h(-centre, down)
    up = -down
    return math.degrees(math.atan2(float(up @ np.cross(s, f)), float(s @ f)))


def lean_angles(hip: np.ndarray, shoulder: np.ndarray, down: np.ndarray, facing: np.ndarray):
    """(toward_deg, side_deg) of the hip -> shoulder vector; see module docstring."""
    up = -down
    v = shoulder - hip
    t = _h(-hip, down)
    t /= np.linalg.norm(t)
    side = np.cross(up, t)
    if float(_h(facing, down) @ t) < 0:
        side = -side
    hgt = float(v @ up)
    return math.degrees(math.atan2(float(v @ t), hgt)), math.degrees(
        math.atan2(float(v @ side), hgt)
    )


def trunk_class(angle_deg: float) -> str:
    a = abs(angle_deg)
    return "T" if a < TOWARD_MAX_DEG else ("N" if a <= NEUTRAL_MAX_DEG else "A")


def lean_class(toward: float, side: float) -> str:
    if max(abs(toward), abs(side)) <= LEAN_MIN_DEG:
        return "upright"
    if abs(toward) >= abs(side):
        return "forward" if toward > 0 else "back"
    return "left" if side > 0 else "right"


def arms_class(offset_m: float) -> str:
    return "T" if offset_m < -ARMS_MARGIN_M else ("A" if offset_m > ARMS_MARGIN_M else "N")


def measure(prims: dict, joints: dict, gravity: np.ndarray) -> PoseTruth:
    """Truth from camera-frame primitives (name -> Primitive) and joints (name -> (3,))."""
    down = np.asarray(gravity, float) / np.linalg.norm(gravity)
    lo, up_t = prims["lower_trunk"], prims["upper_trunk"]
    la = signed_trunk_angle(lo.rotation[:, 2], lo.centre, down)
    ua = signed_trunk_angle(up_t.rotation[:, 2], up_t.centre, down)
    tw, sw = lean_angles(joints["HipCenter"], joints["ShoulderCenter"], down, lo.rotation[:, 2])
    fa = [prims["left_lower_arm"].centre, prims["right_lower_arm"].centre]
    d_ut = float(np.linalg.norm(up_t.centre))
    off = float(np.mean([np.linalg.norm(c) for c in fa])) - d_ut
    comp = (trunk_class(la), trunk_class(ua), lean_class(tw, sw), arms_class(off))
    level, finer = level_of(*comp)
    return PoseTruth(*comp, level, int(finer), la, ua, tw, sw, off, d_ut)


def margins(t: PoseTruth) -> dict[str, float]:
    """Distance of each measured value from its nearest class threshold (deg or m)."""

    def tm(a):
        a = abs(a)
        return min(abs(a - TOWARD_MAX_DEG), abs(a - NEUTRAL_MAX_DEG))

    tw, sw = abs(t.lean_toward_deg), abs(t.lean_side_deg)
    lm = min(abs(tw - LEAN_MIN_DEG), abs(sw - LEAN_MIN_DEG))
    if max(tw, sw) > LEAN_MIN_DEG:  # the "larger tilt wins" boundary counts too
        lm = min(lm, abs(tw - sw))
    return {
        "lower": tm(t.lower_trunk_angle_deg),
        "upper": tm(t.upper_trunk_angle_deg),
        "lean": lm,
        "arms": abs(abs(t.arms_offset_m) - ARMS_MARGIN_M),
    }


@dataclass(frozen=True)
class LabelMargins:
    """How far a hold's true measures must sit from every class threshold.

    toward_deg: trunk angles from 3 deg; neutral_deg: from 15 deg; lean_deg: each tilt from 10
    deg, and the larger tilt ahead of the other by this much when both pass 10; arms_m: the
    arms offset from +-0.08 m."""

    toward_deg: float = 1.0
    neutral_deg: float = 1.0
    lean_deg: float = 1.0
    arms_m: float = 0.012

    def __post_init__(self) -> None:
        for f in fields(self):
            v = getattr(self, f.name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"{f.name} must be a finite number >= 0, got {v!r}")


#: The sampler's default: a hair's breadth, enough that the sway never flips a class.
SWAY_MARGINS = LabelMargins()
#: Distinctions a human coder makes (`accessibot generate --label-margin`).
CODER_MARGINS = LabelMargins(toward_deg=1.5, neutral_deg=3.0, lean_deg=4.0, arms_m=0.03)


def clears(t: PoseTruth, m: LabelMargins) -> bool:
    """Whether every measured value of `t` is at least `m` away from its thresholds."""
    for a in (abs(t.lower_trunk_angle_deg), abs(t.upper_trunk_angle_deg)):
        if abs(a - TOWARD_MAX_DEG) < m.toward_deg or abs(a - NEUTRAL_MAX_DEG) < m.neutral_deg:
            return False
    tw, sw = abs(t.lean_toward_deg), abs(t.lean_side_deg)
    if min(abs(tw - LEAN_MIN_DEG), abs(sw - LEAN_MIN_DEG)) < m.lean_deg:
        return False
    if max(tw, sw) > LEAN_MIN_DEG and abs(tw - sw) < m.lean_deg:
        return False
    return abs(abs(t.arms_offset_m) - ARMS_MARGIN_M) >= m.arms_m
