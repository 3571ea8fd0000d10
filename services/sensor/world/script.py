"""Interaction scripts: a person holding a sequence of static poses in front of the robot.

A script is data (JSON-able): camera mount, room, the person's body and placement, a list of
holds (a PoseSpec held 5-10 s, entered by a smooth 0.7-2 s transition) and an optional second
person walking behind. `state_at(t)` evaluates it: the pose, whether the person is holding
still, and which hold it is. During holds the person sways a little (a few mm, tenths of a
degree: a coder still calls it still).

Drawing scripts at random is world.sampling (`sample_script`).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from .arms import arm_states, fk_state
from .body import BodyShape
from .pose import SURFACES, PoseState, pose_body
from .scene import Camera, Room
from .truth import PoseTruth, measure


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

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=1))


def truth_of_state(body: BodyShape, cam: Camera, st: PoseState) -> PoseTruth:
    """Truth of one pose state, measured on the posed primitives in the camera frame."""
    mats = {k: i + 1 for i, k in enumerate(SURFACES)}
    pb = pose_body(body, st, cam.centre_world, mats)
    r, t = cam.world_to_camera()
    prims = {p.name: p.transformed(r, t) for p in pb.primitives}
    joints = {k: r @ v + t for k, v in pb.joints.items()}
    return measure(prims, joints, cam.gravity)
