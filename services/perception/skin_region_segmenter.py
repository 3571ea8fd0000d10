"""The paper's body-part segmentation (III.C): skin -> skin regions classified by their Table II
features -> head and forearms, then trunks and upper arms from depth and the body model.

This is the faithful reproduction of the paper's method (`make_segmenter("paper")`, or any
`region_model=` given to the pipeline). Its tuning is skin_region_config.py.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from .part_labels import Segmentation
from .part_segmenter import PartSegmentation, UserView
from .region_features import context_features, region_features
from .regions import RegionClassifier, RegionModel
from .segmentation import head_prior, segment_user
from .skin import adaptive_skin_mask, skin_mask, skin_regions
from .skin_region_config import SkinRegionConfig, UserSegmentationConfig
from .stage_timing import stage_timer


class SkinRegionSegmenter:
    """The paper's method. region_model: a RegionModel (e.g. a RegionClassifier), a path to
    one, or None for the shipped model; skin, user: the configs of the skin step and of the
    user segmentation (None = the defaults); adaptive_skin (adapt the skin colour range to the
    user's face) and min_region_m2 (skin regions smaller than this, square metres at the user's
    distance, are noise), when given, override those two fields of `skin`."""

    name = "paper"

    def __init__(
        self,
        *,
        region_model: RegionModel | str | Path | None = None,
        adaptive_skin: bool | None = None,
        min_region_m2: float | None = None,
        skin: SkinRegionConfig | None = None,
        user: UserSegmentationConfig | None = None,
    ) -> None:
        if region_model is None or isinstance(region_model, str | Path):
            region_model = RegionClassifier(region_model)
        elif not isinstance(region_model, RegionModel):
            raise ValueError(
                f"region_model: {type(region_model).__name__} is neither a path nor a "
                "RegionModel (feature_frame, features, predict)"
            )
        self.regions = region_model
        skin = SkinRegionConfig() if skin is None else skin
        if adaptive_skin is not None:
            skin = replace(skin, adaptive_skin=bool(adaptive_skin))
        if min_region_m2 is not None:
            skin = replace(skin, min_region_m2=float(min_region_m2))
        self.skin = skin
        self.user = UserSegmentationConfig() if user is None else user

    @property
    def adaptive_skin(self) -> bool:
        return self.skin.adaptive_skin

    @property
    def min_region_m2(self) -> float:
        return self.skin.min_region_m2

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        with stage_timer(timings_ms, "skin"):
            skin, headp, regions = self._skin(view)
        with stage_timer(timings_ms, "regions"):
            classes, feats = self._classify(view, headp, regions)
        with stage_timer(timings_ms, "segmentation"):
            seg = self._segment_user(view, skin, classes, regions)
        rl, ids, _ = regions
        return PartSegmentation(seg, classes, (rl, ids, feats))

    def _skin(self, view: UserView):
        """The user's skin over the box ((h, w) bool), the head prior, and the skin regions
        (labels (h, w) int32, kept ids, stats)."""
        cfg = self.skin
        x0, y0, x1, y1 = view.box
        umask = view.user_mask
        crop = np.ascontiguousarray(view.color[y0:y1, x0:x1])
        ycc = cv2.cvtColor(crop, cv2.COLOR_BGR2YCrCb)
        skin = skin_mask(crop, ycrcb=ycc) & umask
        headp = head_prior(view.head, view.box, umask.shape)
        if cfg.adaptive_skin:
            adapted = adaptive_skin_mask(
                crop,
                headp & skin,
                max_mahalanobis=cfg.max_mahalanobis,
                min_seed_pixels=cfg.min_seed_pixels,
                min_luma=cfg.min_luma,
                ycrcb=ycc,
            )
            skin = adapted & umask
        opening = np.ones((cfg.open_px, cfg.open_px), np.uint8)
        skin_u8 = cv2.morphologyEx(skin.view(np.uint8), cv2.MORPH_OPEN, opening)
        # N_n: regions smaller than min_region_m2 (metric, at the user's distance) are noise.
        px_per_m = view.fx / max(view.median_depth_m, cfg.min_depth_m)
        n_min = max(cfg.min_region_px, int(cfg.min_region_m2 * px_per_m**2))
        return skin, headp, skin_regions(skin_u8, n_min)

    def _classify(self, view: UserView, headp: np.ndarray, regions) -> tuple[list[str], np.ndarray]:
        """Each kept region's class and its (R, 9 or 11) features."""
        rl, ids, st = regions
        x0, y0, x1, y1 = view.box
        height, width = view.depth_mm.shape
        if self.regions.feature_frame == "user_box":
            feats = region_features(rl, ids, ref_box=(0, 0, x1 - x0, y1 - y0), stats=st)
        else:
            feats = region_features(rl, ids, image_size=(width, height), stats=st)
            feats[:, [1, 5, 7]] += x0 / width
            feats[:, [2, 6, 8]] += y0 / height
        if self.regions.features == "table2+context":
            z = view.points[..., 2]
            ctx = context_features(rl, ids, headp, z, view.median_depth_m, stats=st)
            feats = np.hstack([feats, ctx])
        classes = self.regions.predict(feats) if ids else []
        return classes, feats

    def _segment_user(self, view: UserView, skin: np.ndarray, classes, regions) -> Segmentation:
        """segment_user on a k-times subsampled grid (boxes to +-k px; the stage is ~k^2
        faster)."""
        rl, ids, _ = regions
        x0, y0, x1, y1 = view.box
        k = view.scale
        box_k = (
            x0 // k,
            y0 // k,
            x0 // k + (x1 - x0 + k - 1) // k,
            y0 // k + (y1 - y0 + k - 1) // k,
        )
        seg = segment_user(
            skin[::k, ::k],
            view.user_mask[::k, ::k],
            view.points[::k, ::k],
            box_k,
            view.head.on_grid(k),
            view.body,
            classes,
            rl[::k, ::k],
            ids,
            fx=view.fx / k,
            config=self.user,
        )
        return Segmentation(view.box, seg.labels, seg.region_classes, scale=k)
