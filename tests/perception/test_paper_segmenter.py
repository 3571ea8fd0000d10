"""The paper's segmenter runs the functions the other tests check: the adaptive skin rule and the
region filter of skin.py, its region model through the RegionModel protocol, and the user
segmentation's thresholds from its frozen config (development seed 1237)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from schemas.vocab import PARTS
from services.perception.part_segmenter import PartSegmentation, UserView
from services.perception.pipeline import PerceptionPipeline
from services.perception.regions import RegionClassifier, RegionModel
from services.perception.segmentation import LABEL, head_prior
from services.perception.skin import (
    adaptive_skin_mask,
    remove_small_regions,
    skin_mask,
    skin_regions,
)
from services.perception.skin_region_config import SkinRegionConfig, UserSegmentationConfig
from services.perception.skin_region_segmenter import SkinRegionSegmenter
from services.perception.train_regions import _AnyRegion

world_mod = pytest.importorskip("services.sensor.world")


class _Recording:
    """Delegates to a segmenter and keeps the views it was given."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.views: list[UserView] = []

    def segment(self, view: UserView, timings_ms: dict[str, float]) -> PartSegmentation:
        self.views.append(view)
        return self.inner.segment(view, timings_ms)


@pytest.fixture(scope="module")
def views():
    """Three frames' user views of a rendered session, as the pipeline hands them over."""
    world = world_mod.SyntheticWorld(seed=1237, fps=15.0, seconds=3.0)
    rec = _Recording(SkinRegionSegmenter())
    pipe = PerceptionPipeline(world.intrinsics, fps=15.0, gravity=world.gravity, segmenter=rec)
    pipe.set_background(world.background_frames(4))
    for i in (0, 10, 20):
        fr = world.render(i)
        pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s)
    assert rec.views, "the user was not found"
    return rec.views


def test_the_skin_that_runs_is_adaptive_skin_mask_with_the_configs_constants(views):
    cfg = SkinRegionConfig()
    seg = SkinRegionSegmenter()
    for view in views:
        x0, y0, x1, y1 = view.box
        crop = np.ascontiguousarray(view.color[y0:y1, x0:x1])
        fixed = skin_mask(crop) & view.user_mask
        seed = head_prior(view.head, view.box, view.user_mask.shape) & fixed
        expect = (
            adaptive_skin_mask(
                crop,
                seed,
                max_mahalanobis=cfg.max_mahalanobis,
                min_seed_pixels=cfg.min_seed_pixels,
                min_luma=cfg.min_luma,
            )
            & view.user_mask
        )
        skin, _, (labels, ids, _) = seg._skin(view)
        assert np.array_equal(skin, expect)
        assert skin.any() and ids
        kept = np.isin(labels, ids)
        assert kept.sum() <= skin.sum()  # opened and filtered, never grown


def test_adaptive_skin_mask_takes_a_converted_image_and_falls_back_to_the_fixed_rule(views):
    view = views[0]
    x0, y0, x1, y1 = view.box
    crop = np.ascontiguousarray(view.color[y0:y1, x0:x1])
    seed = head_prior(view.head, view.box, view.user_mask.shape) & skin_mask(crop)
    ycc = cv2.cvtColor(crop, cv2.COLOR_BGR2YCrCb)
    a = adaptive_skin_mask(crop, seed, min_seed_pixels=40)
    assert np.array_equal(a, adaptive_skin_mask(crop, seed, min_seed_pixels=40, ycrcb=ycc))
    assert not np.array_equal(a, skin_mask(crop))  # the face's colour model changed it
    never = adaptive_skin_mask(crop, seed, min_seed_pixels=int(seed.sum()) + 1)
    assert np.array_equal(never, skin_mask(crop))


def test_skin_regions_and_remove_small_regions_agree():
    m = np.zeros((30, 30), bool)
    m[2:4, 2:4] = True  # 4 px
    m[10:20, 10:20] = True  # 100 px
    m[25:28, 0:5] = True  # 15 px
    labels, ids, stats = skin_regions(m, 10)
    assert len(ids) == 2 and all(stats[i, cv2.CC_STAT_AREA] >= 10 for i in ids)
    assert np.array_equal(np.isin(labels, ids), remove_small_regions(m, 10))
    with pytest.raises(ValueError, match="min_pixels"):
        skin_regions(m, -1)


def test_region_models_are_checked_by_their_protocol():
    assert isinstance(RegionClassifier(), RegionModel)
    stand_in = _AnyRegion()
    assert isinstance(stand_in, RegionModel)
    assert SkinRegionSegmenter(region_model=stand_in).regions is stand_in

    class NoFeatures:
        feature_frame = "user_box"

        def predict(self, f):
            return []

    with pytest.raises(ValueError, match="region_model: NoFeatures"):
        SkinRegionSegmenter(region_model=NoFeatures())


def test_keywords_override_the_skin_config():
    seg = SkinRegionSegmenter(adaptive_skin=False, skin=SkinRegionConfig(min_region_px=50))
    assert seg.skin == SkinRegionConfig(adaptive_skin=False, min_region_px=50)
    assert SkinRegionSegmenter(min_region_m2=0.01).skin.min_region_m2 == 0.01
    with pytest.raises(ValueError, match="min_region_m2"):
        SkinRegionConfig(min_region_m2=-1.0)


def test_the_user_segmentation_reads_its_thresholds_from_its_config(views):
    default = SkinRegionSegmenter()
    narrow = SkinRegionSegmenter(user=UserSegmentationConfig(trunk_half_width_frac=0.05))
    no_lower = SkinRegionSegmenter(user=UserSegmentationConfig(hip_half_width_frac=0.0))
    n = {"default": 0, "narrow": 0, "lower": 0, "no_lower": 0}
    for view in views:
        d = default.segment(view, {}).segmentation.labels
        n["default"] += int((d == LABEL["upper_trunk"]).sum())
        n["lower"] += int((d == LABEL["lower_trunk"]).sum())
        nl = narrow.segment(view, {}).segmentation.labels
        n["narrow"] += int((nl == LABEL["upper_trunk"]).sum())
        n["no_lower"] += int(
            (no_lower.segment(view, {}).segmentation.labels == LABEL["lower_trunk"]).sum()
        )
        assert set(np.unique(d)) <= set(range(len(PARTS) + 1))
    assert n["default"] > 0 and n["narrow"] < n["default"]
    assert n["lower"] > 0 and n["no_lower"] < n["lower"]


def test_training_regions_are_collected_through_the_stand_in_classifier():
    from schemas.vocab import SKIN_REGION_CLASSES
    from services.perception.regions import NOT_SKIN
    from services.perception.train_regions import collect

    fu, fi, ys, gs = collect([1238], frames_per_session=3, seconds=3.0)
    assert fu.shape[1] == 11 and fi.shape[1] == 9
    assert len(fu) == len(fi) == len(ys) == len(gs) > 0
    assert set(ys) <= set(SKIN_REGION_CLASSES) | {NOT_SKIN}
