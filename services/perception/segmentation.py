"""Body-part segmentation of the user (paper III.C.2): skin regions -> head and forearms, then the
trunks and upper arms from depth and the anthropometric body model.

Order as in the paper: head and lower arms first (skin regions, classified into the five
configurations), then the lower and upper trunks, then the upper arms.

Merged regions:
- crossed arms: split along the major axis of the region's moment ellipse (the paper's method);
  the upper band is the forearm on top.
- head + arm(s) and arm + arm: instead of the paper's Delaunay triangulation we cut with the head
  prior from the head-and-shoulders fit (an ellipse of the measured head width under the head
  top, above the neck row), then split what remains into left/right by the body midline; see
  docs/perception.md for why and how it was measured.

Left/right are the person's own: a person facing the camera has their left on image right.
All work runs inside the user's bounding box. Output labels use 1 + PARTS index (0 = none).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from schemas.vocab import PARTS

from .arm_split import split_arm
from .body_model import BodyModel
from .persons import HeadShoulders

LABEL = {p: i + 1 for i, p in enumerate(PARTS)}


@dataclass
class Segmentation:
    """labels (h, w) uint8 over the user's box `box` (x0, y0, x1, y1), on a grid subsampled by
    `scale`: 1 + PARTS index, 0 = none. region_classes: the class of every kept skin region."""

    box: tuple[int, int, int, int]
    labels: np.ndarray
    region_classes: list[str]
    scale: int = 1  # labels[r, c] covers image pixels (y0 + k r .. +k, x0 + k c .. +k)

    def part_boxes(self) -> dict[str, tuple[int, int, int, int] | None]:
        out: dict[str, tuple[int, int, int, int] | None] = {}
        x0, y0 = self.box[0], self.box[1]
        for part, lab in LABEL.items():
            m = (self.labels == lab).view(np.uint8)
            if cv2.countNonZero(m) < 8:
                out[part] = None
            else:
                bx, by, bw, bh = cv2.boundingRect(m)
                k = self.scale
                out[part] = (
                    k * bx + x0,
                    k * by + y0,
                    min(k * (bx + bw) + x0, self.box[2]),
                    min(k * (by + bh) + y0, self.box[3]),
                )
        return out

    def full_labels(self) -> np.ndarray:
        """Labels over the full-resolution box, (y1 - y0, x1 - x0) uint8."""
        x0, y0, x1, y1 = self.box
        lab = self.labels
        if self.scale > 1:
            lab = np.repeat(np.repeat(lab, self.scale, axis=0), self.scale, axis=1)
        return lab[: y1 - y0, : x1 - x0]

    def part_mask(self, part: str, shape: tuple[int, int]) -> np.ndarray:
        m = np.zeros(shape, bool)
        x0, y0, x1, y1 = self.box
        m[y0:y1, x0:x1] = self.full_labels() == LABEL[part]
        return m


def split_by_major_axis(region: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split a region ((h, w) bool) along its moment ellipse's major axis: (upper, lower) masks."""
    ys, xs = np.nonzero(region)
    if xs.size < 3:
        return region.copy(), np.zeros_like(region)
    mx, my = xs.mean(), ys.mean()
    cov = np.cov(np.stack([xs - mx, ys - my]))
    w, v = np.linalg.eigh(cov)
    major = v[:, 1]
    normal = np.array([-major[1], major[0]])
    if normal[1] > 0:  # make the normal point up (image -y)
        normal = -normal
    side = (xs - mx) * normal[0] + (ys - my) * normal[1] > 0
    upper = np.zeros_like(region)
    lower = np.zeros_like(region)
    upper[ys[side], xs[side]] = True
    lower[ys[~side], xs[~side]] = True
    return upper, lower


def head_prior(
    hs: HeadShoulders,
    box: tuple[int, int, int, int],
    shape: tuple[int, int],
    *,
    scale: float = 1.15,
) -> np.ndarray:
    """(h, w) bool ellipse of the head from the head-and-shoulders fit, in box coordinates."""
    x0, y0 = box[0], box[1]
    m = np.zeros(shape, np.uint8)
    a = max(2, int(round(0.5 * hs.head_width_px * scale)))
    half_h = max(3, int(round(0.5 * (hs.neck_y - hs.top_y))))
    cy = hs.top_y + half_h - y0
    cv2.ellipse(
        m, (int(round(hs.head_cx - x0)), int(cy)), (a, int(half_h * scale)), 0, 0, 360, 1, -1
    )
    m[max(0, hs.neck_y - y0) :] = 0
    return m.astype(bool)


def segment_user(
    skin: np.ndarray,
    user: np.ndarray,
    points: np.ndarray,
    box: tuple[int, int, int, int],
    hs: HeadShoulders,
    body: BodyModel,
    classes: list[str],
    region_labels: np.ndarray,
    region_ids: list[int],
    *,
    fx: float = 525.0,
    trunk_half_width_frac: float = 0.095,
    hip_half_width_frac: float = 0.105,
    shoulder_offset_frac: float = 0.105,
    upper_arm_frac: float = 0.170,
    forearm_frac: float = 0.146,
    arm_front_m: float = 0.07,
    shirt_skin_frac: float = 0.65,
    leak_factor: float = 1.5,
) -> Segmentation:
    """Label the user's pixels with the seven parts.

    skin, user : (h, w) bool over `box`; points (h, w, 3) float32 camera-frame metres (NaN where
    no depth); hs the head-and-shoulders fit; body the anthropometric model; classes the class of
    each skin region `region_ids` in `region_labels` ((h, w) int32).
    Fractions of stature: trunk and hip lateral half-widths, the shoulder joints' lateral offset,
    upper-arm and forearm lengths (Drillis-Contini; the upper arm from the joint, not the
    acromion). arm_front_m: clothing this much in front of the trunk's plane is arm, not trunk.
    shirt_skin_frac: a shoulder-to-waist band at least this much skin is a skin-coloured shirt
    (`_skin_coloured_shirt`): its skin on the trunk's surface is labelled as clothing.
    leak_factor: an arm-class skin region over this many times the area of its arms (bare arm
    and hand, Drillis lengths x 9 cm, plus a head) has leaked into the shirt: the same test.
    """
    h, w = user.shape
    labels = np.zeros((h, w), np.uint8)
    x0, y0 = box[0], box[1]
    down = body.down
    H = body.stature_m
    # Lateral axis: horizontal, perpendicular to the line of sight; +lat = image right = the
    # person's left when facing the camera.
    los = body.head_top / np.linalg.norm(body.head_top)
    lat = np.cross(down, los)
    lat /= max(np.linalg.norm(lat), 1e-9)
    if lat[0] < 0:
        lat = -lat
    X, Y, Z = points[..., 0], points[..., 1], points[..., 2]
    ht = body.head_top.astype(np.float32)
    dn = down.astype(np.float32)
    la = lat.astype(np.float32)
    drop = (X - ht[0]) * dn[0] + (Y - ht[1]) * dn[1] + (Z - ht[2]) * dn[2]
    side = (X - ht[0]) * la[0] + (Y - ht[1]) * la[1] + (Z - ht[2]) * la[2]  # > 0: person's left
    valid = np.isfinite(drop)
    drop = np.where(valid, drop, np.inf)
    side = np.where(valid, side, 0.0)
    neck_row = hs.neck_y - y0
    rows = np.arange(h)[:, None]
    headp = head_prior(hs, box, (h, w))
    d_sh = body.drop_m["shoulder"] - 0.02 * H
    d_waist = body.drop_m["waist"]
    d_hip = body.drop_m["crotch"]
    d_elbow = body.drop_m["waist"]  # elbow height = waist height with arms hanging
    trunk_hw = trunk_half_width_frac * H
    px_per_m = fx / max(float(body.head_top[2]), 0.3)  # image scale at the user's distance

    body_skin = np.zeros((h, w), bool)
    for cls, rid in zip(classes, region_ids, strict=False):
        if cls != "not_skin":
            body_skin |= region_labels == rid
    cloth = user & ~body_skin & valid
    cloth[: max(0, neck_row)] = False
    # A skin-coloured shirt: the skin detector then takes the whole chest as one "arms" region
    # (split left/right into two upper arms, no upper trunk left; dev 1300 session 0). Bare
    # forearms across the chest or raised to the face cover at most ~60 % of the
    # shoulder-to-waist band (dev).
    shirt_skin = _skin_coloured_shirt(
        user & valid,
        body_skin,
        side,
        drop,
        d_sh,
        d_waist,
        trunk_hw,
        neck_row,
        min_frac=shirt_skin_frac,
    )
    if shirt_skin:
        # Such skin below the neck is clothing until the depth test below returns the arms.
        cloth = cloth | (body_skin & valid & ~headp & (rows >= neck_row))
    # Trunk midline from the clothing of the chest band (robust to asymmetric arms).
    chest = cloth & (drop > d_sh) & (drop < body.drop_m["chest"])
    mid_side = float(np.median(side[chest])) if chest.sum() > 20 else 0.0
    # A sideways lean tilts the trunk's midline: follow it (a line side = a + b drop through the
    # clothing's row medians between the shoulders and the crotch), so the trunk bands are not
    # clipped on one side (which under-reads the lean and biases the trunk's yaw).
    mid_line = _trunk_midline(cloth, side, drop, d_sh, d_hip, mid_side, trunk_hw)
    if mid_line is not None:
        a_mid, b_mid = mid_line
        mid_side = a_mid + b_mid * (d_sh + 0.02 * H)
        lat_off = side - (a_mid + b_mid * np.where(valid, drop, 0.0))
    else:
        lat_off = side - mid_side
    shoulder_c = body.head_top + down * (d_sh + 0.02 * H) + lat * mid_side
    shoulders = {
        +1: shoulder_c + lat * shoulder_offset_frac * H,
        -1: shoulder_c - lat * shoulder_offset_frac * H,
    }

    upper_band = cloth & (drop >= d_sh - 0.03 * H) & (drop < d_waist)
    in_trunk = np.abs(lat_off) <= trunk_hw
    # Arms in front of the chest: clothing clearly nearer than the trunk's plane.
    core = upper_band & (np.abs(lat_off) < 0.6 * trunk_hw)
    front = np.zeros((h, w), bool)
    nearer = np.zeros((h, w), bool)  # anywhere clearly in front of the chest's plane
    if core.sum() > 50:
        zc = points[..., 2][core]
        lc = lat_off[core]
        # Depth varies with height too when the person leans forward or back.
        A = np.stack([np.ones_like(lc), lc, drop[core]], 1)
        coef = np.linalg.lstsq(A, zc, rcond=None)[0]
        res = zc - A @ coef
        keep = np.abs(res) < 2.5 * max(np.std(res), 0.01)
        coef = np.linalg.lstsq(A[keep], zc[keep], rcond=None)[0]
        plane = coef[0] + coef[1] * lat_off + coef[2] * np.where(valid, drop, 0.0)
        nearer = points[..., 2] < plane - arm_front_m
        front = upper_band & nearer
    # Skin that is really shirt: a skin-coloured shirt (`shirt_skin`: all skin is a candidate),
    # or an arm region far larger than the arms its class names (the skin detector leaked into
    # patches of a similar-coloured shirt and merged them with a hand: that region's skin is a
    # candidate). Candidates on the trunk's surface inside the trunk bands are trunk; bare arms
    # across the chest or belly stay arm by the depth test (`nearer`).
    px_per_m2 = px_per_m**2
    arm_m2 = (upper_arm_frac + forearm_frac + 0.108) * H * 0.09  # bare arm + hand, 9 cm wide
    n_arms = {
        "lower_arm": 1,
        "crossed_arms": 2,
        "arm_head_or_arms_touching": 2,
        "both_arms_head": 2,
    }
    leak = np.zeros((h, w), bool)
    if not shirt_skin:
        for cls, rid in zip(classes, region_ids, strict=False):
            if cls in n_arms:
                reg = region_labels == rid
                if reg.sum() > leak_factor * px_per_m2 * (n_arms[cls] * arm_m2 + 0.03):
                    leak |= reg  # (+ 0.03 m^2: a head merged with the arms)
    shirt_px = np.zeros((h, w), bool)
    if shirt_skin or leak.any():
        cand = body_skin if shirt_skin else leak
        if not shirt_skin:
            extra = leak & valid & (rows >= neck_row) & ~headp
            cloth = cloth | extra
            upper_band = upper_band | (extra & (drop >= d_sh - 0.03 * H) & (drop < d_waist))
        lower_zone = (
            (drop >= d_waist)
            & (drop < d_hip)
            & ~nearer
            & (np.abs(lat_off) <= hip_half_width_frac * H)
        )
        shirt_px = cand & cloth & ((upper_band & in_trunk & ~nearer & (drop >= d_sh)) | lower_zone)
        # The rest of the skin goes back to the skin path (arms by `split_arm`, hands dropped).
        cloth = (cloth & ~body_skin) | shirt_px
        upper_band &= cloth
    arm_pieces: list[tuple[np.ndarray, int]] = []  # (mask, +1 left / -1 right)
    headp_wide = cv2.dilate(headp.view(np.uint8), np.ones((7, 7), np.uint8)).view(bool)
    cols = np.arange(w)[None, :]
    sh_row = hs.shoulder_y - y0
    neck_zone = (
        (rows >= neck_row - 2)
        & (rows <= sh_row + 0.05 * H * px_per_m)
        & (np.abs(cols - (hs.head_cx - x0)) < 0.8 * hs.head_width_px)
    )
    min_arm_px = 0.004 * px_per_m2

    def side_of(m: np.ndarray) -> int:
        mv = m & valid
        if not mv.any():
            return 1
        return 1 if float(np.median(lat_off[mv])) > 0 else -1

    for cls, rid in zip(classes, region_ids, strict=False):
        if cls == "not_skin":
            continue
        reg = (region_labels == rid) & ~shirt_px
        if cls == "head":
            # A hand at the chin or cheek often merges with the face and still reads as a head:
            # whatever lies well outside the head prior and the neck is an arm.
            outside = reg & ~headp_wide & ~neck_zone
            if outside.sum() > max(0.15 * reg.sum(), min_arm_px):
                labels[reg & headp & (rows < neck_row)] = LABEL["head"]
                arm_pieces.append((outside, side_of(outside)))
            else:
                labels[reg & (rows < neck_row)] = LABEL["head"]
            continue
        if cls in ("arm_head_or_arms_touching", "both_arms_head"):
            head_part = reg & headp
            if head_part.sum() > 0.05 * reg.sum():
                labels[head_part] = LABEL["head"]
                reg = reg & ~headp & ~(rows < neck_row)
                if cls == "arm_head_or_arms_touching":
                    if reg.any():
                        arm_pieces.append((reg, side_of(reg)))
                    continue
            left = (
                reg & (lat_off > float(np.median(lat_off[reg & valid])))
                if (reg & valid).any()
                else reg
            )
            arm_pieces += [(left, 1), (reg & ~left, -1)]
            continue
        if cls == "crossed_arms":
            upper, lower = split_by_major_axis(reg)
            arm_pieces += [(upper, 1), (lower, -1)]
            continue
        arm_pieces.append((reg, side_of(reg)))
    for m, sd in arm_pieces:
        if not m.any():
            continue
        ua, fa, _hand = split_arm(
            m, points, shoulders[sd], upper_arm_frac * H, forearm_frac * H, fx=fx
        )
        labels[fa] = LABEL["left_lower_arm" if sd > 0 else "right_lower_arm"]
        labels[ua] = LABEL["left_upper_arm" if sd > 0 else "right_upper_arm"]
    # Clothed parts.
    trunk = upper_band & in_trunk & ~front & (drop >= d_sh)
    labels[trunk & (labels == 0)] = LABEL["upper_trunk"]
    arms = cloth & (~in_trunk | front) & (drop >= d_sh - 0.03 * H) & (drop < d_elbow + 0.02 * H)
    arms &= labels == 0
    labels[arms & (lat_off > 0)] = LABEL["left_upper_arm"]
    labels[arms & (lat_off < 0)] = LABEL["right_upper_arm"]
    lower_band = (
        cloth
        & (drop >= d_waist)
        & (drop < d_hip)
        & (np.abs(lat_off) <= hip_half_width_frac * H)
        & (labels == 0)
    )
    labels[lower_band] = LABEL["lower_trunk"]
    return Segmentation(box, labels, list(classes))


def _skin_coloured_shirt(
    body: np.ndarray,
    skin: np.ndarray,
    side: np.ndarray,
    drop: np.ndarray,
    d_top: float,
    d_bottom: float,
    half_width: float,
    neck_row: int,
    *,
    min_frac: float = 0.65,
    min_px: int = 30,
) -> bool:
    """Whether the chest is mostly skin-coloured (a shirt the skin detector takes for skin).

    body, skin (h, w) bool: the user's pixels with depth, the skin regions'; side, drop (h, w)
    metres: lateral offset and drop below the head top. The band between the drops `d_top` and
    `d_bottom` (m), below the neck row `neck_row` and within `half_width` (m) of its median
    side (the trunk's middle; hanging arms are outside it) holds at least `min_frac` skin and
    `min_px` pixels."""
    band = body & (drop > d_top) & (drop < d_bottom)
    band[: max(0, neck_row)] = False
    if band.sum() < min_px:
        return False
    mid = float(np.median(side[band]))
    band &= np.abs(side - mid) < half_width
    n = int(band.sum())
    return n >= min_px and float(skin[band].mean()) >= min_frac


def _trunk_midline(
    cloth: np.ndarray,
    side: np.ndarray,
    drop: np.ndarray,
    d_top: float,
    d_bottom: float,
    mid0: float,
    half_width: float,
    *,
    min_rows: int = 6,
    max_slope: float = 0.6,
) -> tuple[float, float] | None:
    """(a, b) of the trunk's midline side = a + b drop (metres) or None.

    Row means of the clothing within 1.6 trunk half-widths of the first guess `mid0` (arms
    hanging at the sides are symmetric; a raised arm is outside the window), between the drops
    `d_top` and `d_bottom`; a robust (twice trimmed) line through them."""
    band = cloth & (drop > d_top) & (drop < d_bottom) & (np.abs(side - mid0) < 1.6 * half_width)
    # Row means (vectorised: a per-row median loop costs milliseconds); the trimmed line fit
    # below takes care of rows spoiled by an arm.
    n_row = band.sum(axis=1)
    rows_ok = n_row >= 4
    if int(rows_ok.sum()) < min_rows:
        return None
    bs = np.where(band, side, 0.0).sum(axis=1)
    bd = np.where(band, drop, 0.0).sum(axis=1)
    ds, ms, ws = bd[rows_ok] / n_row[rows_ok], bs[rows_ok] / n_row[rows_ok], n_row[rows_ok]
    d, s, w = np.asarray(ds), np.asarray(ms), np.sqrt(np.asarray(ws, float))
    keep = np.ones(d.size, bool)
    for _ in range(3):
        b, a = np.polyfit(d[keep], s[keep], 1, w=w[keep])
        r = s - (a + b * d)
        sig = max(1.4826 * float(np.median(np.abs(r[keep]))), 0.01)
        new = np.abs(r) < 2.5 * sig
        if new.sum() < min_rows or np.array_equal(new, keep):
            break
        keep = new
    if abs(b) > max_slope:
        return None
    return float(a), float(b)


def _label_arm(labels, reg, side, _unused) -> None:
    if not reg.any():
        return
    s = float(np.nanmedian(side[reg]))
    labels[reg] = LABEL["left_lower_arm"] if s > 0 else LABEL["right_lower_arm"]


def _split_lr(labels, reg, side, mid_col) -> None:
    if not reg.any():
        return
    med = float(np.median(side[reg & np.isfinite(side)])) if reg.any() else 0.0
    labels[reg & (side > med)] = LABEL["left_lower_arm"]
    labels[reg & (side <= med)] = LABEL["right_lower_arm"]
