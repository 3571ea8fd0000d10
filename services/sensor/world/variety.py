"""The varied training worlds (`SyntheticWorld(variety=True)`): a script drawn more widely than
`sample_script` draws it, in everything a learned segmenter must not depend on.

Body (body.widen_body), camera mount, distance, light and a second person as before; then the
wardrobe (world.wardrobe: skirts and dresses, open jackets over shirts of another colour, wide
sleeves and baggy tops, long hair over the shoulders) and furniture beside and in front of the
user (a chair, a table edge, a shelf). Every draw comes from the one generator passed in, so a
world is deterministic in its seed. The holds (poses) are kept; their truth is re-measured on
the new body. World frame as in world.scene (metres, Y down).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .body import CLOTH_COLOURS, TROUSER_COLOURS, BodyShape, _pick, widen_body
from .primitives import Intrinsics
from .scene import Box, Camera, Room
from .script import InteractionScript, Walker

#: How often each piece appears in a varied world.
P_SKIRT, P_DRESS, P_JACKET, P_LONG_HAIR, P_LOOSE = 0.3, 0.4, 0.3, 0.3, 0.35
P_CHAIR, P_TABLE, P_SHELF = 0.4, 0.35, 0.35
#: nearest a table edge may come to the camera (m): the Kinect reads nothing nearer
TABLE_MIN_Z = 0.6

_WOODS = np.array([[0.25, 0.40, 0.55], [0.15, 0.25, 0.35], [0.55, 0.65, 0.75], [0.2, 0.2, 0.2]])


def _distinct(rng: np.random.Generator, table: np.ndarray, other, min_dist: float = 0.2):
    """A colour of `table` at least `min_dist` (BGR 0..1, Euclidean) from `other`."""
    c = _pick(rng, table)
    for _ in range(20):
        if np.linalg.norm(np.subtract(c, other)) >= min_dist:
            break
        c = _pick(rng, table)
    return c


def dress(rng: np.random.Generator, b: BodyShape) -> BodyShape:
    """`b` in a drawn outfit: a skirt (some of them a dress, the top in the skirt's colour)
    with bare legs or tights, an open jacket, loose clothes and long hair, each on its own."""
    kw: dict = {}
    if rng.random() < P_SKIRT:
        kw["skirt_length"] = b.hip_height * float(rng.uniform(0.3, 0.7))
        kw["skirt"] = _pick(rng, np.concatenate([CLOTH_COLOURS, TROUSER_COLOURS]))
        bare = rng.random() < 0.5
        kw["trousers"] = b.skin if bare else _pick(rng, TROUSER_COLOURS[[1, 4]], 0.02)
        if rng.random() < P_DRESS:
            kw["shirt"], kw["shirt_tucked"] = kw["skirt"], True
    if rng.random() < P_JACKET:
        kw["jacket_length"] = float(rng.uniform(0.08, 0.26))
        kw["jacket"] = _distinct(rng, np.concatenate([CLOTH_COLOURS, TROUSER_COLOURS]), b.shirt)
        kw["sleeve_fraction"] = float(rng.uniform(0.6, 0.95))
    if rng.random() < P_LOOSE:
        kw["loose"] = float(rng.uniform(0.1, 0.45))
    if rng.random() < P_LONG_HAIR:
        kw["hair_length"] = float(rng.uniform(0.05, 0.3))
    return replace(b, **kw)


def furniture_near(rng: np.random.Generator, x: float, z: float) -> tuple[Box, ...]:
    """Furniture around a user standing at world (x, z): a chair beside them, a table whose
    far edge is 0.3-0.5 m in front of them (between them and the camera, hiding part of the
    legs and hips from a camera above it), a shelf beside or just behind them."""
    boxes: list[Box] = []
    if rng.random() < P_CHAIR:
        side = float(rng.choice([-1, 1]))
        cx, cz = x + side * float(rng.uniform(0.45, 0.9)), z + float(rng.uniform(-0.3, 0.3))
        seat, half = float(rng.uniform(0.42, 0.5)), float(rng.uniform(0.2, 0.25))
        c = _pick(rng, _WOODS, 0.04)
        boxes.append(Box((cx - half, -seat, cz - half), (cx + half, -seat + 0.05, cz + half), c))
        back = cz + half * float(rng.choice([-1, 1]))  # the backrest behind or in front
        boxes.append(
            Box((cx - half, -seat - 0.45, back - 0.03), (cx + half, -seat, back + 0.03), c)
        )
        for dx in (-half + 0.02, half - 0.02):
            for dz in (-half + 0.02, half - 0.02):
                boxes.append(
                    Box(
                        (cx + dx - 0.02, -seat, cz + dz - 0.02),
                        (cx + dx + 0.02, 0.0, cz + dz + 0.02),
                        c,
                    )
                )
    if rng.random() < P_TABLE and z - 0.3 - 0.4 >= TABLE_MIN_Z:
        far = z - float(rng.uniform(0.3, 0.5))
        near = max(far - float(rng.uniform(0.4, 0.8)), TABLE_MIN_Z)
        cx, half = x + float(rng.uniform(-0.4, 0.4)), float(rng.uniform(0.4, 0.8))
        top = float(rng.uniform(0.7, 0.78))
        c = _pick(rng, _WOODS, 0.04)
        boxes.append(Box((cx - half, -top, near), (cx + half, -top + 0.04, far), c))
        for lx in (cx - half + 0.03, cx + half - 0.06):
            boxes.append(Box((lx, -top, far - 0.06), (lx + 0.03, 0.0, far - 0.03), c))
    if rng.random() < P_SHELF:
        side = float(rng.choice([-1, 1]))
        cx = x + side * float(rng.uniform(0.5, 1.1))
        cz = z + float(rng.uniform(-0.1, 0.6))
        hw, height = float(rng.uniform(0.3, 0.5)), float(rng.uniform(1.2, 1.9))
        boxes.append(
            Box(
                (cx - hw, -height, cz),
                (cx + hw, 0.0, cz + 0.32),
                _pick(rng, np.concatenate([_WOODS, CLOTH_COLOURS[:6]]), 0.04),
            )
        )
    return tuple(boxes)


def vary_script(
    script: InteractionScript, rng: np.random.Generator
) -> tuple[InteractionScript, np.ndarray]:
    """The script with a wider draw of what a learned segmenter must not depend on: the body
    (body.widen_body) in a drawn outfit (`dress`), camera height 0.75-1.55 m and pitch -5..20
    deg (down), the person at 1.0-3.0 m, the light from anywhere in the upper half-space and
    dimmer or brighter, in half the draws a second person standing or walking 0.3-1.2 m behind
    the user, and furniture near the user (`furniture_near`).

    Returns (script, light direction (3,) unit, world frame, scaled by the light's strength).
    """
    body = widen_body(rng, script.body)
    cam = Camera(
        float(rng.uniform(0.75, 1.55)),
        float(rng.uniform(-5.0, 20.0)),
        float(rng.uniform(-2.0, 2.0)),
    )
    z = float(rng.uniform(1.0, 3.0))
    x = float(rng.uniform(-0.25, 0.25)) * z
    walker = script.walker
    if rng.random() < 0.5:
        x0 = float(rng.uniform(-1.5, 1.5))
        walker = Walker(
            widen_body(rng),
            float(rng.uniform(0.0, max(script.duration_s - 3, 0.1))),
            z + float(rng.uniform(0.3, 1.2)),
            x0,
            x0 + float(rng.choice([-1, 1]) * rng.uniform(0.3, 3.0)),
            float(rng.uniform(0.05, 1.2)),
        )
    d = rng.normal(0.0, 1.0, 3)
    d[1] = -abs(d[1]) - 0.3  # world +y is down: the light comes from above
    light = d / np.linalg.norm(d) * float(rng.uniform(0.6, 1.25))
    # drawn after the older draws, so a seed keeps its body, mount and light
    body = dress(rng, body)
    room: Room = replace(script.room, boxes=script.room.boxes + furniture_near(rng, x, z))
    varied = replace(script, body=body, camera=cam, x=x, z=z, walker=walker, room=room)
    return varied, light


def frames_person(script: InteractionScript, intr: Intrinsics) -> bool:
    """Whether the camera sees the standing person from above the head (12 cm over its top,
    for raised arms and sway) down to the hips, and the shoulders' width at either side: what an
    experimenter who sets the camera up for a study makes sure of. World frame as in
    world.scene (metres, Y down); `intr` in pixels."""
    b = script.body
    top = b.head_top_height + 0.12
    r, t = script.camera.world_to_camera()
    half = b.shoulder_half_width + 0.1
    for dx, height in ((-half, top), (half, top), (-half, b.hip_height), (half, b.hip_height)):
        x, y, z = r @ np.array([script.x + dx, -height, script.z]) + t
        if z <= 0:
            return False
        u, v = intr.fx * x / z + intr.cx, intr.fy * y / z + intr.cy
        if not (0 <= u < intr.width and 0 <= v < intr.height):
            return False
    return True
