"""Skeleton baseline (paper IV.B): Table I components from Kinect v1 joints.

Upper trunk = plane through ShoulderLeft, ShoulderRight and Spine; lower trunk = plane through
HipLeft, HipRight and HipCenter. Each plane's normal is measured against the line of sight from
the plane's centroid exactly as the ellipsoid method's (trunk_angle_deg of
services.geometry.measures), the lean from HipCenter -> ShoulderCenter, the arms from the
forearm centres (elbow-wrist midpoints) against the upper trunk centroid; then the same
classifiers and the same NISA scale (schemas.rules).

Joints are in the camera frame (metres), Left/Right the person's own, so the skeleton's planes
have a known front: normal = (left - right) x (up along the trunk).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from services.geometry.measures import (
    PoseComponents,
    arms_offset_m,
    classify_components,
    forward_from_left,
    horizontal,
    lean_angles_deg,
    trunk_angle_deg,
    unit_down,
    vec3,
)

#: Joints the baseline reads.
SKELETON_JOINTS: tuple[str, ...] = (
    "HipCenter",
    "Spine",
    "ShoulderCenter",
    "ShoulderLeft",
    "ShoulderRight",
    "ElbowLeft",
    "ElbowRight",
    "WristLeft",
    "WristRight",
    "HipLeft",
    "HipRight",
)


def _plane_normal(
    left: np.ndarray, right: np.ndarray, third: np.ndarray, down: np.ndarray, *, min_rise_m: float
) -> np.ndarray:
    """Frontal normal of the plane through a left point, a right point and a mid-line joint.

    The in-plane "up" is the mid-line joint's offset from the left-right midpoint, flipped to
    point up. When that offset is shorter than `min_rise_m` the three points are nearly
    collinear and the plane is undefined: the normal is then the horizontal perpendicular of
    the left-right line.
    """
    across = left - right
    rise = third - 0.5 * (left + right)
    rise = rise - (float(rise @ across) / max(float(across @ across), 1e-12)) * across
    if float(np.linalg.norm(rise)) < min_rise_m:
        return forward_from_left(across, down)
    if float(rise @ down) > 0:
        rise = -rise
    normal = np.cross(across, rise)
    if float(np.linalg.norm(horizontal(normal, down))) < 1e-9:
        return forward_from_left(across, down)
    return normal / float(np.linalg.norm(normal))


def skeleton_components(
    joints: Mapping[str, Any],
    *,
    gravity: Any,
    camera_origin: Any = (0.0, 0.0, 0.0),
    min_rise_m: float = 0.02,
) -> PoseComponents:
    """Table I components from one skeleton.

    Parameters
    ----------
    joints : mapping Kinect v1 joint name -> (3,) position, metres, camera frame
        (needs SKELETON_JOINTS).
    gravity : (3,) "down" in the camera frame.
    camera_origin : (3,) camera position, metres.
    min_rise_m : least distance of Spine (HipCenter) from the shoulder (hip) line for the
        three joints to define a plane.
    """
    missing = [j for j in SKELETON_JOINTS if j not in joints]
    if missing:
        raise ValueError(f"joints lacks {', '.join(missing)}")
    p = {j: vec3(j, joints[j]) for j in SKELETON_JOINTS}
    down = unit_down(gravity)
    origin = vec3("camera_origin", camera_origin)

    upper_n = _plane_normal(
        p["ShoulderLeft"], p["ShoulderRight"], p["Spine"], down, min_rise_m=min_rise_m
    )
    lower_n = _plane_normal(
        p["HipLeft"], p["HipRight"], p["HipCenter"], down, min_rise_m=min_rise_m
    )
    upper_c = (p["ShoulderLeft"] + p["ShoulderRight"] + p["Spine"]) / 3.0
    lower_c = (p["HipLeft"] + p["HipRight"] + p["HipCenter"]) / 3.0
    toward, side = lean_angles_deg(
        p["HipCenter"], p["ShoulderCenter"], gravity=down, facing=upper_n, camera_origin=origin
    )
    forearms = [
        0.5 * (p["ElbowLeft"] + p["WristLeft"]),
        0.5 * (p["ElbowRight"] + p["WristRight"]),
    ]
    return classify_components(
        lower_trunk_angle_deg=trunk_angle_deg(lower_n, lower_c, gravity=down, camera_origin=origin),
        upper_trunk_angle_deg=trunk_angle_deg(upper_n, upper_c, gravity=down, camera_origin=origin),
        lean_toward_deg=toward,
        lean_side_deg=side,
        arms_offset_m=arms_offset_m(forearms, upper_c, origin),
    )
