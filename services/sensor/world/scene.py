"""The robot's camera and the static room, rendered once per session.

World frame: origin on the floor under the camera, X right, Y down, Z forward (metres). The
camera sits `height` above the floor, pitched down by `pitch_deg` and rolled by `roll_deg`;
`gravity` is the world's +Y in the camera frame. The room is a floor, three walls and a ceiling
with some furniture (axis-aligned boxes); its depth, colour, labels and IR dropout map are
computed once, so a frame only pays for the people in it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from schemas.vocab import TRUTH_LABELS

from .primitives import Intrinsics

FURNITURE = TRUTH_LABELS.index("furniture")


@dataclass(frozen=True)
class Camera:
    """Camera mount: height above the floor (m), pitch down and roll (degrees)."""

    height: float = 1.15
    pitch_deg: float = 0.0
    roll_deg: float = 0.0

    @property
    def rot_wc(self) -> np.ndarray:
        """(3, 3) camera -> world rotation."""
        p, r = math.radians(self.pitch_deg), math.radians(self.roll_deg)
        rx = np.array([[1, 0, 0], [0, math.cos(p), math.sin(p)], [0, -math.sin(p), math.cos(p)]])
        rz = np.array([[math.cos(r), -math.sin(r), 0], [math.sin(r), math.cos(r), 0], [0, 0, 1]])
        return rx @ rz

    @property
    def centre_world(self) -> np.ndarray:
        return np.array([0.0, -self.height, 0.0])

    @property
    def gravity(self) -> np.ndarray:
        """(3,) unit "down" in the camera frame."""
        return self.rot_wc.T @ np.array([0.0, 1.0, 0.0])

    def world_to_camera(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) with p_cam = R @ p_world + t."""
        r = self.rot_wc.T
        return r, -r @ self.centre_world


@dataclass(frozen=True)
class Box:
    """Axis-aligned furniture box in the world frame (metres), colour BGR 0..1."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]
    colour: tuple[float, float, float]
    ir_dropout: float = 0.0


@dataclass(frozen=True)
class Room:
    """Walls at X = left/right, Z = back, floor Y = 0, ceiling Y = -ceiling; furniture boxes."""

    left: float = -2.5
    right: float = 2.5
    back: float = 5.0
    ceiling: float = 2.6
    wall: tuple[float, float, float] = (0.78, 0.82, 0.84)
    floor: tuple[float, float, float] = (0.30, 0.42, 0.55)
    boxes: tuple[Box, ...] = field(default_factory=tuple)


def sample_room(rng: np.random.Generator) -> Room:
    """A random office-like room 4-6 m wide and 4.2-5.5 m deep with 3-5 pieces of furniture."""
    w = float(rng.uniform(4.0, 6.0))
    off = float(rng.uniform(-0.8, 0.8))
    back = float(rng.uniform(4.2, 5.5))
    left, right = off - w / 2, off + w / 2
    wood = (0.25, 0.40, 0.55)
    boxes = [
        # cabinet along the back wall, a table near a side wall, a dark monitor on it, a chair
        Box((left + 0.3, -1.1, back - 0.45), (left + 1.5, 0.0, back), (0.55, 0.55, 0.50)),
        Box((right - 1.2, -0.74, 2.6), (right - 0.2, -0.70, 3.8), wood),
        Box((right - 1.15, -0.70, 2.65), (right - 1.05, 0.0, 2.75), wood),
        Box((right - 0.35, -0.70, 3.65), (right - 0.25, 0.0, 3.75), wood),
        Box((right - 0.8, -1.12, 3.2), (right - 0.75, -0.74, 3.7), (0.05, 0.05, 0.05), 0.6),
    ]
    if rng.random() < 0.7:
        cx = float(rng.uniform(left + 0.8, right - 0.8))
        boxes.append(
            Box(
                (cx - 0.25, -0.9, back - 1.2),
                (cx + 0.25, 0.0, back - 0.7),
                tuple(float(v) for v in rng.uniform(0.1, 0.7, 3)),
            )
        )
    wall = tuple(
        float(v) for v in np.clip(np.array([0.78, 0.82, 0.84]) + rng.normal(0, 0.05, 3), 0, 1)
    )
    return Room(left, right, back, 2.6, wall, (0.30, 0.42, 0.55), tuple(boxes))


@dataclass
class SceneBuffers:
    """Static room as the camera sees it: z (H, W) float32 metres, colour (H, W, 3) float32
    BGR 0..1 (shaded), label (H, W) uint8 TRUTH_LABELS, ir_dropout (H, W) float32 0..1."""

    z: np.ndarray
    colour: np.ndarray
    label: np.ndarray
    ir_dropout: np.ndarray


#: Light direction (world, towards the light): from above and slightly behind the camera.
LIGHT_WORLD = np.array([0.25, -0.85, -0.45]) / np.linalg.norm([0.25, -0.85, -0.45])


def render_room(room: Room, cam: Camera, intr: Intrinsics) -> SceneBuffers:
    """Ray-cast the room once. Rays through every pixel, nearest surface wins."""
    rx, ry = intr.ray_xy()
    h, w = intr.height, intr.width
    d_cam = np.stack(
        [
            np.broadcast_to(rx[None, :], (h, w)),
            np.broadcast_to(ry[:, None], (h, w)),
            np.ones((h, w), np.float32),
        ],
        axis=-1,
    ).astype(np.float64)
    d = d_cam @ cam.rot_wc.T  # world directions; the ray parameter stays camera z
    o = cam.centre_world
    best = np.full((h, w), np.inf)
    normal = np.zeros((h, w, 3))
    albedo = np.zeros((h, w, 3))
    label = np.zeros((h, w), np.uint8)
    drop = np.zeros((h, w))

    def take(t, n, alb, lab=0, ir=0.0):
        nonlocal best
        win = (t > 1e-3) & (t < best)
        best = np.where(win, t, best)
        normal[win] = n if np.ndim(n) == 1 else n[win]
        albedo[win] = alb if np.ndim(alb) == 1 else alb[win]
        label[win] = lab
        drop[win] = ir

    with np.errstate(divide="ignore", invalid="ignore"):
        for axis, value, n in (
            (1, 0.0, (0, -1, 0)),
            (1, -room.ceiling, (0, 1, 0)),
            (2, room.back, (0, 0, -1)),
            (0, room.left, (1, 0, 0)),
            (0, room.right, (-1, 0, 0)),
        ):
            t = (value - o[axis]) / d[..., axis]
            p = o + t[..., None] * d
            if axis == 1 and value == 0.0:  # wooden floor planks along Z
                plank = np.floor(p[..., 0] / 0.18)
                shade = 0.85 + 0.15 * np.sin(plank * 12.9898) ** 2
                alb = np.asarray(room.floor)[None, None, :] * shade[..., None]
            elif axis == 2:  # a poster on the back wall
                poster = (np.abs(p[..., 0] - 0.6) < 0.4) & (p[..., 1] > -1.9) & (p[..., 1] < -1.2)
                alb = np.where(poster[..., None], np.array([0.2, 0.35, 0.7]), np.asarray(room.wall))
            else:
                alb = np.asarray(room.wall)
            take(t, np.asarray(n, float), alb)
        for box in room.boxes:
            lo, hi = np.asarray(box.lo), np.asarray(box.hi)
            t0 = (lo - o) / d
            t1 = (hi - o) / d
            tmin = np.minimum(t0, t1)
            tn = tmin.max(axis=-1)
            tf = np.maximum(t0, t1).min(axis=-1)
            hit = (tn <= tf) & (tf > 0)
            face = tmin.argmax(axis=-1)
            n = np.zeros((h, w, 3))
            sgn = -np.sign(np.take_along_axis(d, face[..., None], axis=-1)[..., 0])
            np.put_along_axis(n, face[..., None], sgn[..., None], axis=-1)
            take(np.where(hit, tn, np.inf), n, np.asarray(box.colour), FURNITURE, box.ir_dropout)
    lam = np.clip(normal @ LIGHT_WORLD, 0, 1)
    shade = 0.45 + 0.55 * lam
    colour = (albedo * shade[..., None]).astype(np.float32)
    # Kinect v1 loses surfaces seen at grazing angles (far floor, side walls)
    view = d / np.linalg.norm(d, axis=-1, keepdims=True)
    cos = np.abs(np.sum(normal * view, axis=-1))
    drop = np.maximum(drop, np.clip((0.2 - cos) / 0.2, 0, 1) * 0.7)
    return SceneBuffers(best.astype(np.float32), colour, label, drop.astype(np.float32))
