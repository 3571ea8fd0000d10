"""Ray-cast primitives of the synthetic body: capsules, elliptic capsules and ellipsoids.

Every primitive is one canonical shape, a capsule of radius 1 around the local y segment
[-h, h], seen through a per-axis scale S and a rotation R:

    p = centre + R @ (S * q),   q on the canonical capsule.

- round capsule (limbs, neck): S = (r, r, r), h = half_length / r;
- elliptic capsule (trunks, hands, feet; a flattened box with rounded ends): S = (rx, ry, rz);
- ellipsoid (head, hair): h = 0, S = semi-axes.

All work happens in the OpenCV camera frame (metres): rays leave the origin with direction
(x', y', 1), so the ray parameter t equals the depth z. `cast` solves the capsule quadratic only
inside the primitive's projected bounding box, which keeps a whole body at a few milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Primitive:
    """One posed body primitive in the camera frame.

    centre : (3,) metres. rotation : (3, 3), columns = local x, y (axis), z axes.
    scale : (3,) metres per canonical unit. half_length : canonical half length h >= 0.
    material : material index of the surface (see world.render); `material2` is used where the
    canonical y is below `split_y` (a sleeve ending on the upper arm, a waistband).
    clip : optional (4,) half-space (n, d) in canonical coordinates; only points with
    n . q >= d are surface (hair covers the top and back of the head, not the face).
    """

    name: str
    centre: np.ndarray
    rotation: np.ndarray
    scale: np.ndarray
    half_length: float
    material: int
    material2: int = -1
    split_y: float = -np.inf
    clip: tuple[float, float, float, float] | None = None

    @property
    def axis_end_points(self) -> tuple[np.ndarray, np.ndarray]:
        """World (camera-frame) end points of the capsule segment, (3,) each."""
        a = self.rotation[:, 1] * (self.half_length * self.scale[1])
        return self.centre - a, self.centre + a

    def transformed(self, rot: np.ndarray, trans: np.ndarray) -> Primitive:
        """This primitive after p -> rot @ p + trans (e.g. world -> camera)."""
        return Primitive(
            self.name,
            rot @ self.centre + trans,
            rot @ self.rotation,
            self.scale,
            self.half_length,
            self.material,
            self.material2,
            self.split_y,
            self.clip,
        )


def make_capsule(
    name: str,
    a: np.ndarray,
    b: np.ndarray,
    radius: float,
    material: int,
    *,
    forward: np.ndarray | None = None,
    scale_xz: tuple[float, float] | None = None,
    cap: float | None = None,
    material2: int = -1,
    split_frac: float | None = None,
) -> Primitive:
    """Capsule from end point `a` to `b` (3,) with `radius`, or elliptic when `scale_xz` is given.

    forward : (3,) direction of the local z (front) axis, made orthogonal to the segment.
    scale_xz : (rx, rz) cross-section semi-axes; `cap` the height of the rounded ends.
    split_frac : fraction of the length from `a` below which `material2` is used.
    """
    a = np.asarray(a, float)
    b = np.asarray(b, float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    y = axis / max(length, 1e-9)
    if forward is None:
        forward = np.array([0.0, 0.0, -1.0]) if abs(y[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    z = np.asarray(forward, float) - y * float(np.dot(forward, y))
    if np.linalg.norm(z) < 1e-6:
        z = np.cross(y, [1.0, 0.0, 0.0])
    z = z / np.linalg.norm(z)
    x = np.cross(y, z)
    rot = np.stack([x, y, z], axis=1)
    if scale_xz is None:
        scale = np.array([radius, radius, radius])
    else:
        scale = np.array([scale_xz[0], cap if cap is not None else min(scale_xz), scale_xz[1]])
    h = 0.5 * length / scale[1]
    split = -np.inf
    if split_frac is not None and material2 >= 0:
        split = -h + 2.0 * h * split_frac
    return Primitive(name, 0.5 * (a + b), rot, scale, h, material, material2, split)


def make_ellipsoid(
    name: str,
    centre: np.ndarray,
    rotation: np.ndarray,
    semi_axes,
    material: int,
    *,
    clip: tuple[float, float, float, float] | None = None,
) -> Primitive:
    """Ellipsoid with `semi_axes` (3,) along the columns of `rotation` (3, 3)."""
    return Primitive(
        name,
        np.asarray(centre, float),
        np.asarray(rotation, float),
        np.asarray(semi_axes, float),
        0.0,
        material,
        clip=clip,
    )


@dataclass
class Intrinsics:
    """Pinhole intrinsics of a width x height image (pixels)."""

    width: int = 640
    height: int = 480
    fx: float = 525.0
    fy: float = 525.0
    cx: float = 319.5
    cy: float = 239.5

    def as_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
        }

    def ray_xy(self) -> tuple[np.ndarray, np.ndarray]:
        """(W,) x/z and (H,) y/z of each pixel's ray, float32."""
        rx = (np.arange(self.width, dtype=np.float32) - np.float32(self.cx)) / np.float32(self.fx)
        ry = (np.arange(self.height, dtype=np.float32) - np.float32(self.cy)) / np.float32(self.fy)
        return rx, ry


def project_bbox(
    prim: Primitive, intr: Intrinsics, *, pad: int = 1
) -> tuple[int, int, int, int] | None:
    """Pixel box (v0, v1, u0, u1), end-exclusive, that contains the primitive; None if off-image."""
    a, b = prim.axis_end_points
    r = float(np.max(prim.scale))
    pts = np.stack([a, b])
    lo = pts.min(axis=0) - r
    hi = pts.max(axis=0) + r
    if hi[2] <= 0.05:
        return None
    zmin = max(lo[2], 0.05)
    xs = np.array([lo[0], hi[0]])
    ys = np.array([lo[1], hi[1]])
    zs = np.array([zmin, hi[2]])
    us = intr.fx * xs[:, None] / zs[None, :] + intr.cx
    vs = intr.fy * ys[:, None] / zs[None, :] + intr.cy
    u0 = max(int(np.floor(us.min())) - pad, 0)
    u1 = min(int(np.ceil(us.max())) + pad + 1, intr.width)
    v0 = max(int(np.floor(vs.min())) - pad, 0)
    v1 = min(int(np.ceil(vs.max())) + pad + 1, intr.height)
    if u0 >= u1 or v0 >= v1:
        return None
    return v0, v1, u0, u1


def cast(prim: Primitive, rx: np.ndarray, ry: np.ndarray):
    """Intersect the rays of a pixel box with one primitive.

    rx : (w,) float32 x/z of the box columns; ry : (h,) float32 y/z of the box rows.
    Returns (t, normal, q_y) or None: t (h, w) float32 depth in metres (inf = miss),
    normal (3, h, w) unit camera-frame surface normal, q_y (h, w) canonical axial coordinate.
    """
    m = (prim.rotation / prim.scale[None, :]).T.astype(np.float32)  # S^-1 R^T
    o = -(m @ prim.centre.astype(np.float32))
    d = [m[i, 0] * rx[None, :] + m[i, 1] * ry[:, None] + m[i, 2] for i in range(3)]
    h = np.float32(prim.half_length)
    ox, oy, oz = (np.float32(v) for v in o)
    dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2]
    if h > 0:
        a = d[0] * d[0] + d[2] * d[2]
        b = ox * d[0] + oz * d[2]
        c = ox * ox + oz * oz - 1.0
        disc = b * b - a * c
        hit = disc >= 0
        if not hit.any():
            return None
        with np.errstate(invalid="ignore", divide="ignore"):
            t = (-b - np.sqrt(np.maximum(disc, 0))) / a
        y = oy + t * d[1]
        capped = np.abs(y) > h
        yc = np.where(y > 0, h, -h)
        ocy = oy - yc
        bs = ox * d[0] + ocy * d[1] + oz * d[2]
        cs = ox * ox + ocy * ocy + oz * oz - 1.0
        disc_s = bs * bs - dd * cs
        t_cap = (-bs - np.sqrt(np.maximum(disc_s, 0))) / dd
        hit &= ~capped | (disc_s >= 0)
        t = np.where(capped, t_cap, t)
    else:
        b = ox * d[0] + oy * d[1] + oz * d[2]
        c = ox * ox + oy * oy + oz * oz - 1.0
        disc = b * b - dd * c
        hit = disc >= 0
        if not hit.any():
            return None
        t = (-b - np.sqrt(np.maximum(disc, 0))) / dd
    hit &= t > 0
    qx = ox + t * d[0]
    qy = oy + t * d[1]
    qz = oz + t * d[2]
    if prim.clip is not None:
        n0, n1, n2, dc = prim.clip
        hit &= (n0 * qx + n1 * qy + n2 * qz) >= dc
    if not hit.any():
        return None
    ny = qy - np.clip(qy, -h, h) if h > 0 else qy
    # canonical normal -> camera frame: R S^-1 n
    nm = (prim.rotation / prim.scale[None, :]).astype(np.float32)
    n = [nm[i, 0] * qx + nm[i, 1] * ny + nm[i, 2] * qz for i in range(3)]
    inv = 1.0 / np.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2] + 1e-12)
    t = np.where(hit, t, np.float32(np.inf))
    return t, (n[0] * inv, n[1] * inv, n[2] * inv), qy
