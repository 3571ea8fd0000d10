"""The tuning of the paper's part segmentation (skin_region_segmenter.py, segmentation.py).

`SkinRegionConfig` is the skin and region step; `UserSegmentationConfig` the labelling of the
user's pixels (segmentation.segment_user). Lengths are metres, areas square metres (at the
user's distance), "frac" fields fractions of the stature H unless they say otherwise, and "px"
fields pixels of the grid the segmentation runs on. Heights ("drops") are measured down from
the head top along the vertical (body_model.BodyModel).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SkinRegionConfig:
    """Skin colour and skin regions (skin.py, paper III.C.2)."""

    #: Adapt the skin colour range to the user's face (skin.adaptive_skin_mask).
    adaptive_skin: bool = True
    #: Fewest fixed-rule skin pixels of the head prior that seed the face's colour model.
    min_seed_pixels: int = 40
    #: Mahalanobis radius of skin around the face's (Cb, Cr) mean.
    max_mahalanobis: float = 3.0
    #: Lowest luma floor of skin (0..255; the face's own floor is usually higher).
    min_luma: int = 20
    #: Side of the square opening that removes single-pixel skin specks (px, full resolution).
    open_px: int = 3
    #: Skin regions smaller than this are noise (N_n, m^2 at the user's distance) ...
    min_region_m2: float = 0.002
    #: ... and smaller than this always (px).
    min_region_px: int = 30
    #: Nearest depth used to turn metres into pixels (m).
    min_depth_m: float = 0.3

    def __post_init__(self) -> None:
        if self.min_region_m2 < 0:
            raise ValueError(f"min_region_m2: must be >= 0, got {self.min_region_m2}")
        if self.max_mahalanobis <= 0:
            raise ValueError(f"max_mahalanobis: must be > 0, got {self.max_mahalanobis}")


@dataclass(frozen=True)
class UserSegmentationConfig:
    """segment_user: skin regions to head and forearms, clothing to trunks and upper arms."""

    # -- anthropometry (Drillis-Contini; fractions of stature) --------------------------------
    #: Upper trunk band half-width about the trunk's midline.
    trunk_half_width_frac: float = 0.095
    #: Lower trunk band half-width.
    hip_half_width_frac: float = 0.105
    #: Lateral offset of each shoulder joint from the midline.
    shoulder_offset_frac: float = 0.105
    #: Upper-arm length, from the joint (not the acromion).
    upper_arm_frac: float = 0.170
    #: Forearm length.
    forearm_frac: float = 0.146
    #: Hand length (for the area of a bare arm).
    hand_frac: float = 0.108
    #: The upper trunk begins this far above the shoulder level (the shoulders' top).
    shoulder_band_frac: float = 0.02
    #: Clothed upper arms begin this far above the top of the upper trunk.
    arm_band_frac: float = 0.03
    #: Clothed upper arms end this far below the elbow level (the waist with arms hanging).
    elbow_band_frac: float = 0.02
    # -- the chest's depth plane ---------------------------------------------------------------
    #: Clothing this far in front of the trunk's plane is arm, not trunk (m).
    arm_front_m: float = 0.07
    #: The plane is fitted to the band's core: this fraction of the trunk half-width.
    plane_core_frac: float = 0.6
    #: Fewest core pixels for a plane (px).
    plane_min_px: int = 50
    #: Points beyond this many residual sigmas are dropped before the refit ...
    plane_trim_sigma: float = 2.5
    #: ... the sigma being at least this (m).
    plane_min_sigma_m: float = 0.01
    # -- the trunk's midline ---------------------------------------------------------------------
    #: Fewest chest clothing pixels for a measured midline (else the head top's vertical, px).
    midline_min_chest_px: int = 20
    #: Row means within this many trunk half-widths of the first guess make the line.
    midline_window: float = 1.6
    #: Fewest rows (each with at least midline_min_row_px pixels) for a line.
    midline_min_rows: int = 6
    midline_min_row_px: int = 4
    #: Steeper lines (lateral m per m of drop) are not a trunk.
    midline_max_slope: float = 0.6
    # -- skin that is really shirt ---------------------------------------------------------------
    #: A shoulder-to-waist band at least this much skin is a skin-coloured shirt.
    shirt_skin_frac: float = 0.65
    #: Fewest band pixels for that decision (px).
    shirt_min_px: int = 30
    #: An arm-class skin region over this many times the area of the arms its class names has
    #: leaked into the shirt.
    leak_factor: float = 1.5
    #: Width of a bare arm, for that area (m).
    arm_width_m: float = 0.09
    #: Area of a head merged with the arms, added to it (m^2).
    head_area_m2: float = 0.03
    # -- head and arm regions ----------------------------------------------------------------
    #: The head prior (segmentation.head_prior) is widened by a square of this side (px) ...
    head_margin_px: int = 7
    #: ... and a "head" region with more than this share outside it (and outside the neck)
    #: gives that part to an arm (a hand at the chin).
    head_outside_frac: float = 0.15
    #: An arm-and-head region is cut at the head prior when more than this share lies in it.
    head_share_frac: float = 0.05
    #: The neck zone: from this many rows above the neck ...
    neck_zone_above_px: int = 2
    #: ... to this far below the shoulders (fraction of stature) ...
    neck_zone_below_frac: float = 0.05
    #: ... within this many head widths of the head's centre column.
    neck_zone_half_width: float = 0.8
    #: Arm pieces smaller than this are not split off a head region (m^2).
    min_arm_m2: float = 0.004
    #: Nearest depth used to turn metres into pixels (m).
    min_depth_m: float = 0.3
