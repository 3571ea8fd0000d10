"""Z-buffer compositing of posed primitives over the pre-rendered room.

Each primitive is ray-cast only inside its projected bounding box (world.primitives.cast); the
nearest surface wins. Surfaces carry a material (albedo BGR 0..1, truth label, IR dropout
probability); colour is Lambert-shaded with the room's light.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from schemas.vocab import TRUTH_LABELS

from .body import BodyShape
from .pose import SURFACES
from .primitives import Intrinsics, Primitive, cast, project_bbox
from .scene import SceneBuffers


@dataclass
class Materials:
    """Material table; index 0 is "room". albedo (N, 3) float32 BGR, label (N,) uint8,
    ir_dropout (N,) float32 probability of no depth reading."""

    albedo: np.ndarray
    label: np.ndarray
    ir_dropout: np.ndarray


def _ir_dropout(surface: str, colour) -> float:
    lum = float(np.mean(colour))
    if surface == "hair":  # hair scatters the projector pattern; dark hair most
        return float(np.clip(0.75 - 0.6 * lum, 0.2, 0.75))
    if surface in ("shirt", "trousers", "shoes", "jacket", "skirt"):
        return float(np.clip((0.22 - lum) / 0.22, 0.0, 1.0)) * 0.45
    return 0.01


def build_materials(people: list[tuple[BodyShape, str | None]]):
    """Materials of several people. Each entry: (body, label override or None).

    Returns (Materials, [per-person dict (part label, surface) -> material index]).
    """
    albedo, label, drop = [np.zeros(3)], [0], [0.0]
    maps = []
    for body, override in people:
        m = {}
        for part, surface in SURFACES:
            colour = getattr(body, surface)
            m[part, surface] = len(albedo)
            albedo.append(np.asarray(colour))
            label.append(TRUTH_LABELS.index(override or part))
            drop.append(_ir_dropout(surface, colour))
        maps.append(m)
    if len(albedo) > 255:
        raise ValueError("people: too many materials for a uint8 material buffer")
    return Materials(
        np.array(albedo, np.float32), np.array(label, np.uint8), np.array(drop, np.float32)
    ), maps


@dataclass
class Composite:
    """One frame's geometric truth before the sensor model.

    z (H, W) float32 metres (inf = nothing), colour (H, W, 3) float32 BGR 0..1,
    label (H, W) uint8, ir_dropout (H, W) float32, box (v0, v1, u0, u1) around all people
    (None when no primitive is visible)."""

    z: np.ndarray
    colour: np.ndarray
    label: np.ndarray
    ir_dropout: np.ndarray
    box: tuple[int, int, int, int] | None


def composite(
    prims: list[Primitive],
    scene: SceneBuffers,
    mats: Materials,
    intr: Intrinsics,
    light_cam: np.ndarray,
    *,
    timings: dict | None = None,
) -> Composite:
    """Render camera-frame primitives over the room buffers."""
    import time

    rx_all, ry_all = intr.ray_xy()
    z = scene.z.copy()
    mat = np.zeros(z.shape, np.uint8)
    shade = np.zeros(z.shape, np.float32)
    lx, ly, lz = (np.float32(v) for v in light_cam)
    box = None
    for p in prims:
        t0 = time.perf_counter()
        bb = project_bbox(p, intr)
        if bb is None:
            continue
        v0, v1, u0, u1 = bb
        res = cast(p, rx_all[u0:u1], ry_all[v0:v1])
        if res is not None:
            t, n, qy = res
            zs = z[v0:v1, u0:u1]
            win = t < zs
            if win.any():
                zs[win] = t[win]
                mi = (
                    p.material
                    if p.material2 < 0
                    else np.where(qy < p.split_y, p.material2, p.material)[win]
                )
                mat[v0:v1, u0:u1][win] = mi
                lam = np.maximum(n[0] * lx + n[1] * ly + n[2] * lz, 0)
                shade[v0:v1, u0:u1][win] = (0.42 + 0.58 * lam)[win]
                box = (
                    bb
                    if box is None
                    else (min(box[0], v0), max(box[1], v1), min(box[2], u0), max(box[3], u1))
                )
        if timings is not None:
            timings[p.name] = timings.get(p.name, 0.0) + (time.perf_counter() - t0) * 1e3
    colour = scene.colour.copy()
    label = scene.label.copy()
    drop = scene.ir_dropout.copy()
    if box is not None:
        v0, v1, u0, u1 = box
        mb = mat[v0:v1, u0:u1]
        person = mb > 0
        idx = mb[person]
        colour[v0:v1, u0:u1][person] = mats.albedo[idx] * shade[v0:v1, u0:u1][person][:, None]
        label[v0:v1, u0:u1][person] = mats.label[idx]
        drop[v0:v1, u0:u1][person] = mats.ir_dropout[idx]
    return Composite(z, colour, label, drop, box)
