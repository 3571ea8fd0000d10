"""Arm configurations: forward kinematics from joint angles and contact targets solved by IK.

An arm's state is three vectors in the upper trunk's local frame (x = person's left, y = up,
z = front; origin at the waist, metres): the wrist position, an elbow hint (the direction the
elbow bends away from the shoulder-wrist line) and the hand direction. States interpolate
linearly during transitions; `solve_elbow` turns a state back into joint positions with the
exact segment lengths (two-link IK).

Configurations (NISA's arm positions): sides, clasped_front, crossed, touch_head,
touch_arm_head (one hand on the chin, the other holding that elbow), behind_back, hips, reach.
"""

from __future__ import annotations

import math

import numpy as np

from .body import BodyShape

ARM_CONFIGS: tuple[str, ...] = (
    "sides",
    "clasped_front",
    "crossed",
    "touch_head",
    "touch_arm_head",
    "behind_back",
    "hips",
    "reach",
)


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / max(float(np.linalg.norm(v)), 1e-12)


def shoulder_local(body: BodyShape, side: int) -> np.ndarray:
    """Shoulder joint (3,) in the upper trunk frame; side +1 = left, -1 = right."""
    return np.array([side * body.shoulder_half_width, body.upper_trunk_length - 0.035, 0.0])


def head_frame_local(body: BodyShape, head_yaw_deg: float, head_pitch_deg: float):
    """(centre (3,), rotation (3, 3)) of the head in the upper trunk frame."""
    ya, pa = math.radians(head_yaw_deg), math.radians(head_pitch_deg)
    ry = np.array([[math.cos(ya), 0, math.sin(ya)], [0, 1, 0], [-math.sin(ya), 0, math.cos(ya)]])
    rx = np.array([[1, 0, 0], [0, math.cos(pa), -math.sin(pa)], [0, math.sin(pa), math.cos(pa)]])
    rot = ry @ rx  # positive pitch tips the face down (front toward -y)
    neck_top = np.array([0.0, body.upper_trunk_length + body.neck_length, 0.0])
    return neck_top + rot @ np.array([0.0, 0.8 * body.head_semi_axes[1], 0.01]), rot


def solve_elbow(shoulder: np.ndarray, wrist: np.ndarray, hint: np.ndarray, l1: float, l2: float):
    """Two-link IK: (elbow (3,), wrist (3,)) with the wrist pulled into reach if needed."""
    sw = wrist - shoulder
    d = float(np.linalg.norm(sw))
    u = sw / max(d, 1e-9)
    d_c = float(np.clip(d, abs(l1 - l2) + 1e-3, l1 + l2 - 1e-3))
    wrist = shoulder + u * d_c
    a = (l1 * l1 - l2 * l2 + d_c * d_c) / (2 * d_c)
    r = math.sqrt(max(l1 * l1 - a * a, 0.0))
    e = hint - u * float(hint @ u)
    if np.linalg.norm(e) < 1e-6:
        e = np.cross(u, [1.0, 0.0, 0.0])
    return shoulder + a * u + r * _unit(e), wrist


def fk_state(
    body: BodyShape, side: int, flex_deg: float, abd_deg: float, elbow_deg: float, inward_deg: float
) -> np.ndarray:
    """State (3, 3) [wrist, hint, hand_dir] from shoulder flexion/abduction and elbow flexion.

    flex: raises the arm forward from hanging (90 = horizontal forward); abd: outward;
    elbow: forearm bend; inward: how far the bend plane turns toward the midline.
    """
    f, a = math.radians(flex_deg), math.radians(abd_deg)
    ab = np.array([side * math.sin(a), -math.cos(a), 0.0])  # abducted
    up_arm = _unit(np.array([ab[0], ab[1] * math.cos(f), -ab[1] * math.sin(f)]))
    w = math.radians(inward_deg)
    pref = np.array([-side * math.sin(w), 0.0, math.cos(w)])
    if abs(float(pref @ up_arm)) > 0.95:
        pref = np.array([0.0, 1.0, 0.0])
    perp = _unit(pref - up_arm * float(pref @ up_arm))
    e = math.radians(elbow_deg)
    fore = up_arm * math.cos(e) + perp * math.sin(e)
    s = shoulder_local(body, side)
    elbow = s + up_arm * body.upper_arm_length
    wrist = elbow + fore * body.forearm_length
    mid = s + _unit(wrist - s) * float((elbow - s) @ _unit(wrist - s))
    hint = elbow - mid if np.linalg.norm(elbow - mid) > 1e-4 else -perp
    return np.stack([wrist, _unit(hint), fore])


def _target(wrist, hint, hand) -> np.ndarray:
    return np.stack([np.asarray(wrist, float), _unit(hint), _unit(hand)])


def _p(params: dict, key: str, default: float) -> float:
    return float(params.get(key, default))


def arm_states(
    body: BodyShape,
    config: str,
    params: dict,
    *,
    head_yaw_deg: float = 0.0,
    head_pitch_deg: float = 0.0,
) -> np.ndarray:
    """States (2, 3, 3) of the [left, right] arm for one configuration and its parameters."""
    if config not in ARM_CONFIGS:
        raise ValueError(f"arms must be one of {', '.join(ARM_CONFIGS)}, got {config!r}")
    b = body
    out = np.zeros((2, 3, 3))

    def sides(side: int, key: str = "") -> np.ndarray:
        return fk_state(
            b,
            side,
            _p(params, "flex" + key, 3.0),
            _p(params, "abd" + key, 8.0),
            _p(params, "elbow" + key, 10.0),
            40.0,
        )

    if config == "sides":
        out[0], out[1] = sides(+1, ""), sides(-1, "_r")
    elif config == "reach":
        both = _p(params, "both", 1.0) > 0.5
        lead = +1 if _p(params, "side", 1.0) > 0 else -1
        for i, side in enumerate((+1, -1)):
            if both or side == lead:
                out[i] = fk_state(
                    b,
                    side,
                    _p(params, "flex", 60.0),
                    _p(params, "abd", 5.0),
                    _p(params, "elbow", 15.0),
                    30.0,
                )
            else:
                out[i] = sides(side)
    elif config == "clasped_front":
        y, gap = _p(params, "height", -0.02), _p(params, "gap", 0.15)
        for i, side in enumerate((+1, -1)):
            out[i] = _target(
                [side * 0.8 * b.hand_half_width + side * 0.05, y, b.lower_half_depth + gap],
                [side, -1.0, -0.4],
                [-side * 0.9, -0.1, 0.3],
            )
    elif config == "crossed":
        y, gap = _p(params, "height", 0.12), _p(params, "gap", 0.10)
        for i, side in enumerate((+1, -1)):
            out[i] = _target(
                [
                    -side * 0.85 * b.upper_half_width,
                    y + 0.03 * (i == 0),
                    b.upper_half_depth + gap + 0.035 * (i == 0),
                ],
                [side, -1.0, -0.2],
                [-side, 0.2, -0.3],
            )
    elif config == "behind_back":
        y, gap = _p(params, "height", -0.06), _p(params, "gap", 0.08)
        for i, side in enumerate((+1, -1)):
            out[i] = _target(
                [side * 0.06, y, -(b.lower_half_depth + gap)],
                [side, -0.2, -1.0],
                [-side, -0.3, -0.2],
            )
    elif config == "hips":
        y, z = _p(params, "height", 0.02), _p(params, "front", 0.0)
        for i, side in enumerate((+1, -1)):
            out[i] = _target(
                [side * (b.lower_half_width + 0.03), y, z],
                [side, 0.1, -0.5],
                [-side * 0.3, -0.8, 0.5],
            )
    else:  # touch_head / touch_arm_head
        lead = +1 if _p(params, "side", 1.0) > 0 else -1
        li = 0 if lead > 0 else 1
        hc, hr = head_frame_local(b, head_yaw_deg, head_pitch_deg)
        ax, by, cz = b.head_semi_axes
        spot = params.get("spot", "chin")
        if spot == "chin":
            tip = hc + hr @ np.array([0.0, -0.85 * by, 0.6 * cz])
            hand = np.array([0.0, 1.0, 0.25])
        elif spot == "cheek":
            tip = hc + hr @ np.array([lead * 0.9 * ax, -0.3 * by, 0.2 * cz])
            hand = np.array([-lead * 0.2, 1.0, 0.1])
        else:  # top of the head
            tip = hc + hr @ np.array([lead * 0.3 * ax, 1.05 * by, -0.1 * cz])
            hand = np.array([-lead * 1.0, 0.3, 0.0])
        hand = _unit(hand)
        wrist = tip - hand * 0.75 * b.hand_length
        out[li] = _target(wrist, [lead * 0.6, -1.0, -0.1 + _p(params, "elbow_front", 0.3)], hand)
        oi = 1 - li
        if config == "touch_arm_head":
            elbow, _ = solve_elbow(
                shoulder_local(b, lead),
                out[li][0],
                out[li][1],
                b.upper_arm_length,
                b.forearm_length,
            )
            hold = (
                elbow
                + np.array([0.0, -0.04, b.forearm_radius + 0.04])
                - _unit([-lead, 0.0, 0.6]) * 0.3 * b.hand_length
            )
            out[oi] = _target(hold, [-lead, -1.0, -0.3], [lead, 0.15, 0.2])
        else:
            out[oi] = sides(-lead)
    return out
