"""Random interaction scripts.

`sample_script(seed, duration_s)` draws a script whose holds cover all four levels, the three
arm classes and all leans: targets cycle through a shuffled (level x arms) schedule, continuous
parameters are drawn uniformly across each class's range and accepted when the rendered-geometry
truth (world.truth) matches the target clear of every threshold by `margins` (world.truth.
LabelMargins): by default 1 deg / 1.2 cm, so the small sway can never flip a class; with
`truth.CODER_MARGINS` (`generate --label-margin`) by what a human coder tells apart.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from schemas.vocab import LEVELS

from .body import sample_body
from .scene import Camera, sample_room
from .script import Hold, InteractionScript, PoseSpec, Walker, truth_of_state
from .truth import SWAY_MARGINS, LabelMargins, PoseTruth, clears

MARGIN_DEG = SWAY_MARGINS.lean_deg
MARGIN_M = SWAY_MARGINS.arms_m
HALF_VFOV_DEG = 24.5  # atan(240 / 525)

_TRUNKS = {
    "IV": [("T", "T"), ("N", "T"), ("T", "N")],
    "III": [("N", "T"), ("T", "N")],
    "II": [("N", "N"), ("N", "A"), ("A", "N"), ("A", "T"), ("T", "A")],
    "I": [("A", "A")],
}
#: The (level, arms class) targets a script's holds cycle through.
_TARGETS = [(lv, a) for lv in LEVELS for a in ("A", "N", "T")]
_ARM_CHOICES = {
    "T": ["reach", "clasped_front", "crossed", "touch_head", "touch_arm_head"],
    "N": ["sides", "hips", "clasped_front", "crossed", "touch_head", "touch_arm_head"],
    "A": ["behind_back", "hips", "sides"],
}


def _angle(
    rng, cls: str, sign: float, a_max: float = 55.0, margins: LabelMargins = SWAY_MARGINS
) -> float:
    t, n = margins.toward_deg, margins.neutral_deg
    lo, hi = {"T": (0.0, 3 - t), "N": (3 + t, 15 - n), "A": (15 + n, a_max)}[cls]
    return sign * float(rng.uniform(lo, hi))


def _lean_target(rng, lean: str, margins: LabelMargins = SWAY_MARGINS) -> tuple[float, float]:
    m = margins.lean_deg
    if lean == "upright":
        return float(rng.uniform(-10 + m, 10 - m)), float(rng.uniform(-10 + m, 10 - m))
    big = float(rng.uniform(10 + m, 22))
    small = float(rng.uniform(-10 + m, 10 - m))
    return {
        "forward": (big, small),
        "back": (-big, small),
        "left": (small, big),
        "right": (small, -big),
    }[lean]


def _arm_params(rng, cfg: str) -> dict:
    u = rng.uniform
    if cfg == "sides":
        return {
            "flex": u(-25, 20),
            "abd": u(5, 14),
            "elbow": u(0, 30),
            "flex_r": u(-25, 20),
            "abd_r": u(5, 14),
            "elbow_r": u(0, 30),
        }
    if cfg == "reach":
        return {
            "flex": u(20, 90),
            "abd": u(-5, 20),
            "elbow": u(0, 50),
            "both": float(rng.random() < 0.6),
            "side": float(rng.choice([-1, 1])),
        }
    if cfg == "clasped_front":
        return {"height": u(-0.1, 0.12), "gap": u(0.0, 0.35)}
    if cfg == "crossed":
        return {"height": u(0.04, 0.2), "gap": u(0.0, 0.2)}
    if cfg == "behind_back":
        return {"height": u(-0.12, 0.05), "gap": u(0.03, 0.18)}
    if cfg == "hips":
        return {"height": u(-0.02, 0.08), "front": u(-0.07, 0.06)}
    spots = ["chin", "cheek", "top"] if cfg == "touch_head" else ["chin", "cheek"]
    return {
        "side": float(rng.choice([-1, 1])),
        "spot": str(rng.choice(spots)),
        "elbow_front": u(-0.3, 0.8),
    }


def _truth_of(script_like, spec: PoseSpec) -> PoseTruth:
    st = script_like._resolve(spec)
    return truth_of_state(script_like.body, script_like.camera, st)


def _fit_pose(
    holder, rng, level: str, arms_cls: str, tries: int = 80, margins: LabelMargins = SWAY_MARGINS
) -> tuple[PoseSpec, bool]:
    """Draw a PoseSpec whose truth is (level, arms_cls) clear of the thresholds by `margins`;
    (spec, True), or the best effort after `tries` and False."""
    best = None
    for _ in range(tries):
        lower_c, upper_c = _TRUNKS[level][rng.integers(len(_TRUNKS[level]))]
        if level == "IV" and (lower_c, upper_c) != ("T", "T"):
            lean = str(rng.choice(["upright", "upright", "forward"]))
        elif level == "III":
            lean = str(rng.choice(["back", "left", "right"]))
        else:
            lean = str(
                rng.choice(["upright", "upright", "upright", "forward", "back", "left", "right"])
            )
        s = float(rng.choice([-1, 1]))
        lo = _angle(rng, lower_c, s, 40.0 if upper_c == "T" else 55.0, margins)
        up = _angle(rng, upper_c, s if rng.random() < 0.8 else -s, margins=margins)
        if abs(up - lo) > 45:
            up = _angle(rng, upper_c, s, margins=margins)
        tt, ts = _lean_target(rng, lean, margins)
        cfg = str(rng.choice(_ARM_CHOICES[arms_cls]))
        spec = PoseSpec(
            lo,
            up - lo,
            0.0,
            0.0,
            float(rng.uniform(-15, 15)),
            float(rng.uniform(-8, 8)),
            cfg,
            _arm_params(rng, cfg),
            float(rng.uniform(-0.1, 0.1)),
            float(rng.uniform(-0.1, 0.1)),
            {
                "lower_trunk": lower_c,
                "upper_trunk": upper_c,
                "lean": lean,
                "arms": arms_cls,
                "level": level,
            },
        )
        yaw = math.radians(lo)
        for _ in range(4):  # fixed-point correction of measured angles onto the targets
            tr = _truth_of(holder, spec)
            e_l, e_u = lo - tr.lower_trunk_angle_deg, up - tr.upper_trunk_angle_deg
            e_t, e_s = tt - tr.lean_toward_deg, ts - tr.lean_side_deg
            spec.lower_yaw_deg += e_l
            spec.twist_deg += e_u - e_l
            c, sn = math.cos(yaw), math.sin(yaw)
            spec.lean_forward_deg += c * e_t + sn * e_s
            spec.lean_side_deg += -sn * e_t + c * e_s
        tr = _truth_of(holder, spec)
        ok = (
            tr.level == level
            and tr.arms == arms_cls
            and tr.lean == lean
            and (tr.lower_trunk, tr.upper_trunk) == (lower_c, upper_c)
        )
        if ok and clears(tr, margins):
            return spec, True
        if best is None and tr.level == level:
            best = spec
    return (best if best is not None else spec), False


class _Holder:
    """Enough of a script to resolve and measure poses while sampling."""

    def __init__(self, body, camera, x, z):
        self.body, self.camera, self.x, self.z = body, camera, x, z

    _resolve = InteractionScript._resolve


def sample_script(
    seed: int,
    duration_s: float = 60.0,
    *,
    n_holds: int | None = None,
    margins: LabelMargins = SWAY_MARGINS,
) -> InteractionScript:
    """A random, fully specified script of `duration_s` seconds (deterministic in `seed`).

    margins : how far every hold's true measures sit from the class thresholds. With margins
    beyond the default, a (level, arms) target that finds no pose clear of them in a few
    hundred draws gives way to the next target of the schedule, so every hold clears them."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"duration_s must be finite and > 0, got {duration_s}")
    rng = np.random.default_rng([int(seed), 1])
    body = sample_body(rng)
    room = sample_room(rng)
    dist = float(rng.uniform(1.2, 1.8)) if rng.random() < 0.8 else float(rng.uniform(1.0, 3.4))
    x = float(rng.uniform(-0.3, 0.3)) * dist
    h = float(rng.uniform(1.0, 1.3))
    top = body.head_top_height + 0.12  # head top, arms raised a bit, margin
    pitch = float(rng.uniform(-4, 4))
    need = math.degrees(math.atan2(top - h, dist - 0.12)) - HALF_VFOV_DEG
    if need > 8.0:  # too close to see the head with a few degrees of tilt: step back
        dist = (top - h) / math.tan(math.radians(HALF_VFOV_DEG + 8.0)) + 0.12
        need = 8.0
    pitch = min(pitch, -need)
    cam = Camera(h, pitch, float(rng.uniform(-1.0, 1.0)))
    holder = _Holder(body, cam, x, dist)
    order = rng.permutation(len(_TARGETS))
    holds: list[Hold] = []
    t = 0.0
    strict = margins != SWAY_MARGINS
    skip = 0
    while (n_holds is None and t < duration_s) or (n_holds is not None and len(holds) < n_holds):
        lv, a = _TARGETS[order[(len(holds) + skip) % len(_TARGETS)]]
        spec, ok = _fit_pose(holder, rng, lv, a, tries=300 if strict else 80, margins=margins)
        if strict and not ok:
            skip += 1
            if skip > 10 * len(_TARGETS):
                raise ValueError(f"seed {seed}: no pose clears the label margins")
            continue
        hold = Hold(spec, float(rng.uniform(5.0, 10.0)), float(rng.uniform(0.7, 2.0)))
        t += hold.hold_s + (hold.transition_s if holds else 0.0)
        holds.append(hold)
    walker = None
    z_lo, z_hi = max(dist + 1.0, 2.6), room.back - 0.6
    if rng.random() < 0.5 and z_hi > z_lo + 0.2:
        wb = sample_body(rng)
        fwd = rng.random() < 0.5
        xa, xb = room.left + 0.4, room.right - 0.4
        walker = Walker(
            wb,
            float(rng.uniform(0, max(duration_s - 3, 0.1))),
            float(rng.uniform(z_lo, z_hi)),
            xa if fwd else xb,
            xb if fwd else xa,
            float(rng.uniform(0.8, 1.4)),
        )
    return InteractionScript(int(seed), float(duration_s), cam, room, body, x, dist, holds, walker)


def refit_holds(
    script: InteractionScript, margins: LabelMargins, rng: np.random.Generator
) -> InteractionScript:
    """The script with every hold's pose drawn anew for the script's own body, mount and place,
    clear of `margins`, keeping the holds' timing.

    A pose's truth depends on the body and on where it stands against the camera, so the holds of
    a script whose person or mount has changed (the varied worlds) no longer clear their margins.
    Each hold keeps the (level, arms) it aimed for (or, without one, what its pose now measures);
    a target no pose clears within a few hundred draws gives way to the next of the schedule, as
    in `sample_script`."""
    holder = _Holder(script.body, script.camera, script.x, script.z)
    holds: list[Hold] = []
    for hold in script.holds:
        target = hold.pose.target
        if target is None:
            tr = _truth_of(holder, hold.pose)
            target = {"level": tr.level, "arms": tr.arms}
        start = _TARGETS.index((target["level"], target["arms"]))
        for k in range(len(_TARGETS)):
            lv, a = _TARGETS[(start + k) % len(_TARGETS)]
            spec, ok = _fit_pose(holder, rng, lv, a, tries=300, margins=margins)
            if ok:
                break
        else:
            raise ValueError(f"seed {script.seed}: no pose clears the label margins")
        holds.append(Hold(spec, hold.hold_s, hold.transition_s))
    return replace(script, holds=holds)
