"""Ellipsoid fits to body-part point clouds and the reverse-tree upper-body model (III.C.4).

Iterative moment analysis: mean and covariance of a part's 3-D points, eigen-decomposition, trim
points beyond `k_sigma` (Mahalanobis), repeat until the inlier set stops changing.

Semi-axes from eigenvalues. A *solid* ellipsoid with semi-axis a has variance a^2/5 along it. A
depth camera sees only the *visible surface*: the front half, sampled uniformly in the image plane
(pixel grid), not on the surface. For a sphere of radius a seen along z this gives, exactly,
var(x) = var(y) = a^2/4 (a uniform disc) and var(z) = a^2/18 with the mean surface point 2a/3 in
front of the centre (E[z] = 2a/3, E[z^2] = a^2/2). An ellipsoid is an affine image of a sphere, so
the same holds along its principal axes when one is aligned with the line of sight. For oblique
parts each eigen-axis i gets the factor 4 + 14 c_i^2, c_i = |cos| of its angle with the line of
sight, and the centre moves back along the line of sight by 2/3 of the depth semi-extent. Sensor
noise variance (`noise_sigma_m`^2) is subtracted along the line of sight first.

Frames: OpenCV camera frame, metres (x right, y down, z forward), camera at the origin.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace

import numpy as np

from schemas.vocab import PARTS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Ellipsoid:
    """One body part. center (3,) m; axes (3,) semi-axes m, descending; rotation (3, 3) with
    columns the unit axis directions (right-handed); n_points: inliers used; estimated: True when
    the part was not fitted on this frame's data but placed from its last fit and neighbours."""

    part: str
    center: np.ndarray
    axes: np.ndarray
    rotation: np.ndarray
    n_points: int
    estimated: bool = False

    def end_points(self) -> tuple[np.ndarray, np.ndarray]:
        """Both ends of the major axis, (3,) each."""
        d = self.rotation[:, 0] * self.axes[0]
        return self.center - d, self.center + d


def _eig_sorted(cov: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w, v = np.linalg.eigh(cov)
    order = np.argsort(w)[::-1]
    w = np.clip(w[order], 0.0, None)
    v = v[:, order]
    if np.linalg.det(v) < 0:
        v[:, 2] = -v[:, 2]
    return w, v


#: Keeps the trimming's covariance invertible for a planar part (m^2).
_RIDGE = np.eye(3) * 1e-8


def _cov(q: np.ndarray) -> np.ndarray:
    """np.cov(q, rowvar=False) of (N, 3) float64 points, N >= 2, by numpy's own arithmetic in
    the same order (the same bits), without its argument handling: the trimming calls it up to
    eight times per part, on the declaring frame's latency path."""
    x = np.array(q).T
    x -= x.mean(axis=1)[:, None]
    c = np.dot(x, x.T.conj())
    c *= np.true_divide(1, q.shape[0] - 1)
    return c


def trimmed_moments(
    points: np.ndarray, *, k_sigma: float = 2.5, max_iter: int = 8, min_points: int = 10
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Iterative moment analysis with Mahalanobis trimming.

    points : (N, 3) float metres. Returns (mean (3,), cov (3, 3), inlier mask (N,)) or None when
    fewer than `min_points` points remain.
    """
    if k_sigma <= 0:
        raise ValueError(f"k_sigma: must be > 0, got {k_sigma}")
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    p_ok = np.all(np.isfinite(p), axis=1)
    inl = p_ok.copy()
    if inl.sum() < min_points:
        return None
    for _ in range(max_iter):
        q = p[inl]
        mean = q.mean(axis=0)
        cov = _cov(q) + _RIDGE
        d = p - mean
        m2 = np.einsum("ij,jk,ik->i", d, np.linalg.inv(cov), d)
        new = p_ok & (m2 <= k_sigma**2)
        if new.sum() < min_points:
            break
        if np.array_equal(new, inl):
            break
        inl = new
    q = p[inl]
    mean = q.mean(axis=0)
    cov = _cov(q)
    return mean, cov, inl


def fit_ellipsoid(
    points: np.ndarray,
    *,
    part: str = "",
    surface: bool = True,
    k_sigma: float = 3.5,
    noise_sigma_m: float = 0.0,
    min_points: int = 10,
) -> Ellipsoid | None:
    """Fit an ellipsoid to `points` (N, 3) metres, camera frame. See the module docstring.

    surface=True treats the points as the camera-visible surface (depth camera data);
    surface=False as samples of a solid ellipsoid. Returns None with too few points.
    """
    mom = trimmed_moments(points, k_sigma=k_sigma, min_points=min_points)
    if mom is None:
        return None
    mean, cov, inl = mom
    n = int(inl.sum())
    if not surface:
        w, v = _eig_sorted(cov)
        return Ellipsoid(part, mean, np.sqrt(5.0 * w), v, n)
    u = mean / max(np.linalg.norm(mean), 1e-9)
    if noise_sigma_m > 0:
        cov = cov - np.outer(u, u) * min(noise_sigma_m**2, 0.9 * float(u @ cov @ u))
    w, v = _eig_sorted(cov)
    c = np.abs(v.T @ u)
    axes = np.sqrt(w * (4.0 + 14.0 * c**2))
    depth_extent = float(np.sqrt(np.sum((c * axes) ** 2)))
    center = mean + u * (2.0 / 3.0) * depth_extent
    order = np.argsort(axes)[::-1]
    v = v[:, order]
    if np.linalg.det(v) < 0:
        v[:, 2] = -v[:, 2]
    return Ellipsoid(part, center, axes[order], v, n)


def sample_ellipsoid_surface(
    center: np.ndarray,
    axes: np.ndarray,
    rotation: np.ndarray,
    *,
    n: int = 2000,
    visible_only: bool = True,
    rng: np.random.Generator | None = None,
) -> np.ndarray:
    """Points on an ellipsoid surface, (n', 3). With visible_only, keeps the camera-facing half,
    sampled uniformly in the image plane like a depth camera (ray casting from the origin)."""
    rng = np.random.default_rng(0) if rng is None else rng
    center = np.asarray(center, float)
    axes = np.asarray(axes, float)
    rotation = np.asarray(rotation, float)
    if not visible_only:
        g = rng.normal(size=(n, 3))
        g /= np.linalg.norm(g, axis=1, keepdims=True)
        return center + (g * axes) @ rotation.T
    # Cast rays through a box in the image plane around the projected ellipsoid.
    r = float(axes.max())
    z0 = center[2]
    xs = rng.uniform(center[0] / z0 - 1.2 * r / z0, center[0] / z0 + 1.2 * r / z0, n * 4)
    ys = rng.uniform(center[1] / z0 - 1.2 * r / z0, center[1] / z0 + 1.2 * r / z0, n * 4)
    d = np.stack([xs, ys, np.ones_like(xs)], axis=1)
    # In the ellipsoid's unit-sphere frame: x' = A^-1 R^T (t d - c); solve |x'|^2 = 1 for t.
    m = rotation.T / axes[:, None]
    dd = d @ m.T
    cc = m @ (-center)
    a = np.sum(dd * dd, axis=1)
    b = 2 * dd @ cc
    c0 = cc @ cc - 1.0
    disc = b * b - 4 * a * c0
    ok = disc > 0
    t = (-b[ok] - np.sqrt(disc[ok])) / (2 * a[ok])
    pts = d[ok] * t[:, None]
    return pts[:n]


# ---------------------------------------------------------------------------------------------
# Reverse tree: parent -> children at joints.

#: child part -> (parent part, joint name).
TREE: dict[str, tuple[str, str]] = {
    "head": ("upper_trunk", "neck"),
    "lower_trunk": ("upper_trunk", "waist"),
    "left_upper_arm": ("upper_trunk", "left_shoulder"),
    "right_upper_arm": ("upper_trunk", "right_shoulder"),
    "left_lower_arm": ("left_upper_arm", "left_elbow"),
    "right_lower_arm": ("right_upper_arm", "right_elbow"),
}


def _up_axis(e: Ellipsoid, up: np.ndarray) -> np.ndarray:
    a = e.rotation[:, 0]
    return a if a @ up >= 0 else -a


def joint_positions(parts: dict[str, Ellipsoid], gravity: np.ndarray) -> dict[str, np.ndarray]:
    """Joint locations (3,) from the parent ellipsoids. `gravity` (3,) unit vector of down.

    The upper trunk's joints lie on its surface: neck at the top of the vertical extent, waist at
    the bottom, shoulders at the top corners along its lateral axis (person's left = the lateral
    direction pointing to image right when the person faces the camera).
    """
    up = -np.asarray(gravity, float)
    up /= np.linalg.norm(up)
    j: dict[str, np.ndarray] = {}
    ut = parts.get("upper_trunk")
    if ut is not None:
        # Vertical half-extent of the trunk ellipsoid along `up`.
        h = float(np.sqrt(np.sum((ut.rotation.T @ up * ut.axes) ** 2)))
        top = ut.center + up * h
        j["neck"] = top
        j["waist"] = ut.center - up * h
        # Lateral: horizontal axis most perpendicular to the line of sight.
        cand = ut.rotation - np.outer(up, up @ ut.rotation)
        los = ut.center / np.linalg.norm(ut.center)
        lat_i = int(np.argmax(np.linalg.norm(cand, axis=0) - np.abs(los @ cand)))
        lat = cand[:, lat_i] / max(np.linalg.norm(cand[:, lat_i]), 1e-9)
        if lat[0] < 0:  # image-right (camera +x) is the person's left when facing the camera
            lat = -lat
        w = float(np.sqrt(np.sum((ut.rotation.T @ lat * ut.axes) ** 2)))
        shoulder_h = top - up * 0.25 * h
        j["left_shoulder"] = shoulder_h + lat * w
        j["right_shoulder"] = shoulder_h - lat * w
    for side in ("left", "right"):
        ua = parts.get(f"{side}_upper_arm")
        if ua is not None:
            j[f"{side}_elbow"] = ua.center - _up_axis(ua, up) * ua.axes[0]
    return j


@dataclass
class ReverseTreeModel:
    """The seven ellipsoids joined at their joints (paper III.C.4).

    `build` snaps each child in `snap_parts` (the arms: their proximal ends are well defined)
    to its parent's joint when within `snap_tol_m`; head and lower trunk are measured more
    reliably than the trunk-derived neck and waist joints, so they keep their fits and only their
    joint gaps are recorded (`gaps_`, metres). A part with no fit is placed from its last fit
    relative to its parent (flag `estimated`).
    """

    snap_tol_m: float = 0.06
    snap_parts: tuple[str, ...] = (
        "left_upper_arm",
        "right_upper_arm",
        "left_lower_arm",
        "right_lower_arm",
    )
    last_local_: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = field(default_factory=dict)
    gaps_: dict[str, float] = field(default_factory=dict)

    def build(self, fits: dict[str, Ellipsoid | None], gravity: np.ndarray) -> dict[str, Ellipsoid]:
        up = -np.asarray(gravity, float)
        up /= np.linalg.norm(up)
        parts: dict[str, Ellipsoid] = {k: v for k, v in fits.items() if v is not None}
        if "upper_trunk" not in parts:
            return parts
        for child in (
            "head",
            "lower_trunk",
            "left_upper_arm",
            "right_upper_arm",
            "left_lower_arm",
            "right_lower_arm",
        ):
            parent, joint = TREE[child]
            joints = joint_positions(parts, gravity)
            jp = joints.get(joint)
            e = parts.get(child)
            if e is None:
                est = self._estimate(child, parts.get(parent), jp)
                if est is not None:
                    parts[child] = est
                continue
            if jp is None:
                continue
            if child in ("head", "lower_trunk"):
                h = float(np.sqrt(np.sum((e.rotation.T @ up * e.axes) ** 2)))
                prox = e.center + (up if child == "lower_trunk" else -up) * h
            else:
                ends = e.end_points()
                prox = min(ends, key=lambda q: float(np.linalg.norm(q - jp)))
            gap = jp - prox
            self.gaps_[child] = float(np.linalg.norm(gap))
            if child in self.snap_parts and np.linalg.norm(gap) <= self.snap_tol_m:
                parts[child] = replace(e, center=e.center + gap)
            self._remember(child, parts[child], parts[parent], jp)
        return parts

    def complete(self, parts: dict[str, Ellipsoid], gravity: np.ndarray) -> dict[str, Ellipsoid]:
        """`parts` with every part of PARTS present (see `complete_tree`)."""
        return complete_tree(parts, gravity)

    def _remember(self, child: str, e: Ellipsoid, parent: Ellipsoid, jp: np.ndarray) -> None:
        r = parent.rotation
        self.last_local_[child] = (r.T @ (e.center - jp), e.axes.copy(), r.T @ e.rotation)

    def _estimate(
        self, child: str, parent: Ellipsoid | None, jp: np.ndarray | None
    ) -> Ellipsoid | None:
        if parent is None or jp is None or child not in self.last_local_:
            return None
        off, axes, rot = self.last_local_[child]
        r = parent.rotation
        return Ellipsoid(child, jp + r @ off, axes, r @ rot, 0, estimated=True)


def _frame_up(up: np.ndarray, toward_cam: np.ndarray) -> np.ndarray:
    """Rotation with columns (up, lateral, frontal) for a default part."""
    f = toward_cam - up * (toward_cam @ up)
    f /= max(np.linalg.norm(f), 1e-9)
    lat = np.cross(up, f)
    return np.stack([up, lat, f], axis=1)


#: Default parts (offset from joint along -up in m, semi-axes) used when a part was never seen.
_DEFAULTS = {
    "head": ("neck", -0.11, (0.11, 0.085, 0.08)),
    "lower_trunk": ("waist", 0.11, (0.17, 0.14, 0.10)),
    "left_upper_arm": ("left_shoulder", 0.15, (0.15, 0.045, 0.045)),
    "right_upper_arm": ("right_shoulder", 0.15, (0.15, 0.045, 0.045)),
    "left_lower_arm": ("left_elbow", 0.13, (0.13, 0.037, 0.037)),
    "right_lower_arm": ("right_elbow", 0.13, (0.13, 0.037, 0.037)),
}


def complete_tree(parts: dict[str, Ellipsoid], gravity: np.ndarray) -> dict[str, Ellipsoid]:
    """All seven parts: those still missing after `build` get anthropometric defaults at their
    joints (estimated=True); with no upper trunk, one is placed under the head (or at 2 m)."""
    up = -np.asarray(gravity, float)
    up /= np.linalg.norm(up)
    out = dict(parts)
    if "upper_trunk" not in out:
        head = out.get("head")
        c = head.center - up * 0.35 if head is not None else np.array([0.0, 0.0, 2.0])
        out["upper_trunk"] = Ellipsoid(
            "upper_trunk",
            c,
            np.array([0.2, 0.17, 0.10]),
            _frame_up(up, -c / np.linalg.norm(c)),
            0,
            True,
        )
    for part in (
        "head",
        "lower_trunk",
        "left_upper_arm",
        "right_upper_arm",
        "left_lower_arm",
        "right_lower_arm",
    ):
        if part in out:
            continue
        joint, off, axes = _DEFAULTS[part]
        jp = joint_positions(out, gravity).get(joint)
        if jp is None:
            jp = out["upper_trunk"].center
        c = jp - up * off
        out[part] = Ellipsoid(
            part, c, np.array(axes, float), _frame_up(up, -c / np.linalg.norm(c)), 0, True
        )
    return {p: out[p] for p in PARTS}
