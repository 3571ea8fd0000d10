"""Robust part extents (Segmentation.part_extents): the stillness features' boxes."""

import numpy as np
import pytest

from services.perception.part_labels import LABEL, Segmentation


def _seg(labels: np.ndarray, scale: int = 1) -> Segmentation:
    h, w = labels.shape
    return Segmentation((40, 30, 40 + scale * w, 30 + scale * h), labels, [], scale)


@pytest.mark.parametrize("scale", [1, 2])
def test_no_trim_is_the_bounding_box(scale):
    rng = np.random.default_rng(3)
    lab = rng.integers(0, len(LABEL) + 1, size=(60, 45)).astype(np.uint8)
    lab[lab == LABEL["head"]] = 0
    lab[5:9, 7:10] = LABEL["head"]
    seg = _seg(lab, scale)
    boxes, ext = seg.part_boxes(), seg.part_extents(0.0)
    assert set(boxes) == set(ext)
    for part in LABEL:
        assert (boxes[part] is None) == (ext[part] is None)
        if boxes[part] is not None:
            assert ext[part] == pytest.approx(boxes[part])


def test_stray_cells_move_the_box_not_the_extent():
    lab = np.zeros((100, 80), np.uint8)
    lab[20:60, 10:30] = LABEL["upper_trunk"]  # 800 cells
    clean = _seg(lab).part_extents(0.05)["upper_trunk"]
    lab[95, 78] = LABEL["upper_trunk"]  # speckle far away: 1 cell of 801
    lab[2, 1] = LABEL["upper_trunk"]
    seg = _seg(lab)
    box = seg.part_boxes()["upper_trunk"]
    ext = seg.part_extents(0.05)["upper_trunk"]
    assert box == (41, 32, 119, 126)  # the full box spans the speckle
    assert ext == pytest.approx(clean, abs=1.0)  # one cell: the count grew by two
    # 5 % of 40 columns is 2: the trimmed extent lies inside the block by at most that
    x0, y0, x1, y1 = ext
    assert 50 <= x0 <= 52 and 68 <= x1 <= 70 and 50 <= y0 <= 52 and 88 <= y1 <= 90


def test_small_parts_are_missing_and_trim_is_checked():
    lab = np.zeros((20, 20), np.uint8)
    lab[3, 3:10] = LABEL["head"]  # 7 cells
    ext = _seg(lab).part_extents()
    assert ext["head"] is None
    assert all(v is None for v in ext.values())
    with pytest.raises(ValueError, match="trim"):
        _seg(lab).part_extents(0.5)


def _held_body() -> np.ndarray:
    """A crude still body on a 120 x 80 grid: head, trunks, upper arms, forearms."""
    lab = np.zeros((120, 80), np.uint8)
    lab[5:20, 32:48] = LABEL["head"]
    lab[22:50, 25:55] = LABEL["upper_trunk"]
    lab[50:75, 27:53] = LABEL["lower_trunk"]
    lab[22:48, 15:25] = LABEL["right_upper_arm"]
    lab[22:48, 55:65] = LABEL["left_upper_arm"]
    lab[48:70, 15:25] = LABEL["right_lower_arm"]
    lab[48:70, 55:65] = LABEL["left_lower_arm"]
    return lab


@pytest.mark.parametrize("robust", [True, False])
def test_speckle_on_a_still_body_is_not_movement(robust):
    """A body held still for 6 s whose segmentation scatters a few stray cells of two parts each
    frame (as a segmenter's speckle does): the robust extents declare the pose, the full boxes
    read the speckle as movement."""
    from dataclasses import replace

    from services.perception.stage_config import StaticPoseConfig
    from services.perception.static_pose import StillnessDetector, part_box_features

    cfg = StaticPoseConfig() if robust else replace(StaticPoseConfig(), box_trim=0.0)
    det = StillnessDetector(**cfg.detector_kwargs())
    rng = np.random.default_rng(11)
    body = _held_body()
    parts = ["upper_trunk", "lower_trunk", "head", "left_upper_arm"]
    last, starts = None, 0
    for k in range(60):
        lab = body.copy()
        for part in rng.choice(parts, size=2, replace=False):
            ys = rng.integers(0, 120, size=3)
            xs = rng.integers(0, 80, size=3)
            lab[ys, xs] = LABEL[str(part)]
        f, s = part_box_features(_seg(lab).part_extents(cfg.box_trim), last)
        last = last if f is None else f
        starts += sum(e.kind == "start" for e in det.update(f, k / 10.0, k, scale=s))
    assert starts == (1 if robust else 0)
