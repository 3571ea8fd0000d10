"""The paper's body-part segmentation (III.C): skin -> skin regions classified by their Table II
features -> head and forearms, then trunks and upper arms from depth and the body model.

This is the faithful reproduction of the paper's method; `PerceptionPipeline` runs it when no
other segmenter is given.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from .part_segmenter import PartSegmentation, UserView
from .region_features import context_features, region_features
from .regions import RegionClassifier
from .segmentation import Segmentation, head_prior, segment_user
from .skin import face_luma_floor, fit_skin_gaussian, gaussian_skin_mask, skin_mask


class SkinRegionSegmenter:
    """The paper's method. region_model: a RegionClassifier, a path, or None for the shipped
    model; adaptive_skin: adapt the skin colour range to the user's face; min_region_m2: skin
    regions smaller than this (square metres at the user's distance) are noise."""

    name = "paper"

    def __init__(
        self, *, region_model=None, adaptive_skin: bool = True, min_region_m2: float = 0.002
    ) -> None:
        if not isinstance(region_model, RegionClassifier):
            region_model = RegionClassifier(region_model)
        self.regions = region_model
        self.adaptive_skin = adaptive_skin
        self.min_region_m2 = float(min_region_m2)

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        t2 = time.perf_counter()
        box, hs = view.box, view.head
        x0, y0, x1, y1 = box
        umask = view.user_mask
        crop = np.ascontiguousarray(view.color[y0:y1, x0:x1])
        ycc = cv2.cvtColor(crop, cv2.COLOR_BGR2YCrCb)
        skin = skin_mask(crop, ycrcb=ycc) & umask
        headp = head_prior(hs, box, umask.shape)
        if self.adaptive_skin:
            seed = headp & skin
            fit = fit_skin_gaussian(crop, seed, min_pixels=40, ycrcb=ycc)
            if fit is not None:
                floor = max(20, face_luma_floor(crop, seed, ycrcb=ycc))
                skin = (
                    gaussian_skin_mask(
                        crop, fit[0], fit[1], max_mahalanobis=3.0, min_luma=floor, ycrcb=ycc
                    )
                    & umask
                )
        skin_u8 = skin.view(np.uint8)
        skin_u8 = cv2.morphologyEx(skin_u8, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        n, rl, st, _ = cv2.connectedComponentsWithStats(skin_u8, connectivity=8)
        # N_n: regions smaller than min_region_m2 (metric, at the user's distance) are noise.
        n_min = max(30, int(self.min_region_m2 * (view.fx / max(view.median_depth_m, 0.3)) ** 2))
        ids = [i for i in range(1, n) if st[i, cv2.CC_STAT_AREA] >= n_min]
        t3 = time.perf_counter()
        timings_ms["skin"] = (t3 - t2) * 1e3
        height, width = view.depth_mm.shape
        if self.regions.feature_frame == "user_box":
            feats = region_features(rl, ids, ref_box=(0, 0, x1 - x0, y1 - y0), stats=st)
        else:
            feats = region_features(rl, ids, image_size=(width, height), stats=st)
            feats[:, [1, 5, 7]] += x0 / width
            feats[:, [2, 6, 8]] += y0 / height
        pts = view.points
        if self.regions.features == "table2+context":
            feats = np.hstack(
                [
                    feats,
                    context_features(rl, ids, headp, pts[..., 2], view.median_depth_m, stats=st),
                ]
            )
        classes = self.regions.predict(feats) if ids else []
        t4 = time.perf_counter()
        timings_ms["regions"] = (t4 - t3) * 1e3
        # Segment on a k-times subsampled grid (boxes to +-k px; the stage is ~k^2 faster).
        k = view.scale
        box_k = (
            x0 // k,
            y0 // k,
            x0 // k + (x1 - x0 + k - 1) // k,
            y0 // k + (y1 - y0 + k - 1) // k,
        )
        seg = segment_user(
            skin[::k, ::k],
            umask[::k, ::k],
            pts[::k, ::k],
            box_k,
            hs.on_grid(k),
            view.body,
            classes,
            rl[::k, ::k],
            ids,
            fx=view.fx / k,
        )
        seg = Segmentation(box, seg.labels, seg.region_classes, scale=k)
        timings_ms["segmentation"] = (
            timings_ms.get("segmentation", 0.0) + (time.perf_counter() - t4) * 1e3
        )
        return PartSegmentation(seg, classes, (rl, ids, feats))
