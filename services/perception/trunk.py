"""Trunk orientation from its visible front surface: an elliptic-cylinder fit.

A moment (PCA) fit of the visible surface under-reads yaw: the camera sees the half of the trunk
between the two silhouette tangent points, whose chord turns by only theta (1 - b^2/a^2) for a
trunk of cross-section semi-axes a > b turned by theta (~0.6 theta for a human trunk), which is
the difference between T (< 3 deg) and N, or N and A (> 15 deg). So the horizontal cross-section is
fitted directly: points are projected on the horizontal plane (perpendicular to `down`) and an
ellipse (centre, a, b, yaw) is fitted to them by robust least squares on the geometric-like
residual |q|_E - 1 scaled by the ellipse size. The trunk's vertical axis (its lean) comes from the
moment fit's axis nearest the vertical. Camera frame, metres.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from .ellipsoids import Ellipsoid
from .trunk_front import measured_aspect, pca_yaw, quadratic_fit
from .trunk_visibility import rim_centre, slice_index, symmetric_columns

#: where `refine_trunk_orientation` centres the columns each method reads, unless told: "rims"
#: on the trunk's outermost slice ends, each slice kept symmetric about that centre
#: (`trunk_visibility`); "extent" on the middle of the whole visible extent. "slope" reads the
#: front's slope at that centre, where a 1 cm shift turns the yaw by ~4 deg, and an arm hiding
#: one rim shifts the extent's middle by that much. "rims" removes that bias on the renderer's
#: labels but cost the learned segmentation a hold's level on a fresh development seed, so both
#: methods stay "extent" (docs/nisa.md "Trunk yaw").
DEFAULT_COLUMNS = {"slope": "extent", "pca": "extent"}


def _basis(center: np.ndarray, down: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Horizontal lateral (image right) and horizontal depth (away from the camera) axes."""
    los = center / np.linalg.norm(center)
    lat = np.cross(down, los)
    lat /= np.linalg.norm(lat)
    if lat[0] < 0:
        lat = -lat
    dep = np.cross(lat, down)
    if dep @ los < 0:
        dep = -dep
    return lat, dep


def fit_cross_section(
    p: np.ndarray,
    q: np.ndarray,
    *,
    band: np.ndarray | None = None,
    aspect: float | None = 0.62,
    a0: float = 0.17,
    yaw0: float = 0.0,
    pc0: float | None = None,
    qc0: float | None = None,
) -> tuple[float, float, float, float, float]:
    """Fit (pc, qc, a, b, yaw) of an ellipse to points (p lateral, q depth-away) in metres.

    aspect : b/a fixed (human trunks: depth / width ~ 0.6-0.7), or None to fit b too. Fixing it
    keeps the fit well conditioned on a noisy visible arc (Kinect quantisation is ~2 cm at 2.7 m).
    band : optional (N,) int band index per point (slices along the trunk's long axis); each band
    beyond the first gets its own size factor (a chest wider than the waist, an ellipsoid's
    taper). yaw in radians, positive turning the lateral axis toward +q (image-right side
    farther away).
    """
    band = np.zeros(len(p), int) if band is None else np.asarray(band, int)
    nb = int(band.max()) + 1 if band.size else 1
    pc0 = float(np.median(p)) if pc0 is None else pc0
    b_guess = a0 * (aspect if aspect else 0.62)
    qc0 = float(np.median(q)) + 2.0 / 3.0 * b_guess if qc0 is None else qc0
    free_b = aspect is None

    def unpack(x):
        if free_b:
            return x[0], x[1], x[2], x[3], x[4], x[5:]
        return x[0], x[1], x[2], x[2] * aspect, x[3], x[4:]

    def resid(x):
        pc, qc, a, b, yaw, extra = unpack(x)
        sc = np.concatenate([[1.0], extra])[band]
        c, s = np.cos(yaw), np.sin(yaw)
        dp, dq = p - pc, q - qc
        u = c * dp + s * dq
        v = -s * dp + c * dq
        r = np.sqrt((u / (a * sc)) ** 2 + (v / (b * sc)) ** 2)
        return (r - 1.0) * np.sqrt(a * b) * sc

    head = [pc0, qc0, a0] + ([b_guess] if free_b else []) + [yaw0]
    lo = [pc0 - 0.15, qc0 - 0.15, 0.09] + ([0.05] if free_b else []) + [-1.4]
    hi = [pc0 + 0.15, qc0 + 0.15, 0.26] + ([0.16] if free_b else []) + [1.4]
    x0 = np.array(head + [1.0] * (nb - 1))
    lo += [0.5] * (nb - 1)
    hi += [1.6] * (nb - 1)
    x0 = np.clip(x0, np.array(lo) + 1e-6, np.array(hi) - 1e-6)
    sol = least_squares(resid, x0, bounds=(lo, hi), loss="soft_l1", f_scale=0.02, max_nfev=300)
    pc, qc, a, b, yaw, _ = unpack(sol.x)
    if b > a:  # keep a as the lateral (wider) semi-axis
        a, b = b, a
        yaw = yaw + np.pi / 2
    yaw = (yaw + np.pi / 2) % np.pi - np.pi / 2
    return float(pc), float(qc), float(a), float(b), float(yaw)


def trim_profile(
    p: np.ndarray, q: np.ndarray, *, k: float = 2.5, floor_m: float = 0.015, iters: int = 3
) -> np.ndarray:
    """(N,) bool inliers of a quadratic depth profile q = c0 + c1 p + c2 p^2 (iteratively
    re-fitted; residual beyond k robust sigmas, at least `floor_m`, is an outlier). A step that
    would keep fewer than 20 points is not taken: points in two depth layers (background or an
    arm labelled as trunk) put the fit between them, far from every point, and the next step
    would keep none."""
    keep = np.ones(p.size, bool)
    for _ in range(iters):
        if keep.sum() < 20:
            break
        c = quadratic_fit(p[keep], q[keep])
        r = q - np.polyval(c, p)
        sig = 1.4826 * float(np.median(np.abs(r[keep] - np.median(r[keep]))))
        new = np.abs(r) <= max(k * sig, floor_m)
        if np.array_equal(new, keep) or new.sum() < 20:
            break
        keep = new
    return keep


def chord_angle(theta: np.ndarray | float, k: float) -> np.ndarray:
    """World angle (rad) of the visible chord (between the silhouette tangent points) of an
    ellipse with squared aspect k = (b/a)^2 turned by theta: theta - atan(k tan theta). It is
    also the slope angle of the visible front at the silhouette's middle column."""
    theta = np.asarray(theta, float)
    return theta - np.arctan(k * np.tan(theta))


def invert_chord_angle(phi: float, k: float) -> float:
    """theta (rad, |theta| <= the turn where the chord angle peaks) with chord_angle = phi."""
    if not 0.0 < k < 1.0:
        raise ValueError(f"k must be in (0, 1), got {k!r}")
    t_max = float(np.arccos(np.sqrt(k / (1.0 + k))))  # where d/dtheta (theta - atan(k tan)) = 0
    grid = np.linspace(0.0, t_max, 256)
    f = chord_angle(grid, k)
    return float(np.sign(phi) * np.interp(abs(phi), f, grid))


def central_columns(p: np.ndarray, edge_keep: float) -> tuple[np.ndarray, float]:
    """(N,) bool of the lateral offsets `p` (m) within `edge_keep` of the half-extent about the
    middle, and that middle (m); the extent is the 2nd-98th percentile range (a few stray pixels
    do not widen it). The outer columns carry arm pixels and background at the rim."""
    lo, hi = np.percentile(p, [2.0, 98.0])
    mid = 0.5 * (lo + hi)
    return np.abs(p - mid) <= edge_keep * 0.5 * (hi - lo), float(mid)


def rim_columns(
    p: np.ndarray, band: np.ndarray, edge_keep: float, q: np.ndarray | None = None
) -> tuple[np.ndarray, float]:
    """(N,) bool of the columns symmetric about the rims' centre in each slice, and that centre
    (m), for points at lateral offsets p (m) in slices `band` (`trunk_visibility`);
    `central_columns` when the rims say nothing or leave fewer than 20 points. q: the points'
    depth offsets (m); when given, the rims are taken from the points on the trunk's smooth
    front only (`trim_profile`): pixels off it (an arm beside the hip taken as trunk,
    background at the rim) would widen a slice, and the outermost end would follow them."""
    on_front = np.ones(p.size, bool) if q is None else trim_profile(p - np.median(p), q)
    rc = rim_centre(p[on_front], band[on_front])
    if rc is not None:
        sel = symmetric_columns(p, band, rc[0], edge_keep=edge_keep)
        if sel.sum() >= 20:
            return sel, rc[0]
    return central_columns(p, edge_keep)


def slope_yaw(
    p: np.ndarray,
    q: np.ndarray,
    *,
    aspect: float = 0.62,
    edge_keep: float = 0.8,
    k_trim: float = 2.5,
    band: np.ndarray | None = None,
) -> float:
    """Yaw (rad) from the visible front's depth slope at the silhouette's middle column.

    p, q (N,) lateral / depth-away offsets, metres. A robust quadratic q(p) is fitted to the
    columns within `edge_keep` of the half-extent about the middle (the outer columns carry arm
    pixels and background at the rim); its slope at the middle is the chord angle, inverted
    exactly (`invert_chord_angle`) with the trunk's aspect. band: optional (N,) slice of each
    point along the long axis (`trunk_visibility.slice_index`): the middle is then the centre
    of the outermost slice ends and each slice keeps the columns symmetric about it
    (`trunk_visibility`), which an arm hiding one rim does not move.
    """
    if band is None:
        sel, mid = central_columns(p, edge_keep)
    else:
        sel, mid = rim_columns(p, np.asarray(band, int), edge_keep, q)
    if sel.sum() < 20:
        sel = np.ones(p.size, bool)
    ps, qs = p[sel] - mid, q[sel]
    ok = np.isfinite(ps) & np.isfinite(qs)
    ps, qs = ps[ok], qs[ok]
    if ps.size < 10:
        return 0.0
    keep = trim_profile(ps, qs, k=k_trim)
    if keep.sum() < 10:  # a degenerate profile (trimmed to nothing): use every column
        keep = np.ones(ps.size, bool)
    c = quadratic_fit(ps[keep], qs[keep])
    return invert_chord_angle(float(np.arctan(c[1])), aspect**2)


def footprint_weights(points: np.ndarray) -> np.ndarray:
    """(N,) relative area each point's pixel covers on a surface facing the camera: r^2 cos^3(b)
    = z^3 / r, r the point's range and b its ray's angle from the optical axis (a pinhole
    pixel's solid angle is cos^3(b) / f^2). Pixels crowd toward the image border, so a trunk
    off the optical axis has more of them on its outer side; weighting each by its footprint
    makes its surface count evenly. points (N, 3) camera frame, metres, z > 0."""
    pts = np.asarray(points, float)
    return pts[:, 2] ** 3 / np.linalg.norm(pts, axis=1)


def section_offsets(
    e: Ellipsoid, points: np.ndarray, down: np.ndarray, axis: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(p, q, t, vert): each point's lateral and depth-away offset (m) in the trunk's section
    and its offset t (m) along the long axis `vert` (3,) unit, pointing up: `axis` when given,
    else the moment fit's (`moment_axis`). The section is taken across that axis, not across
    the vertical, so that a leaning trunk's section is still an ellipse. points (N, 3) metres,
    camera frame; down (3,) unit."""
    lat, dep = _basis(e.center, down)
    vert = moment_axis(e, down)
    if axis is not None:
        a = np.asarray(axis, float)
        a = a / max(np.linalg.norm(a), 1e-12)
        vert = a if a @ down < 0 else -a
    rel = np.asarray(points, float) - e.center
    t = rel @ vert
    rel_h = rel - np.outer(t, vert)
    return rel_h @ lat, rel_h @ dep, t, vert


def trunk_aspect(
    e: Ellipsoid, points: np.ndarray, down: np.ndarray, axis: np.ndarray | None = None
) -> float:
    """The section aspect b/a that `refine_trunk_orientation(aspect=None)` reads from a trunk's
    points: its profile-trimmed front, slice by slice (`trunk_front.measured_aspect`)."""
    p, q, t, _ = section_offsets(e, points, down, axis)
    keep = trim_profile(p, q)
    return measured_aspect(p[keep], q[keep], slice_index(t[keep]))


def refine_trunk_orientation(
    e: Ellipsoid,
    points: np.ndarray,
    down: np.ndarray,
    *,
    max_points: int = 6000,
    n_bands: int = 5,
    aspect: float | None = 0.62,
    method: str = "pca",
    rng: np.random.Generator | None = None,
    axis: np.ndarray | None = None,
    edge_keep: float = 0.8,
    columns: str | None = None,
    footprint: bool = True,
) -> Ellipsoid:
    """Replace a trunk ellipsoid's orientation by its bias-corrected horizontal principal axis.

    method "pca" (default): yaw = principal-axis yaw / (1 - aspect^2) of the profile-trimmed
    points within the central `edge_keep` of the half-extent (on dev: upper trunk correct
    0.67 -> 0.72, |error| median 4.7 -> 4.0 deg against all columns); "slope": the front's depth
    slope at the middle column over the central `edge_keep` of the columns, inverted through the
    exact chord relation (`slope_yaw`); "ellipse": a robust
    elliptic-cylinder fit with fixed aspect started from it (better on clean, near data, worse
    on far, quantised depth; see docs/perception.md).
    points (N, 3) metres, camera frame; down (3,) unit. The result's columns: the trunk's long
    axis, the lateral axis, the frontal normal (pointing toward the camera), re-ordered by
    semi-axis length (descending), right-handed. axis: optional (3,) long axis to use instead of
    the moment fit's (the spine, lower to upper trunk centre: both trunks lean together).
    columns: "rims" or "extent" (None: `DEFAULT_COLUMNS` of the method): where the central
    columns of "slope" and "pca" are centred. An arm or hand hiding one side's rim over part of
    the trunk moves the visible extent's middle off the trunk's axis; "rims" is not moved by it.
    footprint: "pca" weights each point by its pixel's footprint (`footprint_weights`), so that
    a trunk off the optical axis, whose pixels crowd on its outer side, is not read turned
    toward that side (False: every point alike, as before).
    aspect: the section's b/a every method undoes the chord's turn with; None measures it from
    the profile-trimmed front, slice by slice (`trunk_front.measured_aspect`).
    """
    if method not in ("pca", "slope", "ellipse"):
        raise ValueError(f"method must be 'pca', 'slope' or 'ellipse', got {method!r}")
    columns = DEFAULT_COLUMNS.get(method, "extent") if columns is None else columns
    if columns not in ("rims", "extent"):
        raise ValueError(f"columns must be 'rims' or 'extent', got {columns!r}")
    pts = np.asarray(points, float)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    if len(pts) < 40:
        return e
    rng = np.random.default_rng(0) if rng is None else rng
    if len(pts) > max_points:
        pts = pts[rng.choice(len(pts), max_points, replace=False)]
    down = np.asarray(down, float) / np.linalg.norm(down)
    lat, dep = _basis(e.center, down)
    k = vertical_column(e, down)
    p, q, t, vert = section_offsets(e, pts, down, axis)
    # Mislabelled pixels (a forearm in front of the belly, background at the rim) are off the
    # trunk's smooth front: "pca" and the measured aspect trim them against a robust quadratic
    # profile q(p) first.
    keep = trim_profile(p, q) if method == "pca" or aspect is None else None
    if aspect is None:  # what this trunk's own front says (trunk_front)
        aspect = measured_aspect(p[keep], q[keep], slice_index(t[keep]))
    if method == "slope":
        band = slice_index(t) if columns == "rims" else None
        yaw = slope_yaw(p, q, aspect=aspect, edge_keep=edge_keep, band=band)
        yaw = float(np.clip(yaw, -1.4, 1.4))
        centre_shift = np.zeros(3)
    elif method == "ellipse":
        edges = np.quantile(t, np.linspace(0, 1, n_bands + 1)[1:-1])
        band = np.searchsorted(edges, t)
        yaw0 = float(np.clip(pca_yaw(p, q) / (1.0 - aspect**2), -1.3, 1.3))
        pc, qc, _, _, yaw = fit_cross_section(p, q, band=band, aspect=aspect, yaw0=yaw0)
        centre_shift = lat * pc + dep * qc
    else:
        pk, qk = p[keep], q[keep]
        # The outer columns carry most of the segmentation's errors (an arm beside the chest
        # taken as trunk, trunk beside an arm taken as arm: one side only, which turns the axis):
        # keep the central `edge_keep` of the half-extent, symmetric about the middle.
        if columns == "rims":
            central, _ = rim_columns(pk, slice_index(t[keep]), edge_keep)
        else:
            central, _ = central_columns(pk, edge_keep)
        wk = footprint_weights(pts[keep]) if footprint else None
        if central.sum() >= 20:
            pk, qk = pk[central], qk[central]
            wk = None if wk is None else wk[central]
        # The principal axis of the visible points follows the chord between the silhouette
        # tangent points, which turns by theta (1 - b^2/a^2): undo that with the trunk's aspect.
        yaw = float(np.clip(pca_yaw(pk, qk, wk) / (1.0 - aspect**2), -1.4, 1.4))
        centre_shift = np.zeros(3)
    lateral = np.cos(yaw) * lat + np.sin(yaw) * dep
    normal = -(-np.sin(yaw) * lat + np.cos(yaw) * dep)  # front faces the camera (-dep)
    # Make the frame orthogonal to the long axis.
    normal = normal - vert * (normal @ vert)
    normal /= np.linalg.norm(normal)
    lateral = np.cross(vert, normal)
    centre = e.center + centre_shift
    h = float(e.axes[k])
    # Lateral and frontal semi-axes: the moment fit's, re-assigned to the new directions.
    rest = sorted((float(e.axes[j]) for j in range(3) if j != k), reverse=True)
    axes = np.array([h, rest[0], rest[1]])
    cols = np.stack([vert, lateral, normal], axis=1)
    order = np.argsort(axes)[::-1]
    rot = cols[:, order]
    if np.linalg.det(rot) < 0:
        rot[:, 2] = -rot[:, 2] if order[2] != 2 else rot[:, 2]
        if np.linalg.det(rot) < 0:
            rot[:, 0] = -rot[:, 0]
    return replace(e, center=centre, axes=axes[order], rotation=rot)


def vertical_column(e: Ellipsoid, down: np.ndarray) -> int:
    """Index of e's axis (rotation column) nearest the vertical `down` (3,) unit: by direction,
    not by length (a lower trunk can be wider than tall)."""
    return int(np.argmax(np.abs(e.rotation.T @ down)))


def moment_axis(e: Ellipsoid, down: np.ndarray) -> np.ndarray:
    """The moment fit's axis nearest the vertical, pointing up: a trunk's long axis when no
    spine is given."""
    k = vertical_column(e, down)
    return e.rotation[:, k] * (-1.0 if e.rotation[:, k] @ down > 0 else 1.0)


def frontal_column(e: Ellipsoid, down: np.ndarray | None = None) -> int:
    """Index of e's frontal axis (rotation column): of the two axes other than the one nearest
    the vertical `down` (3,) unit (`vertical_column`), the one with the smaller semi-axis;
    without `down`, the axis of the smallest semi-axis. A trunk seen short (a chest half hidden
    by crossed arms, turned away) can fit a vertical semi-axis shorter than its frontal one, and
    the smallest axis is then the vertical: its horizontal remnant is the spine's tilt, not the
    trunk's facing."""
    if down is None:
        return int(np.argmin(e.axes))
    k = vertical_column(e, down)
    return min((c for c in range(3) if c != k), key=lambda c: e.axes[c])


def frontal_normal(e: Ellipsoid, down: np.ndarray | None = None) -> np.ndarray:
    """The trunk's frontal normal (`frontal_column`), pointing to the camera."""
    n = e.rotation[:, frontal_column(e, down)]
    return n if n @ e.center < 0 else -n
