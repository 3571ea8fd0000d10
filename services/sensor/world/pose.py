"""Posing one person: pose parameters -> joints (Kinect v1 names) and world-frame primitives.

World frame: origin on the floor under the camera, X right, Y down (gravity +Y), Z forward
horizontally, metres. The person's body frame: x = own left, y = up, z = front (right-handed).

- the lower trunk's heading is `lower_yaw_deg` away from the horizontal line of sight from the
  hip centre to the camera (right-handed rotation about "up"),
- lean is a rotation of both trunks about the hip centre (forward about the left axis,
  sideways about the front axis), legs stay vertical,
- the upper trunk turns by `twist_deg` about the lower trunk's axis at the waist,
- the head turns and nods on the neck, arms follow their IK states (world/arms.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .arms import head_frame_local, shoulder_local, solve_elbow
from .body import BodyShape
from .primitives import Primitive, make_capsule, make_ellipsoid
from .wardrobe import dressed, wardrobe_primitives

UP = np.array([0.0, -1.0, 0.0])

#: (part label, surface) pairs of a person's materials, in material order.
SURFACES: tuple[tuple[str, str], ...] = (
    ("head", "skin"),
    ("hair", "hair"),
    ("neck", "skin"),
    ("upper_trunk", "shirt"),
    ("lower_trunk", "shirt"),
    ("lower_trunk", "trousers"),
    ("left_upper_arm", "shirt"),
    ("left_upper_arm", "skin"),
    ("left_lower_arm", "skin"),
    ("right_upper_arm", "shirt"),
    ("right_upper_arm", "skin"),
    ("right_lower_arm", "skin"),
    ("left_hand", "skin"),
    ("right_hand", "skin"),
    ("legs", "trousers"),
    ("legs", "shoes"),
    # the varied worlds' wardrobe (world.wardrobe); clothing is labelled as the part it covers
    ("upper_trunk", "jacket"),
    ("lower_trunk", "jacket"),
    ("left_upper_arm", "jacket"),
    ("right_upper_arm", "jacket"),
    ("lower_trunk", "skirt"),
    ("legs", "skirt"),
)


@dataclass
class PoseState:
    """Numeric pose of one frame (degrees, metres); arms (2, 3, 3) from world.arms."""

    lower_yaw_deg: float = 0.0
    twist_deg: float = 0.0
    lean_forward_deg: float = 0.0
    lean_side_deg: float = 0.0
    head_yaw_deg: float = 0.0
    head_pitch_deg: float = 0.0
    x: float = 0.0  # world X of the hip centre
    z: float = 1.5  # world Z of the hip centre
    leg_swing_deg: float = 0.0
    arms: np.ndarray = field(default_factory=lambda: np.zeros((2, 3, 3)))

    _SCALARS = (
        "lower_yaw_deg",
        "twist_deg",
        "lean_forward_deg",
        "lean_side_deg",
        "head_yaw_deg",
        "head_pitch_deg",
        "x",
        "z",
        "leg_swing_deg",
    )

    def lerp(self, other: PoseState, w: float) -> PoseState:
        vals = {k: (1 - w) * getattr(self, k) + w * getattr(other, k) for k in self._SCALARS}
        return PoseState(**vals, arms=(1 - w) * self.arms + w * other.arms)


@dataclass
class PosedBody:
    """A posed person in the world frame: Kinect joints (name -> (3,)) and primitives."""

    joints: dict[str, np.ndarray]
    primitives: list[Primitive]
    lower_rot: np.ndarray  # (3, 3) columns: left, up, front of the lower trunk
    upper_rot: np.ndarray


def rot_axis(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Right-handed rotation matrix (3, 3) about a unit `axis`."""
    k = np.asarray(axis, float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * kx + (1 - math.cos(angle_rad)) * (kx @ kx)


def heading_frame(hip: np.ndarray, camera: np.ndarray, yaw_deg: float) -> np.ndarray:
    """Body frame (3, 3) [left, up, front] whose front is `yaw_deg` from the line of sight."""
    los = camera - hip
    los = los - UP * float(los @ UP)
    los /= np.linalg.norm(los)
    front = rot_axis(UP, math.radians(yaw_deg)) @ los
    left = np.cross(UP, front)
    return np.stack([left, UP, front], axis=1)


def pose_body(
    body: BodyShape, st: PoseState, camera_world: np.ndarray, materials: dict[tuple[str, str], int]
) -> PosedBody:
    """Joints and primitives (world frame) of `body` in pose `st`.

    camera_world : (3,) camera centre in the world frame (for the line of sight).
    materials : (part label, surface) -> material index, see SURFACES.
    """
    b = body
    m = materials
    hip = np.array([st.x, -b.hip_height, st.z])
    bh = heading_frame(hip, camera_world, st.lower_yaw_deg)
    lean = rot_axis(np.array([1.0, 0, 0]), math.radians(st.lean_forward_deg)) @ rot_axis(
        np.array([0, 0, 1.0]), -math.radians(st.lean_side_deg)
    )
    bl = bh @ lean
    tw = math.radians(st.twist_deg)
    bu = bl @ np.array(
        [[math.cos(tw), 0, math.sin(tw)], [0, 1, 0], [-math.sin(tw), 0, math.cos(tw)]]
    )
    up_l, up_u = bl[:, 1], bu[:, 1]
    waist = hip + up_l * b.lower_trunk_length

    def to_w(p_local):  # upper trunk local -> world
        return waist + bu @ p_local

    sc = to_w(np.array([0.0, b.upper_trunk_length, 0.0]))
    hc_l, hr_l = head_frame_local(b, st.head_yaw_deg, st.head_pitch_deg)
    head_c, head_r = to_w(hc_l), bu @ hr_l
    neck_top = to_w(np.array([0.0, b.upper_trunk_length + b.neck_length, 0.0]))
    prims: list[Primitive] = []
    j: dict[str, np.ndarray] = {
        "HipCenter": hip,
        "Spine": waist,
        "ShoulderCenter": sc,
        "Head": head_c,
    }

    cap = 0.08
    tuck = 0.8 if b.shirt_tucked else 0.35
    baggy = 1.0 + b.loose  # loose clothes: the trunks' cross-sections grow, the joints stay
    below = m["lower_trunk", "skirt"] if b.skirt_length > 0 else m["lower_trunk", "trousers"]
    prims.append(
        make_capsule(
            "lower_trunk",
            hip,
            waist - up_l * 0.02,
            0,
            m["lower_trunk", "shirt"],
            forward=bl[:, 2],
            scale_xz=(b.lower_half_width * baggy, b.lower_half_depth * baggy),
            cap=cap,
            material2=below,
            split_frac=tuck,
        )
    )
    prims.append(
        make_capsule(
            "upper_trunk",
            waist + up_u * 0.07,
            sc - up_u * 0.07,
            0,
            m["upper_trunk", "shirt"],
            forward=bu[:, 2],
            scale_xz=(b.upper_half_width * baggy, b.upper_half_depth * baggy),
            cap=cap,
        )
    )
    prims.append(
        make_capsule(
            "neck", sc - up_u * 0.03, neck_top, b.neck_radius, m["neck", "skin"], forward=bu[:, 2]
        )
    )
    ha = np.array(b.head_semi_axes)
    prims.append(make_ellipsoid("head", head_c, head_r, ha, m["head", "skin"]))
    d = -0.35 + 0.3 * b.hair_cover
    prims.append(
        make_ellipsoid(
            "hair",
            head_c + head_r @ np.array([0, 0.012, -0.01]),
            head_r,
            ha * 1.06 + 0.008,
            m["hair", "hair"],
            clip=(0.0, 0.5, -0.866, d),
        )
    )
    for side, name, sname in ((+1, "Left", "left"), (-1, "Right", "right")):
        shoulder = to_w(shoulder_local(b, side))
        wrist_l, hint_l, hand_l = st.arms[0 if side > 0 else 1]
        elbow, wrist = solve_elbow(
            shoulder, to_w(wrist_l), bu @ hint_l, b.upper_arm_length, b.forearm_length
        )
        hand_dir = bu @ hand_l
        hand_dir /= np.linalg.norm(hand_dir)
        j["Shoulder" + name], j["Elbow" + name], j["Wrist" + name] = shoulder, elbow, wrist
        j["Hand" + name] = wrist + hand_dir * 0.45 * b.hand_length
        prims.append(
            make_capsule(
                f"{sname}_upper_arm",
                shoulder,
                elbow,
                b.upper_arm_radius,
                m[f"{sname}_upper_arm", "skin"],
                material2=m[f"{sname}_upper_arm", "jacket" if b.jacket_length > 0 else "shirt"],
                split_frac=b.sleeve_fraction,
            )
        )
        prims.append(
            make_capsule(
                f"{sname}_lower_arm",
                elbow,
                wrist,
                b.forearm_radius,
                m[f"{sname}_lower_arm", "skin"],
            )
        )
        fore = (wrist - elbow) / np.linalg.norm(wrist - elbow)
        palm = np.cross(hand_dir, fore) if abs(float(hand_dir @ fore)) < 0.97 else bu[:, 2]
        prims.append(
            make_capsule(
                f"{sname}_hand",
                wrist + hand_dir * 0.015,
                wrist + hand_dir * (b.hand_length - b.hand_half_width - 0.01),
                0,
                m[f"{sname}_hand", "skin"],
                forward=palm,
                scale_xz=(b.hand_half_width, b.hand_half_thickness),
                cap=b.hand_half_width,
            )
        )
        hip_j = hip + bh[:, 0] * side * 0.5 * b.lower_half_width
        sw = rot_axis(bh[:, 0], -side * math.radians(st.leg_swing_deg))
        knee = hip_j + sw @ (-UP) * (0.5 * b.hip_height - 0.02)
        ankle = np.array([knee[0], -0.07, knee[2]]) + (knee - hip_j) * np.array([1, 0, 1])
        foot = ankle + bh[:, 2] * 0.13 + np.array([0, 0.04, 0])
        j["Hip" + name], j["Knee" + name], j["Ankle" + name], j["Foot" + name] = (
            hip_j,
            knee,
            ankle,
            foot,
        )
        prims.append(make_capsule("thigh", hip_j, knee, b.thigh_radius, m["legs", "trousers"]))
        prims.append(make_capsule("shin", knee, ankle, b.shin_radius, m["legs", "trousers"]))
        prims.append(
            make_capsule(
                "foot",
                ankle - bh[:, 2] * 0.03 + np.array([0, 0.02, 0]),
                foot,
                0,
                m["legs", "shoes"],
                forward=UP,
                scale_xz=(0.045, 0.035),
                cap=0.045,
            )
        )
    if dressed(b):
        prims += wardrobe_primitives(b, j, m, hip, waist, bl, bu, head_c, head_r)
    return PosedBody(j, prims, bl, bu)
