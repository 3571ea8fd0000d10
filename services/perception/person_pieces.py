"""One person's pieces among the depth components of the foreground (persons.find_persons).

A person's silhouette falls apart into several components in two ways:

- its own depth jumps cut it (the head off the shoulders, crossed forearms off the chest): the
  pieces touch across the cut line;
- something nearer the camera hides a band across it: a table top between the robot and a
  participant standing behind it leaves the upper body and the legs as two components one
  above the other, with the nearer surface in the rows between. Taken apart, the legs can win
  the user (they are as near, and nearer the optical axis) and the upper body's parts are never
  seen;
- a piece of its own lies across it, nearer: arms reaching toward the camera from a body bent
  forward leave the head and shoulders above them and the trunk below as two pieces that
  touch only the arms (which join the user later, as a fragment in front).

`group_pieces` unites all three kinds. Components are tuples (label id, area px, (x, y, w, h) box
px, (h, w) bool mask over the box, median depth m) in the coordinates of the label image `lab`
and the depth `depth_mm` (uint16 mm, 0 = no reading) they were found in.
"""

from __future__ import annotations

import cv2
import numpy as np

#: A band hides a piece only up to this tall (m at the pieces' depth): a table top's or a
#: chair back's edge, not a whole second object.
MAX_HIDDEN_BAND_M = 0.35
#: The band's pixels must be at least this much nearer than the pieces (m) ...
OCCLUDER_NEARER_M = 0.15
#: ... on at least this fraction of the band (the rest may lack a reading).
OCCLUDED_FRACTION = 0.6
#: Least overlap of the two pieces' columns, as a fraction of the narrower one.
MIN_COLUMN_OVERLAP = 0.5


def _contacts(comps: list, lab: np.ndarray) -> list[tuple[int, int]]:
    """Index pairs (k, j), both orders, of components that touch across a cut line (within
    2 px), whatever their depths."""
    idx = {c[0]: k for k, c in enumerate(comps)}
    kern = np.ones((5, 5), np.uint8)
    H, W = lab.shape
    pairs = []
    for k, (_i, _, (bx, by, bw, bh), sub, _z) in enumerate(comps):
        y0, y1 = max(0, by - 2), min(H, by + bh + 2)
        x0, x1 = max(0, bx - 2), min(W, bx + bw + 2)
        m = np.zeros((y1 - y0, x1 - x0), np.uint8)
        m[by - y0 : by - y0 + bh, bx - x0 : bx - x0 + bw] = sub
        ring = cv2.dilate(m, kern).view(bool) & ~m.view(bool)
        for j in np.unique(lab[y0:y1, x0:x1][ring]):
            kj = idx.get(int(j))
            if kj is not None and kj != k:
                pairs.append((k, kj))
    return pairs


def occluded_pairs(
    comps: list, contacts: list[tuple[int, int]], merge_m: float, attach_near_m: float
) -> list[tuple[int, int]]:
    """Index pairs (a, c) of components that one nearer piece b touches both of: their median
    depths differ by less than `merge_m`, b is OCCLUDER_NEARER_M to `attach_near_m` nearer
    than both (as far in front as persons.find_persons attaches a fragment to the user), and
    smaller than the two together. Arms reaching toward the camera from a body
    bent forward lie across it, 0.4 m in front: the head and shoulders above them and the
    trunk below are then two pieces that touch only the arms, and the trunk's top passes for
    a head. b stays apart: the head-and-shoulders fit reads the body's own outline, and b
    joins the user as a fragment in front (persons.find_persons), as arms more than `merge_m`
    in front of the chest always did."""
    touched: dict[int, set[int]] = {}
    for k, j in contacts:
        touched.setdefault(k, set()).add(j)
    pairs = []
    for b, around in touched.items():
        zb, area_b = comps[b][4], comps[b][1]
        behind = sorted(k for k in around if OCCLUDER_NEARER_M <= comps[k][4] - zb <= attach_near_m)
        for n, a in enumerate(behind):
            for c in behind[n + 1 :]:
                if abs(comps[a][4] - comps[c][4]) < merge_m and area_b < comps[a][1] + comps[c][1]:
                    pairs.append((a, c))
    return pairs


def hidden_band_pairs(
    comps: list, depth_mm: np.ndarray, fy: float, merge_m: float
) -> list[tuple[int, int]]:
    """Index pairs (upper, lower) of components stacked one above the other across a band of
    rows that a nearer surface hides: their columns overlap, their median depths differ by less
    than `merge_m`, the band is at most MAX_HIDDEN_BAND_M tall, and over the overlapping
    columns most of it reads nearer than both pieces. fy: focal length (px)."""
    pairs = []
    for k, (_, _, (ax, ay, aw, ah), _, za) in enumerate(comps):
        for j, (_, _, (bx, by, bw, _bh), _, zb) in enumerate(comps):
            gap_top, gap_bottom = ay + ah, by  # rows of the band, bottom exclusive
            if j == k or gap_bottom - gap_top < 1 or abs(za - zb) >= merge_m:
                continue
            if (gap_bottom - gap_top) * max(za, zb) / fy > MAX_HIDDEN_BAND_M:
                continue
            c0, c1 = max(ax, bx), min(ax + aw, bx + bw)
            if c1 - c0 < MIN_COLUMN_OVERLAP * min(aw, bw):
                continue
            band = depth_mm[gap_top:gap_bottom, c0:c1].astype(np.float32)
            nearer = (band > 0) & (band < (min(za, zb) - OCCLUDER_NEARER_M) * 1e3)
            if nearer.mean() >= OCCLUDED_FRACTION:
                pairs.append((k, j))
    return pairs


def group_pieces(
    comps: list,
    lab: np.ndarray,
    depth_mm: np.ndarray,
    merge_m: float,
    fy: float,
    attach_near_m: float,
) -> list:
    """Components united into persons' pieces (touching, behind a nearer piece of their own
    up to `attach_near_m` in front, or stacked across a hidden band).
    Returns tuples like `comps`' with a frozenset of label ids, the united box and mask, and
    the median depth of the united mask."""
    parent = list(range(len(comps)))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    contacts = _contacts(comps, lab)
    touching = [(k, j) for k, j in contacts if abs(comps[k][4] - comps[j][4]) < merge_m]
    joined = touching + occluded_pairs(comps, contacts, merge_m, attach_near_m)
    for k, j in joined + hidden_band_pairs(comps, depth_mm, fy, merge_m):
        parent[find(k)] = find(j)
    groups: dict[int, list[int]] = {}
    for k in range(len(comps)):
        groups.setdefault(find(k), []).append(k)
    out = []
    for members in groups.values():
        cs = [comps[k] for k in members]
        if len(cs) == 1:
            i, area, bb, sub, z = cs[0]
            out.append((frozenset([i]), area, bb, sub, z))
            continue
        bx = min(c[2][0] for c in cs)
        by = min(c[2][1] for c in cs)
        bx1 = max(c[2][0] + c[2][2] for c in cs)
        by1 = max(c[2][1] + c[2][3] for c in cs)
        ids = [c[0] for c in cs]
        sub = np.isin(lab[by:by1, bx:bx1], ids)
        z = float(np.median(depth_mm[by:by1, bx:bx1][sub])) * 1e-3
        out.append((frozenset(ids), int(sub.sum()), (bx, by, bx1 - bx, by1 - by), sub, z))
    return out
