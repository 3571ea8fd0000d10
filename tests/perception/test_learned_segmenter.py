"""The shipped learned part segmenter: its output contract, a per-part IoU floor on fresh
generated frames, and that it never reads the session's truth.

The IoU floors sit well below the model card's held-out figures (models/parts-*-v1.md) and far
above chance (a part covers 3-30 % of the user, so labelling at random scores < 0.1).
"""

from __future__ import annotations

import shutil
import sys

import numpy as np
import pytest

from schemas.vocab import PARTS
from services.perception.learned_data import grid_shape, labelled_views, part_iou, part_labels
from services.perception.part_segmenter import PartSegmenter
from services.perception.pipeline import PerceptionPipeline
from services.perception.segmenters import make_segmenter

pytest.importorskip("services.sensor.world")

FRESH_SEEDS = [31000, 31001, 31002]  # never used in training (20000-20239) or selection (30000+)
# Measured on these frames with the shipped model: head 0.89, trunks 0.82-0.86, upper arms
# 0.74-0.75, forearms 0.22-0.58 (nine frames: a hidden forearm moves its figure a lot).
FLOOR = {
    "head": 0.7,
    "upper_trunk": 0.6,
    "lower_trunk": 0.6,
    "left_upper_arm": 0.45,
    "right_upper_arm": 0.45,
    "left_lower_arm": 0.12,
    "right_lower_arm": 0.12,
}


@pytest.fixture(scope="module")
def seg():
    return make_segmenter("learned")


@pytest.fixture(scope="module")
def views():
    return list(labelled_views(FRESH_SEEDS, frames_per_seed=3, variety=False))


def test_output_contract(seg, views):
    assert isinstance(seg, PartSegmenter) and seg.name == "learned"
    assert views
    for lv in views:
        t = {}
        out = seg.segment(lv.view, t).segmentation
        k = lv.view.scale
        assert out.scale == k and out.box == lv.view.box
        assert out.labels.shape == grid_shape(lv.view) and out.labels.dtype == np.uint8
        assert set(np.unique(out.labels)) <= set(range(len(PARTS) + 1))
        assert not out.labels[~lv.view.user_mask[::k, ::k]].any()  # only the user's pixels
        assert t["segmentation"] > 0
    again = seg.segment(views[0].view, {}).segmentation.labels
    assert np.array_equal(again, seg.segment(views[0].view, {}).segmentation.labels)


def test_part_iou_floor_on_fresh_frames(seg, views):
    inter = dict.fromkeys(PARTS, 0)
    union = dict.fromkeys(PARTS, 0)
    for lv in views:
        lab = seg.segment(lv.view, {}).segmentation.labels
        mask = lv.view.user_mask[:: lv.view.scale, :: lv.view.scale]
        for p, (i, u) in part_iou(lab, part_labels(lv.classes), mask).items():
            inter[p] += i
            union[p] += u
    iou = {p: inter[p] / max(union[p], 1) for p in PARTS}
    print("\nlearned part IoU on fresh frames:", {p: round(v, 3) for p, v in iou.items()})
    for p in PARTS:
        assert iou[p] >= FLOOR[p], (p, iou[p])


def test_never_reads_truth(tmp_path):
    from services.sensor.generate import main as generate
    from services.sensor.session_format import SessionReader

    assert (
        generate(
            [
                str(tmp_path),
                "--sessions",
                "1",
                "--seed",
                "31010",
                "--seconds",
                "3",
                "--fps",
                "5",
                "--background",
                "4",
            ]
        )
        == 0
    )
    session = next(p for p in tmp_path.iterdir() if p.is_dir())
    opened: list[str] = []
    watching = [False]

    def audit(event, args):
        if watching[0] and event == "open" and args and isinstance(args[0], (str, bytes)):
            opened.append(str(args[0]))

    sys.addaudithook(audit)  # hooks stay for the process; this one only records while watching
    seg = make_segmenter("learned")
    reader = SessionReader(session, labels=False)
    pipe = PerceptionPipeline(
        reader.intrinsics, fps=reader.meta.fps, gravity=reader.gravity, segmenter=seg
    )
    pipe.set_background(reader.background())
    shutil.rmtree(session / "truth")
    frames = [reader[i] for i in range(len(reader))]
    labelled = 0
    watching[0] = True
    try:
        for f in frames:
            res = pipe.process(f.color_bgr, f.depth_mm, frame_index=f.index, time_s=f.timestamp_s)
            if res.segmentation is not None and res.segmentation.labels.any():
                labelled += 1
    finally:
        watching[0] = False
    assert labelled >= len(frames) // 2
    assert not [p for p in opened if "truth" in p], opened
