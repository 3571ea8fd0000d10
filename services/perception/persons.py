"""Persons from foreground depth (paper III.C.1): connected components and head-and-shoulders fit.

Candidates (foreground pixels from the background model) are grouped into 8-connected
components of similar depth: the mask is cut at depth jumps (> `jump_mm` between 8-neighbours;
the farther pixel of each jump pair is removed, which leaves the nearer surface whole and leaves a
4-connected cut line that 8-connectivity cannot cross). One person's pieces are united first
(person_pieces: touching across a cut, or stacked across a band that a nearer surface, such as
a table top, hides). A united component is a person when a head-and-shoulders contour fits
its top: a head band 4-16 cm below the top of plausible metric width, then a shoulder band
25-40 cm below the top clearly wider than the head. The closest person (median depth) is the
user; ties within `tie_m` break toward the optical axis, then image left.
With `keep_prior`, the previous frame's user stays the user wherever it still is, nearer persons
or not (`user_track.UserTrack` decides how long: someone walking between the robot and its
participant does not take the interaction over).

Intrinsics: dict with width, height, fx, fy, cx, cy (pixels). Depth in mm (uint16, 0 = none).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from .head_shoulders import HeadShoulders, fit_head_shoulders
from .person_pieces import group_pieces


@dataclass(frozen=True)
class PersonDetection:
    """A person found in the depth image: bbox (x0, y0, x1, y1) px, x1/y1 exclusive; centroid (3,)
    metres, camera frame; distance_m = |centroid|; n_pixels in the mask. tracked: the
    head-and-shoulders fit failed on this frame and `head` was carried over from the previous
    frame's user (see `find_persons`' `prior`)."""

    bbox: tuple[int, int, int, int]
    centroid: np.ndarray
    distance_m: float
    n_pixels: int
    is_user: bool
    median_depth_m: float = 0.0
    head: HeadShoulders | None = field(default=None, compare=False)
    touches_border: bool = False
    tracked: bool = False


def depth_jump_cut(depth_mm: np.ndarray, mask: np.ndarray, *, jump_mm: float = 100.0) -> np.ndarray:
    """`mask` with the farther pixel of every 8-neighbour depth jump > `jump_mm` removed.

    One 3x3 erosion (minimum) of the depth with pixels outside `mask` set to the maximum: a
    pixel is the farther side of a jump when it exceeds its nearest masked neighbour by more
    than `jump_mm`.
    """
    d = np.where(mask, depth_mm, np.uint16(65535)).astype(np.uint16)
    nearest = cv2.erode(d, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)
    far = cv2.subtract(d, nearest) > jump_mm
    return mask & ~far


@dataclass
class PersonsResult:
    persons: list[PersonDetection]
    user_index: int | None
    user_mask: np.ndarray | None  # (H, W) bool
    tie: bool = False


def find_persons(
    depth_mm: np.ndarray,
    candidates: np.ndarray,
    intrinsics: dict,
    *,
    scale: int = 1,
    min_pixels: int = 400,
    prior: PersonDetection | None = None,
    **kwargs,
) -> PersonsResult:
    """Persons in `candidates` ((H, W) bool) of `depth_mm` ((H, W) uint16); see the module doc.

    scale : run the grouping and the head-and-shoulders fit on a `scale`-subsampled grid (about
    scale^2 faster), then lift the user's mask back to full resolution exactly at its measured
    edge (full-resolution candidates near the user's depth inside the grown coarse mask).
    prior : the previous frame's user (full-resolution pixels). A component that fails the
    head-and-shoulders fit is still a person, with the prior's head carried over (`tracked`),
    when its box overlaps the prior's (IoU >= `track_iou`) at a similar depth (within
    `track_depth_m`): a hand resting on the head or an arm raised beside it can defeat the fit
    for a whole hold while the silhouette stays where the person was.
    Returns persons sorted by distance (user first); boxes in full-resolution pixels.
    """
    if scale <= 1:
        return _find_persons(
            depth_mm, candidates, intrinsics, min_pixels=min_pixels, prior=prior, **kwargs
        )
    k = int(scale)
    off = (k - 1) / 2  # the subsampled grid's pixel centres, as its intrinsics Kk place them
    if prior is not None:
        b = prior.bbox
        prior = replace(
            prior,
            bbox=(b[0] // k, b[1] // k, (b[2] + k - 1) // k, (b[3] + k - 1) // k),
            head=None if prior.head is None else prior.head.on_grid(k, centre_offset=off),
        )
    Kk = {
        **intrinsics,
        "fx": intrinsics["fx"] / k,
        "fy": intrinsics["fy"] / k,
        "cx": (intrinsics["cx"] - off) / k,
        "cy": (intrinsics["cy"] - off) / k,
    }
    kwargs.setdefault("hole_px", 2)
    r = _find_persons(
        np.ascontiguousarray(depth_mm[::k, ::k]),
        np.ascontiguousarray(candidates[::k, ::k]),
        Kk,
        min_pixels=max(1, min_pixels // (k * k)),
        prior=prior,
        **kwargs,
    )
    if not r.persons:
        return r
    h, w = depth_mm.shape
    out = []
    for p in r.persons:
        x0, y0, x1, y1 = p.bbox
        hs = None if p.head is None else p.head.from_grid(k, centre_offset=off)
        box = (x0 * k, y0 * k, min(x1 * k, w), min(y1 * k, h))
        out.append(replace(p, bbox=box, n_pixels=p.n_pixels * k * k, head=hs))
    # The user's mask at full resolution.
    u = out[0]
    bx0, by0, bx1, by1 = u.bbox
    coarse = r.user_mask[by0 // k : (by1 + k - 1) // k, bx0 // k : (bx1 + k - 1) // k]
    up = cv2.resize(coarse.view(np.uint8), None, fx=k, fy=k, interpolation=cv2.INTER_NEAREST)
    up = up[: by1 - by0, : bx1 - bx0]
    grown = cv2.dilate(up, np.ones((2 * k - 1, 2 * k - 1), np.uint8)).view(bool)
    d = depth_mm[by0:by1, bx0:bx1]
    zu = u.median_depth_m * 1e3
    near = (d > 0) & (np.abs(d.astype(np.float32) - zu) < kwargs.get("attach_near_m", 0.6) * 1e3)
    um = (grown & candidates[by0:by1, bx0:bx1] & near) | (up.view(bool) & (d == 0))
    full = np.zeros((h, w), bool)
    full[by0:by1, bx0:bx1] = um
    ys, xs = np.nonzero(um)
    if xs.size:
        box = (
            int(xs.min()) + bx0,
            int(ys.min()) + by0,
            int(xs.max()) + bx0 + 1,
            int(ys.max()) + by0 + 1,
        )
        out[0] = replace(
            u,
            bbox=box,
            n_pixels=int(xs.size),
            is_user=True,
            touches_border=box[0] <= 0 or box[2] >= w or box[1] <= 0,
        )
    return PersonsResult(out, 0, full, r.tie)


def _find_persons(
    depth_mm: np.ndarray,
    candidates: np.ndarray,
    intrinsics: dict,
    *,
    jump_mm: float = 100.0,
    min_pixels: int = 400,
    tie_m: float = 0.05,
    attach_near_m: float = 0.6,
    attach_far_m: float = 0.15,
    hole_px: int = 3,
    merge_m: float = 0.35,
    prior: PersonDetection | None = None,
    track_iou: float = 0.5,
    track_depth_m: float = 0.25,
    keep_prior: bool = False,
) -> PersonsResult:
    """Group candidates into persons and mark the user. depth_mm (H, W) uint16; candidates (H, W)
    bool. Returns persons sorted by distance (user first)."""
    fx, fy, cx, cy = (float(intrinsics[k]) for k in ("fx", "fy", "cx", "cy"))
    h, w = depth_mm.shape
    cand_u8 = candidates.view(np.uint8) if candidates.dtype == bool else candidates.astype(np.uint8)
    # No-reading pixels next to candidates (Kinect edge holes and projector shadows, which cut a
    # head off its shoulders) join the candidates with the depth of their farthest neighbour, so
    # a hole on a real depth edge sides with the far surface and the jump cut still separates.
    kern = np.ones((2 * hole_px + 1, 2 * hole_px + 1), np.uint8)
    zero = depth_mm == 0
    grown = cv2.dilate(cand_u8, kern).view(bool)
    holes = zero & grown
    cand_all = (candidates | holes).view(np.uint8)
    # Coarse pass at half resolution: drop specks, crop to what is left, so the finer work runs
    # on a small window.
    half = cv2.resize(cand_all, (w // 2, h // 2), interpolation=cv2.INTER_NEAREST)
    n0, lab0, st0, _ = cv2.connectedComponentsWithStats(half, connectivity=8)
    big = np.nonzero(st0[1:, cv2.CC_STAT_AREA] >= min_pixels // 4)[0] + 1
    if big.size == 0:
        return PersonsResult([], None, None)
    x0 = max(0, 2 * int(st0[big, cv2.CC_STAT_LEFT].min()) - 2)
    y0 = max(0, 2 * int(st0[big, cv2.CC_STAT_TOP].min()) - 2)
    x1 = min(w, 2 * int((st0[big, cv2.CC_STAT_LEFT] + st0[big, cv2.CC_STAT_WIDTH]).max()) + 2)
    y1 = min(h, 2 * int((st0[big, cv2.CC_STAT_TOP] + st0[big, cv2.CC_STAT_HEIGHT]).max()) + 2)
    keep = np.zeros(n0, np.uint8)
    keep[big] = 1
    keep_half = keep[lab0]
    keep_full = cv2.resize(keep_half, (w, h), interpolation=cv2.INTER_NEAREST)
    keep_full = cv2.dilate(keep_full, np.ones((3, 3), np.uint8))
    cmask = cand_all[y0:y1, x0:x1].astype(bool) & keep_full[y0:y1, x0:x1].astype(bool)
    dcrop = depth_mm[y0:y1, x0:x1]
    hz = holes[y0:y1, x0:x1]
    if hz.any():
        dfar = cv2.dilate(dcrop, kern)
        dcrop = dcrop.copy()
        dcrop[hz] = dfar[hz]
        cmask &= dcrop > 0
    cut = depth_jump_cut(dcrop, cmask, jump_mm=jump_mm)
    n, lab, st, _ = cv2.connectedComponentsWithStats(cut.view(np.uint8), connectivity=8)
    comps = []
    for i in range(1, n):
        area = int(st[i, cv2.CC_STAT_AREA])
        if area < min_pixels // 4:
            continue
        bx, by, bw, bh = (
            int(st[i, j])
            for j in (cv2.CC_STAT_LEFT, cv2.CC_STAT_TOP, cv2.CC_STAT_WIDTH, cv2.CC_STAT_HEIGHT)
        )
        sub = lab[by : by + bh, bx : bx + bw] == i
        z = float(np.median(dcrop[by : by + bh, bx : bx + bw][sub])) * 1e-3
        comps.append((i, area, (bx, by, bw, bh), sub, z))
    persons: list[tuple[frozenset, PersonDetection]] = []
    for i, area, (bx, by, bw, bh), sub, z in group_pieces(
        comps, lab, dcrop, merge_m, fy, attach_near_m
    ):
        if area < min_pixels or bh * z / fy < 0.40:
            continue
        gx0, gy0 = bx + x0, by + y0
        side = gx0 <= 0 or gx0 + bw >= w
        hs = fit_head_shoulders(sub, z, fx, fy, x_off=gx0, y_off=gy0, relaxed=side)
        tracked = False
        if hs is None:
            hs = _carried_head(prior, (gx0, gy0, gx0 + bw, gy0 + bh), z, track_iou, track_depth_m)
            tracked = hs is not None
        if hs is None:
            continue
        det = _detection(
            sub, dcrop[by : by + bh, bx : bx + bw], gx0, gy0, z, hs, (fx, fy, cx, cy), w, h
        )
        persons.append((i, replace(det, tracked=tracked) if tracked else det))
    if not persons:
        return PersonsResult([], None, None)
    persons.sort(key=lambda p: (round(p[1].median_depth_m, 3), p[1].bbox[0]))
    user = _where_prior_is(persons, prior, track_iou, track_depth_m) if keep_prior else None
    tie = False
    if user is None:
        dmin = persons[0][1].median_depth_m
        tied = [p for p in persons if p[1].median_depth_m - dmin <= tie_m]
        tie = len(tied) > 1
        user = min(tied, key=lambda p: (abs(p[1].centroid[0]), p[1].bbox[0])) if tie else persons[0]
    ordered = [user] + [p for p in persons if p is not user]
    # The user's mask: its component, plus fragments cut off by self-occlusion jumps (arms in
    # front of the chest) that lie inside its box and near its depth, plus the cut rim pixels.
    ui, ud = user
    zu = ud.median_depth_m
    person_ids = set().union(*(p[0] for p in persons))
    umask = np.isin(lab, list(ui))
    bx0, by0, bx1, by1 = ud.bbox
    for i, _area, (bx, by, bw, bh), sub, z in comps:
        if i in person_ids:
            continue
        gx0, gy0 = bx + x0, by + y0
        inside = (
            gx0 >= bx0 - 0.1 * (bx1 - bx0) and gx0 + bw <= bx1 + 0.1 * (bx1 - bx0) and gy0 >= by0
        )
        if inside and zu - attach_near_m <= z <= zu + attach_far_m:
            umask[by : by + bh, bx : bx + bw] |= sub
    near = (dcrop > 0) & (np.abs(dcrop.astype(np.float32) - zu * 1e3) < attach_near_m * 1e3)
    grown = cv2.dilate(umask.view(np.uint8), np.ones((3, 3), np.uint8)).view(bool)
    umask |= grown & cmask & near & ~cut
    # No-reading pixels stay in the user's mask only where the silhouette encloses them (a
    # closing of its measured pixels); a shadow band along the outline is background.
    if hz.any():
        measured = umask & ~hz
        closed = cv2.morphologyEx(measured.view(np.uint8), cv2.MORPH_CLOSE, kern).view(bool)
        umask = measured | (umask & hz & closed)
    full = np.zeros((h, w), bool)
    full[y0:y1, x0:x1] = umask
    ys, xs = np.nonzero(umask)
    ubox = (int(xs.min()) + x0, int(ys.min()) + y0, int(xs.max()) + x0 + 1, int(ys.max()) + y0 + 1)
    user_det = replace(
        ud,
        bbox=ubox,
        n_pixels=int(umask.sum()),
        is_user=True,
        touches_border=ubox[0] <= 0 or ubox[2] >= w or ubox[1] <= 0,
    )
    dets = [user_det] + [p[1] for p in ordered[1:]]
    return PersonsResult(dets, 0, full, tie)


def box_iou(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> float:
    """Intersection over union of two (x0, y0, x1, y1) boxes (x1, y1 exclusive)."""
    iw = min(a[2], b[2]) - max(a[0], b[0])
    ih = min(a[3], b[3]) - max(a[1], b[1])
    if iw <= 0 or ih <= 0:
        return 0.0
    inter = iw * ih
    return inter / float((a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter)


def _prior_overlap(
    prior: PersonDetection, box: tuple[int, int, int, int], z: float, min_iou: float, max_dz: float
) -> float:
    """IoU of `box` with the prior user's box where a component there, at median depth `z` (m),
    is where the prior user still is (IoU >= min_iou > 0, depth within max_dz); else 0."""
    if abs(z - prior.median_depth_m) > max_dz:
        return 0.0
    iou = box_iou(box, prior.bbox)
    return iou if iou >= min_iou else 0.0


def _where_prior_is(
    persons: list[tuple[frozenset, PersonDetection]],
    prior: PersonDetection | None,
    min_iou: float,
    max_dz: float,
) -> tuple[frozenset, PersonDetection] | None:
    """The person (of at least one) where the prior user still is, the best overlap of several,
    else None."""
    if prior is None:
        return None
    score = [_prior_overlap(prior, d.bbox, d.median_depth_m, min_iou, max_dz) for _, d in persons]
    best = int(np.argmax(score))
    return persons[best] if score[best] > 0 else None


def _carried_head(
    prior: PersonDetection | None,
    box: tuple[int, int, int, int],
    z: float,
    min_iou: float,
    max_dz: float,
) -> HeadShoulders | None:
    """The prior user's head-and-shoulders fit, moved sideways with the box, for a component
    where the prior user still is (`_prior_overlap`); else None."""
    if prior is None or prior.head is None or _prior_overlap(prior, box, z, min_iou, max_dz) == 0:
        return None
    dx = 0.5 * ((box[0] + box[2]) - (prior.bbox[0] + prior.bbox[2]))
    return replace(prior.head, head_cx=prior.head.head_cx + dx)


def _detection(sub, dsub, gx0, gy0, z, hs, K, w, h) -> PersonDetection:
    fx, fy, cx, cy = K
    ys, xs = np.nonzero(sub)
    zz = dsub[ys, xs].astype(np.float64) * 1e-3
    X = ((xs + gx0 - cx) * zz / fx).mean()
    Y = ((ys + gy0 - cy) * zz / fy).mean()
    c = np.array([X, Y, zz.mean()])
    bbox = (gx0, gy0, gx0 + sub.shape[1], gy0 + sub.shape[0])
    border = bbox[0] <= 0 or bbox[2] >= w or bbox[1] <= 0
    return PersonDetection(bbox, c, float(np.linalg.norm(c)), int(ys.size), False, z, hs, border)
