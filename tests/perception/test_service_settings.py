"""The perception service's segmenter setting: the two segmenters by name, nothing else."""

import pytest
from pydantic import ValidationError

from services.perception.learned_segmenter import LearnedSegmenter
from services.perception.segmenters import make_segmenter
from services.perception.service import PerceptionSettings
from services.perception.skin_region_segmenter import SkinRegionSegmenter


def test_segmenter_setting_defaults_to_the_learned_model_and_takes_the_paper_method():
    assert PerceptionSettings().segmenter == "learned"
    assert PerceptionSettings(segmenter="paper").segmenter == "paper"
    with pytest.raises(ValidationError, match="segmenter"):
        PerceptionSettings(segmenter="skin")


def test_segmenters_by_name():
    assert isinstance(make_segmenter("learned"), LearnedSegmenter)
    assert isinstance(make_segmenter("paper", adaptive_skin=False), SkinRegionSegmenter)
    with pytest.raises(ValueError, match="segmenter"):
        make_segmenter("skin")
