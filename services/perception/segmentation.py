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
All work runs inside the user's bounding box. Output labels are part_labels.LABEL (1 + PARTS
index, 0 = none). Every threshold is a field of skin_region_config.UserSegmentationConfig.
"""

from __future__ import annotations

import cv2
import numpy as np

from .arm_split import split_arm, split_by_major_axis
from .body_model import BodyModel
from .part_labels import LABEL, Segmentation
from .persons import HeadShoulders
from .skin_region_config import UserSegmentationConfig

__all__ = ["LABEL", "Segmentation", "head_prior", "segment_user", "split_by_major_axis"]

DEFAULT_CONFIG = UserSegmentationConfig()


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
    config: UserSegmentationConfig = DEFAULT_CONFIG,
) -> Segmentation:
    """Label the user's pixels with the seven parts.

    skin, user : (h, w) bool over `box`; points (h, w, 3) float32 camera-frame metres (NaN where
    no depth); hs the head-and-shoulders fit; body the anthropometric model; classes the class of
    each skin region `region_ids` in `region_labels` ((h, w) int32); fx the focal length (px) of
    the grid. `config` holds every threshold, with its unit (skin_region_config.py): the body's
    bands and segment lengths as fractions of stature, the chest's depth plane, the midline,
    the tests for skin that is really shirt (a skin-coloured shirt, or an arm region that
    leaked into one: its skin on the trunk's surface is labelled as clothing) and the head.
    """
    cfg = config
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
    d_sh = body.drop_m["shoulder"] - cfg.shoulder_band_frac * H
    d_waist = body.drop_m["waist"]
    d_hip = body.drop_m["crotch"]
    d_elbow = body.drop_m["waist"]  # elbow height = waist height with arms hanging
    trunk_hw = cfg.trunk_half_width_frac * H
    # Image scale at the user's distance.
    px_per_m = fx / max(float(body.head_top[2]), cfg.min_depth_m)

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
        min_frac=cfg.shirt_skin_frac,
        min_px=cfg.shirt_min_px,
    )
    if shirt_skin:
        # Such skin below the neck is clothing until the depth test below returns the arms.
        cloth = cloth | (body_skin & valid & ~headp & (rows >= neck_row))
    # Trunk midline from the clothing of the chest band (robust to asymmetric arms).
    chest = cloth & (drop > d_sh) & (drop < body.drop_m["chest"])
    mid_side = float(np.median(side[chest])) if chest.sum() > cfg.midline_min_chest_px else 0.0
    # A sideways lean tilts the trunk's midline: follow it (a line side = a + b drop through the
    # clothing's row medians between the shoulders and the crotch), so the trunk bands are not
    # clipped on one side (which under-reads the lean and biases the trunk's yaw).
    mid_line = _trunk_midline(
        cloth,
        side,
        drop,
        d_sh,
        d_hip,
        mid_side,
        trunk_hw,
        min_rows=cfg.midline_min_rows,
        max_slope=cfg.midline_max_slope,
        window=cfg.midline_window,
        min_row_px=cfg.midline_min_row_px,
    )
    if mid_line is not None:
        a_mid, b_mid = mid_line
        mid_side = a_mid + b_mid * (d_sh + cfg.shoulder_band_frac * H)
        lat_off = side - (a_mid + b_mid * np.where(valid, drop, 0.0))
    else:
        lat_off = side - mid_side
    shoulder_c = body.head_top + down * (d_sh + cfg.shoulder_band_frac * H) + lat * mid_side
    shoulders = {
        +1: shoulder_c + lat * cfg.shoulder_offset_frac * H,
        -1: shoulder_c - lat * cfg.shoulder_offset_frac * H,
    }

    upper_band = cloth & (drop >= d_sh - cfg.arm_band_frac * H) & (drop < d_waist)
    in_trunk = np.abs(lat_off) <= trunk_hw
    # Arms in front of the chest: clothing clearly nearer than the trunk's plane.
    core = upper_band & (np.abs(lat_off) < cfg.plane_core_frac * trunk_hw)
    front = np.zeros((h, w), bool)
    nearer = np.zeros((h, w), bool)  # anywhere clearly in front of the chest's plane
    if core.sum() > cfg.plane_min_px:
        zc = points[..., 2][core]
        lc = lat_off[core]
        # Depth varies with height too when the person leans forward or back.
        A = np.stack([np.ones_like(lc), lc, drop[core]], 1)
        coef = np.linalg.lstsq(A, zc, rcond=None)[0]
        res = zc - A @ coef
        keep = np.abs(res) < cfg.plane_trim_sigma * max(np.std(res), cfg.plane_min_sigma_m)
        coef = np.linalg.lstsq(A[keep], zc[keep], rcond=None)[0]
        plane = coef[0] + coef[1] * lat_off + coef[2] * np.where(valid, drop, 0.0)
        nearer = points[..., 2] < plane - cfg.arm_front_m
        front = upper_band & nearer
    # Skin that is really shirt: a skin-coloured shirt (`shirt_skin`: all skin is a candidate),
    # or an arm region far larger than the arms its class names (the skin detector leaked into
    # patches of a similar-coloured shirt and merged them with a hand: that region's skin is a
    # candidate). Candidates on the trunk's surface inside the trunk bands are trunk; bare arms
    # across the chest or belly stay arm by the depth test (`nearer`).
    px_per_m2 = px_per_m**2
    arm_m2 = (cfg.upper_arm_frac + cfg.forearm_frac + cfg.hand_frac) * H * cfg.arm_width_m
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
                area_m2 = n_arms[cls] * arm_m2 + cfg.head_area_m2  # a head may be merged in
                if reg.sum() > cfg.leak_factor * px_per_m2 * area_m2:
                    leak |= reg
    shirt_px = np.zeros((h, w), bool)
    if shirt_skin or leak.any():
        cand = body_skin if shirt_skin else leak
        if not shirt_skin:
            extra = leak & valid & (rows >= neck_row) & ~headp
            cloth = cloth | extra
            upper_band = upper_band | (
                extra & (drop >= d_sh - cfg.arm_band_frac * H) & (drop < d_waist)
            )
        lower_zone = (
            (drop >= d_waist)
            & (drop < d_hip)
            & ~nearer
            & (np.abs(lat_off) <= cfg.hip_half_width_frac * H)
        )
        shirt_px = cand & cloth & ((upper_band & in_trunk & ~nearer & (drop >= d_sh)) | lower_zone)
        # The rest of the skin goes back to the skin path (arms by `split_arm`, hands dropped).
        cloth = (cloth & ~body_skin) | shirt_px
        upper_band &= cloth
    arm_pieces: list[tuple[np.ndarray, int]] = []  # (mask, +1 left / -1 right)
    margin = np.ones((cfg.head_margin_px, cfg.head_margin_px), np.uint8)
    headp_wide = cv2.dilate(headp.view(np.uint8), margin).view(bool)
    cols = np.arange(w)[None, :]
    sh_row = hs.shoulder_y - y0
    neck_zone = (
        (rows >= neck_row - cfg.neck_zone_above_px)
        & (rows <= sh_row + cfg.neck_zone_below_frac * H * px_per_m)
        & (np.abs(cols - (hs.head_cx - x0)) < cfg.neck_zone_half_width * hs.head_width_px)
    )
    min_arm_px = cfg.min_arm_m2 * px_per_m2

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
            if outside.sum() > max(cfg.head_outside_frac * reg.sum(), min_arm_px):
                labels[reg & headp & (rows < neck_row)] = LABEL["head"]
                arm_pieces.append((outside, side_of(outside)))
            else:
                labels[reg & (rows < neck_row)] = LABEL["head"]
            continue
        if cls in ("arm_head_or_arms_touching", "both_arms_head"):
            head_part = reg & headp
            if head_part.sum() > cfg.head_share_frac * reg.sum():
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
            m, points, shoulders[sd], cfg.upper_arm_frac * H, cfg.forearm_frac * H, fx=fx
        )
        labels[fa] = LABEL["left_lower_arm" if sd > 0 else "right_lower_arm"]
        labels[ua] = LABEL["left_upper_arm" if sd > 0 else "right_upper_arm"]
    # Clothed parts.
    trunk = upper_band & in_trunk & ~front & (drop >= d_sh)
    labels[trunk & (labels == 0)] = LABEL["upper_trunk"]
    top, bottom = d_sh - cfg.arm_band_frac * H, d_elbow + cfg.elbow_band_frac * H
    arms = cloth & (~in_trunk | front) & (drop >= top) & (drop < bottom)
    arms &= labels == 0
    labels[arms & (lat_off > 0)] = LABEL["left_upper_arm"]
    labels[arms & (lat_off < 0)] = LABEL["right_upper_arm"]
    lower_band = (
        cloth
        & (drop >= d_waist)
        & (drop < d_hip)
        & (np.abs(lat_off) <= cfg.hip_half_width_frac * H)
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
    window: float = 1.6,
    min_row_px: int = 4,
) -> tuple[float, float] | None:
    """(a, b) of the trunk's midline side = a + b drop (metres) or None.

    Row means of the clothing within `window` trunk half-widths of the first guess `mid0` (arms
    hanging at the sides are symmetric; a raised arm is outside the window), between the drops
    `d_top` and `d_bottom`, over at least `min_rows` rows of `min_row_px` pixels; a robust
    (twice trimmed) line through them, None when steeper than `max_slope`."""
    near = np.abs(side - mid0) < window * half_width
    band = cloth & (drop > d_top) & (drop < d_bottom) & near
    # Row means (vectorised: a per-row median loop costs milliseconds); the trimmed line fit
    # below takes care of rows spoiled by an arm.
    n_row = band.sum(axis=1)
    rows_ok = n_row >= min_row_px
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
