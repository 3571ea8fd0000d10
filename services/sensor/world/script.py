"""Interaction scripts: a person holding a sequence of static poses in front of the robot.

A script is data (JSON-able): camera mount, room, the person's body and placement, a list of
holds (a PoseSpec held 5-10 s, entered by a smooth 0.7-2 s transition) and an optional second
person walking behind. `state_at(t)` evaluates it: the pose, whether the person is holding
still, and which hold it is. During holds the person sways a little (a few mm, tenths of a
degree: a coder still calls it still).

`sample_script(seed, duration_s)` draws a script whose holds cover all four levels, the three
arm classes and all leans: targets cycle through a shuffled (level x arms) schedule, continuous
parameters are drawn uniformly across each class's range and accepted when the rendered-geometry
truth (world.truth) matches the target clear of every threshold by `margins` (world.truth.
LabelMargins): by default 1 deg / 1.2 cm, so the small sway can never flip a class; with
`truth.CODER_MARGINS` (`generate --label-margin`) by what a human coder tells apart.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from schemas.vocab import LEVELS

from .arms import ARM_CONFIGS, arm_states, fk_state
from .body import BodyShape, sample_body
from .pose import PoseState, pose_body
from .scene import Box, Camera, Room, sample_room
from .truth import SWAY_MARGINS, LabelMargins, PoseTruth, clears, measure

MARGIN_DEG = SWAY_MARGINS.lean_deg
MARGIN_M = SWAY_MARGINS.arms_m
HALF_VFOV_DEG = 24.5  # atan(240 / 525)


@dataclass
class PoseSpec:
    """One static pose. Angles in degrees (see world.pose), dx/dz metres from the placement."""

    lower_yaw_deg: float = 0.0
    twist_deg: float = 0.0
    lean_forward_deg: float = 0.0
    lean_side_deg: float = 0.0
    head_yaw_deg: float = 0.0
    head_pitch_deg: float = 0.0
    arms: str = "sides"
    arm_params: dict = field(default_factory=dict)
    dx: float = 0.0
    dz: float = 0.0
    target: dict | None = None  # the components the sampler aimed for (information only)


@dataclass
class Hold:
    pose: PoseSpec
    hold_s: float = 7.0
    transition_s: float = 1.2  # into this hold (ignored for the first)


@dataclass
class Walker:
    """A second person crossing the room along X at depth z (world, metres)."""

    body: BodyShape
    start_s: float
    z: float
    x_from: float
    x_to: float
    speed: float = 1.1


@dataclass
class InteractionScript:
    seed: int
    duration_s: float
    camera: Camera
    room: Room
    body: BodyShape
    x: float
    z: float
    holds: list[Hold]
    walker: Walker | None = None

    # --- evaluation -----------------------------------------------------------------------
    def __post_init__(self) -> None:
        if not self.holds:
            raise ValueError("script: holds must not be empty")
        self._states = [self._resolve(h.pose) for h in self.holds]
        starts, t = [], 0.0
        for i, h in enumerate(self.holds):
            t += h.transition_s if i else 0.0
            starts.append(t)
            t += h.hold_s
        self._starts = starts
        rng = np.random.default_rng([self.seed, 7])
        self._sway_f = rng.uniform(0.05, 0.45, (10, 3))
        self._sway_ph = rng.uniform(0, 2 * math.pi, (10, 3))

    def _resolve(self, p: PoseSpec) -> PoseState:
        arms = arm_states(
            self.body,
            p.arms,
            p.arm_params,
            head_yaw_deg=p.head_yaw_deg,
            head_pitch_deg=p.head_pitch_deg,
        )
        return PoseState(
            p.lower_yaw_deg,
            p.twist_deg,
            p.lean_forward_deg,
            p.lean_side_deg,
            p.head_yaw_deg,
            p.head_pitch_deg,
            self.x + p.dx,
            self.z + p.dz,
            0.0,
            arms,
        )

    def _sway(self, t: float) -> np.ndarray:
        return np.sum(np.sin(2 * math.pi * self._sway_f * t + self._sway_ph), axis=1) / 3.0

    def state_at(self, t: float) -> tuple[PoseState, bool, int]:
        """(pose, in_hold, pose_id) at time t (s); pose_id is -1 during transitions."""
        k = int(np.searchsorted(self._starts, t, side="right")) - 1
        k = max(k, 0)
        if t < self._starts[k] + self.holds[k].hold_s or k == len(self.holds) - 1:
            st, hold, pid = self._states[k], True, k
        else:
            t0 = self._starts[k] + self.holds[k].hold_s
            w = (t - t0) / self.holds[k + 1].transition_s
            w = w * w * (3 - 2 * w)
            st, hold, pid = self._states[k].lerp(self._states[k + 1], w), False, -1
        s = self._sway(t)
        arms = st.arms.copy()
        arms[:, 0, :] += 0.003 * np.stack([s[7:10], s[[8, 9, 7]]])
        return (
            PoseState(
                st.lower_yaw_deg + 0.25 * s[0],
                st.twist_deg + 0.15 * s[1],
                st.lean_forward_deg + 0.2 * s[2],
                st.lean_side_deg + 0.15 * s[3],
                st.head_yaw_deg + 0.3 * s[4],
                st.head_pitch_deg + 0.3 * s[5],
                st.x + 0.003 * s[6],
                st.z + 0.003 * s[4],
                0.0,
                arms,
            ),
            hold,
            pid,
        )

    def hold_spans(self) -> list[tuple[float, float]]:
        """(start_s, end_s) of each hold; the last one runs to the end of the script."""
        spans = [(s, s + h.hold_s) for s, h in zip(self._starts, self.holds, strict=False)]
        spans[-1] = (spans[-1][0], max(spans[-1][1], self.duration_s))
        return spans

    def walker_state(self, t: float) -> PoseState | None:
        """Pose of the walker at t, or None when it is not in the room."""
        w = self.walker
        if w is None:
            return None
        dist = abs(w.x_to - w.x_from)
        s = (t - w.start_s) * w.speed
        if s < 0 or s > dist:
            return None
        sign = 1.0 if w.x_to > w.x_from else -1.0
        x = w.x_from + sign * s
        cam = self.camera.centre_world
        los = np.array([cam[0] - x, cam[2] - w.z])
        yaw = math.degrees(math.atan2(-los[0], los[1]) - math.atan2(-sign, 0.0))
        ph = 2 * math.pi * s / 1.4
        arms = np.stack(
            [
                fk_state(w.body, +1, 18 * math.sin(ph), 6, 15, 40),
                fk_state(w.body, -1, -18 * math.sin(ph), 6, 15, 40),
            ]
        )
        return PoseState(yaw, 0.0, 0.0, 0.0, 0.0, 0.0, x, w.z, 22 * math.sin(ph), arms)

    # --- JSON -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self)}
        d["camera"] = asdict(self.camera)
        d["room"] = asdict(self.room)
        d["body"] = self.body.as_dict()
        d["holds"] = [asdict(h) for h in self.holds]
        if self.walker is not None:
            d["walker"] = {**asdict(self.walker), "body": self.walker.body.as_dict()}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> InteractionScript:
        """Script from a dict; missing camera/room/body/placement are drawn from `seed`."""
        if not isinstance(d, dict):
            # a bad file rather than a bad call: ValueError, as every other script problem
            raise ValueError(f"script: must be a JSON object, got {type(d).__name__}")  # noqa: TRY004
        if not isinstance(d.get("holds"), list) or not d["holds"]:
            raise ValueError("script: holds must be a non-empty list")
        try:
            seed = int(d.get("seed", 0))
            base = sample_script(seed, float(d.get("duration_s", 30.0)), n_holds=1)
            cam = Camera(**d["camera"]) if "camera" in d else base.camera
            room = base.room
            if "room" in d:
                r = dict(d["room"])
                r["boxes"] = tuple(
                    Box(**{k: tuple(v) if isinstance(v, list) else v for k, v in b.items()})
                    for b in r.get("boxes", ())
                )
                room = Room(**{k: tuple(v) if isinstance(v, list) else v for k, v in r.items()})
            body = BodyShape.from_dict(d["body"]) if "body" in d else base.body
            holds = [
                Hold(
                    PoseSpec(**h["pose"]),
                    float(h.get("hold_s", 7.0)),
                    float(h.get("transition_s", 1.2)),
                )
                for h in d["holds"]
            ]
            for h in holds:
                if h.pose.arms not in ARM_CONFIGS:
                    raise ValueError(f"holds: arms must be one of {', '.join(ARM_CONFIGS)}")
            walker = None
            if d.get("walker"):
                wd = dict(d["walker"])
                wd["body"] = BodyShape.from_dict(wd["body"])
                walker = Walker(**wd)
            dur = float(d.get("duration_s", sum(h.hold_s + h.transition_s for h in holds)))
            return cls(
                seed,
                dur,
                cam,
                room,
                body,
                float(d.get("x", base.x)),
                float(d.get("z", base.z)),
                holds,
                walker,
            )
        except (KeyError, TypeError, AttributeError) as exc:
            raise ValueError(f"script: bad or missing field ({exc})") from None

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))

    @classmethod
    def load(cls, path: str | Path) -> InteractionScript:
        try:
            d = json.loads(Path(path).read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"script {path}: cannot read JSON ({exc})") from None
        try:
            return cls.from_dict(d)
        except (ValueError, OverflowError) as exc:
            raise ValueError(f"{path}: {exc}") from None


# --- sampling ------------------------------------------------------------------------------

_TRUNKS = {
    "IV": [("T", "T"), ("N", "T"), ("T", "N")],
    "III": [("N", "T"), ("T", "N")],
    "II": [("N", "N"), ("N", "A"), ("A", "N"), ("A", "T"), ("T", "A")],
    "I": [("A", "A")],
}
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


def truth_of_state(body: BodyShape, cam: Camera, st: PoseState) -> PoseTruth:
    """Truth of one pose state, measured on the posed primitives in the camera frame."""
    from .pose import SURFACES

    mats = {k: i + 1 for i, k in enumerate(SURFACES)}
    pb = pose_body(body, st, cam.centre_world, mats)
    r, t = cam.world_to_camera()
    prims = {p.name: p.transformed(r, t) for p in pb.primitives}
    joints = {k: r @ v + t for k, v in pb.joints.items()}
    return measure(prims, joints, cam.gravity)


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
    top = (
        body.hip_height
        + body.lower_trunk_length
        + body.upper_trunk_length
        + body.neck_length
        + 2 * body.head_semi_axes[1]
        + 0.12
    )  # head top, arms raised a bit, margin
    pitch = float(rng.uniform(-4, 4))
    need = math.degrees(math.atan2(top - h, dist - 0.12)) - HALF_VFOV_DEG
    if need > 8.0:  # too close to see the head with a few degrees of tilt: step back
        dist = (top - h) / math.tan(math.radians(HALF_VFOV_DEG + 8.0)) + 0.12
        need = 8.0
    pitch = min(pitch, -need)
    cam = Camera(h, pitch, float(rng.uniform(-1.0, 1.0)))
    holder = _Holder(body, cam, x, dist)
    combos = [(lv, a) for lv in LEVELS for a in ("A", "N", "T")]
    order = rng.permutation(len(combos))
    holds: list[Hold] = []
    t = 0.0
    strict = margins != SWAY_MARGINS
    skip = 0
    while (n_holds is None and t < duration_s) or (n_holds is not None and len(holds) < n_holds):
        lv, a = combos[order[(len(holds) + skip) % len(combos)]]
        spec, ok = _fit_pose(holder, rng, lv, a, tries=300 if strict else 80, margins=margins)
        if strict and not ok:
            skip += 1
            if skip > 10 * len(combos):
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
