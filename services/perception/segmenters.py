"""The part segmenters by name, for the service's and eval's `--segmenter learned|paper`.

"learned" is the shipped learned model (the family that won on held-out seeds, a two-stage
forest: see models/parts-forest-v4.md); "paper" the paper's skin-region method
(skin_region_segmenter).
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from .part_segmenter import PartSegmenter

SegmenterName = Literal["learned", "paper"]
SEGMENTER_NAMES: tuple[str, ...] = ("learned", "paper")


def make_segmenter(name: SegmenterName, **kw) -> PartSegmenter:
    """The segmenter called `name`. learned: model (a path; .npz = forest, .onnx = network;
    default the shipped one) and step_m (forest); paper: SkinRegionSegmenter's keywords
    (region_model, adaptive_skin, min_region_m2)."""
    if name == "learned":
        model = kw.pop("model", None)
        if model is not None and Path(model).suffix == ".onnx":
            from .learned_fcn import FcnSegmenter

            if kw:
                raise ValueError(f"learned (network): unknown options {sorted(kw)}")
            return FcnSegmenter(model)
        from .learned_segmenter import LearnedSegmenter

        return LearnedSegmenter(model, **kw)
    if name == "paper":
        from .skin_region_segmenter import SkinRegionSegmenter

        return SkinRegionSegmenter(**kw)
    raise ValueError(f"segmenter: {name!r} is not one of {', '.join(SEGMENTER_NAMES)}")


def pipeline_segmenter(
    segmenter: PartSegmenter | None,
    region_model=None,
    *,
    adaptive_skin: bool = True,
    min_region_m2: float = 0.002,
) -> PartSegmenter:
    """The pipeline's segmentation stage: `segmenter` itself; else the shipped learned one, or,
    when a region model (a regions.RegionModel or a path) is given, the paper's method built
    from it. ValueError when `segmenter` is not a PartSegmenter."""
    if segmenter is None:
        if region_model is None:
            return make_segmenter("learned")
        return make_segmenter(
            "paper",
            region_model=region_model,
            adaptive_skin=adaptive_skin,
            min_region_m2=min_region_m2,
        )
    if not isinstance(segmenter, PartSegmenter):
        raise ValueError(f"segmenter: {segmenter!r} is not a PartSegmenter")
    return segmenter
