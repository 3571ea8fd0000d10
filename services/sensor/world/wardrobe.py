"""Clothes and hair beyond the basic shirt and trousers: skirts and dresses, an open jacket,
wide sleeves and long hair over the shoulders (the varied training worlds, world.variety).

Each piece is extra primitives in the world frame (metres), posed from the joints and trunk
frames `pose.pose_body` has already computed, so it follows the body. A piece is labelled as
the part it covers (the session format's labels): a skirt is lower trunk down to just below
the hip joints and legs below; a jacket's flaps are upper trunk above the waist and lower trunk
below it; a sleeve is the upper arm; hair over the shoulders is hair. The jacket's hems swing
with the arms: raising an elbow sideways or forward pulls that side's flap after it.
"""

from __future__ import annotations

import numpy as np

from .body import BodyShape
from .primitives import Primitive, make_capsule

#: world "up" (the world's Y axis points down)
UP = np.array([0.0, -1.0, 0.0])
#: how far a jacket hem follows its elbow's displacement from hanging straight down
FLAP_FOLLOW = 0.35
#: the skirt's top this far below the hip joint (m) is still labelled lower trunk
SKIRT_HIP_BAND_M = 0.08


def dressed(b: BodyShape) -> bool:
    """Whether `b` wears anything of the wardrobe (else it poses exactly as before)."""
    return b.skirt_length > 0 or b.jacket_length > 0 or b.hair_length > 0 or b.loose > 0


def wardrobe_primitives(
    b: BodyShape,
    joints: dict[str, np.ndarray],
    m: dict[tuple[str, str], int],
    hip: np.ndarray,
    waist: np.ndarray,
    bl: np.ndarray,
    bu: np.ndarray,
    head_c: np.ndarray,
    head_r: np.ndarray,
) -> list[Primitive]:
    """The wardrobe's primitives of one posed body (world frame).

    joints : Kinect joint name -> (3,) world metres; m : (part, surface) -> material index;
    hip, waist : (3,) joint centres; bl, bu : (3, 3) lower/upper trunk frames, columns left,
    up, front; head_c (3,), head_r (3, 3) the head's centre and frame.
    """
    baggy = 1.0 + b.loose
    uhw, uhd = b.upper_half_width * baggy, b.upper_half_depth * baggy
    prims: list[Primitive] = []

    def to_w(p_local) -> np.ndarray:
        return waist + bu @ np.asarray(p_local, float)

    if b.skirt_length > 0:
        top, hem = hip + bl[:, 1] * 0.02, hip - UP * b.skirt_length
        length = float(np.linalg.norm(hem - top))
        flare = 0.06 * b.skirt_length  # a longer skirt stands further off the thighs
        prims.append(
            make_capsule(
                "skirt",
                top,
                hem,
                0,
                m["legs", "skirt"],
                forward=bl[:, 2],
                scale_xz=(
                    b.lower_half_width * 1.06 + 0.02 + flare,
                    b.lower_half_depth * 1.1 + 0.02 + 0.5 * flare,
                ),
                cap=0.04,
                material2=m["lower_trunk", "skirt"],
                split_frac=min((0.02 + SKIRT_HIP_BAND_M) / max(length, 1e-6), 1.0),
            )
        )
    for side, name, sname in ((+1, "Left", "left"), (-1, "Right", "right")):
        shoulder, elbow = joints["Shoulder" + name], joints["Elbow" + name]
        if b.jacket_length > 0:
            # the elbow's offset from hanging straight down, in the chest's left/front axes
            delta = elbow - (shoulder - bu[:, 1] * b.upper_arm_length)
            out = float(np.clip(side * float(delta @ bu[:, 0]), 0.0, 0.3))
            fwd = float(np.clip(float(delta @ bu[:, 2]), -0.1, 0.3))
            hem = (
                waist
                - bl[:, 1] * b.jacket_length
                + bl[:, 0] * side * 0.62 * b.lower_half_width * baggy
                + FLAP_FOLLOW * (bu[:, 0] * side * out + bu[:, 2] * fwd)
            )
            top = to_w([side * 0.6 * uhw, b.upper_trunk_length - 0.04, 0.0])
            length = float(np.linalg.norm(top - hem))
            prims.append(
                make_capsule(
                    f"jacket_{sname}",
                    hem,
                    top,
                    0,
                    m["upper_trunk", "jacket"],
                    forward=bu[:, 2],
                    scale_xz=(0.4 * uhw + 0.015, 1.05 * uhd + 0.015),
                    cap=0.05,
                    material2=m["lower_trunk", "jacket"],
                    split_frac=min(b.jacket_length / max(length, 1e-6), 1.0),
                )
            )
        arm = elbow - shoulder
        arm_len = float(np.linalg.norm(arm))
        r = b.upper_arm_radius * (1.0 + 1.5 * b.loose) + 0.004
        # the wide sleeve stops a radius short of the elbow: it covers the upper arm only
        frac = min(b.sleeve_fraction, max(0.0, 1.0 - r / max(arm_len, 1e-6)))
        if b.loose > 0 and frac * arm_len > 0.5 * r:
            surface = "jacket" if b.jacket_length > 0 else "shirt"
            prims.append(
                make_capsule(
                    f"{sname}_sleeve",
                    shoulder,
                    shoulder + arm * frac,
                    r,
                    m[f"{sname}_upper_arm", surface],
                )
            )
        if b.hair_length > 0:
            ha = np.asarray(b.head_semi_axes)
            ear = head_c + head_r @ (ha * np.array([side * 0.8, -0.2, -0.25]))
            chest = to_w(
                [
                    side * 0.6 * b.shoulder_half_width,
                    b.upper_trunk_length - b.hair_length,
                    uhd + 0.012,
                ]
            )
            prims.append(
                make_capsule(
                    f"hair_{sname}",
                    ear,
                    chest,
                    0,
                    m["hair", "hair"],
                    forward=bu[:, 2],
                    scale_xz=(0.04, 0.018),
                    cap=0.03,
                )
            )
    if b.hair_length > 0:
        ha = np.asarray(b.head_semi_axes)
        prims.append(
            make_capsule(
                "hair_back",
                head_c + head_r @ (ha * np.array([0.0, -0.1, -0.7])),
                to_w([0.0, b.upper_trunk_length - 0.8 * b.hair_length, -(uhd + 0.01)]),
                0,
                m["hair", "hair"],
                forward=bu[:, 2],
                scale_xz=(1.1 * ha[0], 0.025),
                cap=0.04,
            )
        )
    return prims
