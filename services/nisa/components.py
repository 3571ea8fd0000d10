"""Static-pose components (paper Table I) from the seven-ellipsoid body model, for nisa.

The rules (thresholds and classifiers) live in schemas.rules and the measuring (the measures
of the ellipsoid model and the helpers the skeleton baseline shares) in
services.geometry.measures; this module re-exports both, so the nisa API keeps its names, and
adds the wire form of the components (`to_message`).
"""

from __future__ import annotations

from schemas import PoseComponents as WireComponents
from schemas.rules import (
    ARMS_MARGIN_M,
    LEAN_MIN_DEG,
    NEUTRAL_MAX_DEG,
    TOWARD_MAX_DEG,
    classify_arms,
    classify_lean,
    classify_trunk,
)
from services.geometry.measures import (
    PoseComponents,
    arms_offset_m,
    classify_components,
    forward_from_left,
    horizontal,
    lean_angles_deg,
    pose_components,
    trunk_angle_deg,
    unit_down,
    vec3,
)

__all__ = [
    "ARMS_MARGIN_M",
    "LEAN_MIN_DEG",
    "NEUTRAL_MAX_DEG",
    "TOWARD_MAX_DEG",
    "PoseComponents",
    "arms_offset_m",
    "classify_arms",
    "classify_components",
    "classify_lean",
    "classify_trunk",
    "forward_from_left",
    "horizontal",
    "lean_angles_deg",
    "pose_components",
    "to_message",
    "trunk_angle_deg",
    "unit_down",
    "vec3",
]


def to_message(c: PoseComponents) -> WireComponents:
    """The wire model (schemas.PoseComponents) of pure-code components; angles as absolute
    values in 0..180 deg, as the message defines them."""
    return WireComponents(
        lower_trunk=c.lower_trunk,
        upper_trunk=c.upper_trunk,
        lean=c.lean,
        arms=c.arms,
        lower_trunk_angle_deg=float(min(180.0, abs(c.lower_trunk_angle_deg))),
        upper_trunk_angle_deg=float(min(180.0, abs(c.upper_trunk_angle_deg))),
        lean_toward_deg=float(c.lean_toward_deg),
        lean_side_deg=float(c.lean_side_deg),
        arms_offset_m=float(c.arms_offset_m),
    )
