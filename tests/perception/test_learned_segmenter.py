"""The shipped learned part segmenter: its output contract, a per-part IoU floor on fresh
generated frames, and that it never reads the session's truth.

The IoU floors sit well below the model cards' held-out figures (models/parts-*.md) and far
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
# Measured on these frames with parts-forest-v2: head 0.89, trunks 0.82-0.86, upper arms
# 0.74-0.75, forearms 0.22-0.58; with v3 (shipped): head 0.89, trunks 0.84, upper arms
# 0.76-0.81, forearms 0.30-0.68 (nine frames: a hidden forearm moves its figure a lot).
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


def _walk_one_by_one(forest, x: np.ndarray) -> np.ndarray:
    """The forest's definition, row by row and tree by tree: left when x[feature] <= threshold,
    leaf probabilities summed in float32 in tree order, then averaged."""
    out = np.zeros((len(x), len(forest.classes)), np.float32)
    for i, row in enumerate(x):
        for root in forest.roots:
            n = int(root)
            while forest.left[n] >= 0:
                n = int(
                    forest.left[n]
                    if row[forest.feature[n]] <= forest.threshold[n]
                    else forest.right[n]
                )
            out[i] += forest.leaf_prob[n]
    return out / len(forest.roots)


@pytest.mark.parametrize("loops", ["compiled", "numpy"])
def test_forest_walk_is_the_tree_by_tree_definition(loops, monkeypatch):
    from sklearn.ensemble import RandomForestClassifier

    from services.perception import forest_walk
    from services.perception.learned_features import FeatureBank
    from services.perception.learned_forest import Forest

    if loops == "numpy":  # the twin that runs without numba
        monkeypatch.setattr(forest_walk, "_walk_compiled", None)
    rng = np.random.default_rng(5)
    x = rng.normal(size=(600, 7)).astype(np.float32)
    y = (x[:, 0] > 0).astype(int) + 2 * (x[:, 3] * x[:, 5] > 0.2) + (x[:, 6] > 1.5)
    model = RandomForestClassifier(n_estimators=4, max_depth=9, random_state=0).fit(x, y)
    forest = Forest.from_sklearn(model, np.arange(7), FeatureBank.sample(0))
    q = rng.normal(size=(300, 7)).astype(np.float32)
    q[:20] = x[:20]  # rows the trees were grown on, besides fresh ones
    # Kept columns only, in the forest's order (what features() gives it).
    used = np.searchsorted(np.arange(7), forest.columns)
    got = forest.predict_proba(q[:, used])
    assert got.dtype == np.float32 and got.shape == (300, len(np.unique(y)))
    assert np.array_equal(got, _walk_one_by_one(forest, q[:, used]))
    # and it is sklearn's forest (leaf probabilities are stored as float16)
    assert np.allclose(got, model.predict_proba(q), atol=2e-3)
    assert forest.predict_proba(q[:0, used]).shape == (0, got.shape[1])


def test_the_segmenter_loops_run_compiled():
    # numba is a dependency: without it every frame takes the slower numpy twins
    from services.perception import forest_walk, jit, learned_features

    assert jit.AVAILABLE
    assert forest_walk._walk_compiled is not None and learned_features._differences is not None


def test_level_order_is_breadth_first_tree_by_tree():
    from services.perception.learned_forest import level_order

    # Two trees in depth-first order: 0 -> (1 -> (2, 3), 4); 5 -> (6, 7)
    left = np.array([1, 2, -1, -1, -1, 6, -1, -1])
    right = np.array([4, 3, -1, -1, -1, 7, -1, -1])
    assert level_order(left, right, np.array([0, 5])).tolist() == [0, 1, 4, 2, 3, 5, 6, 7]


@pytest.mark.parametrize("loops", ["compiled", "numpy"])
def test_features_read_off_grid_probes_as_far_and_clamp_colour(loops, monkeypatch):
    from services.perception import learned_features
    from services.perception.learned_features import (
        FAR_M,
        N_COLOUR,
        N_POSITION,
        FeatureBank,
        GridView,
        features,
    )

    if loops == "numpy":  # the twin that runs without numba
        monkeypatch.setattr(learned_features, "_differences", None)
    rng = np.random.default_rng(3)
    h, w, s = 17, 11, 25.0  # probes reach 0.6 m = 15 grid pixels: many leave the grid
    mask = rng.random((h, w)) < 0.7
    rel = np.where(mask, rng.normal(0, 0.1, (h, w)), FAR_M).astype(np.float32)
    ycc = rng.uniform(0, 255, (h, w, 3)).astype(np.float32)
    g = GridView(mask, rel, ycc, s, 2.0, 5.0, 4.0, 1.7, np.array([120, 140, 115], np.float32))
    bank = FeatureBank.sample(11, n_depth=24, n_colour=12)
    rows, cols = np.nonzero(np.ones((h, w), bool))
    x = features(g, bank, rows, cols)
    assert x.shape == (h * w, bank.n_features) and x.dtype == np.float32

    def depth_at(r, c):
        return rel[r, c] if 0 <= r < h and 0 <= c < w else np.float32(FAR_M)

    nd = len(bank.depth_pairs)
    for i, (r, c) in enumerate(zip(rows, cols, strict=True)):
        for j, (du, dv, eu, ev) in enumerate(bank.depth_pairs):
            a = depth_at(r + int(np.rint(dv * s)), c + int(np.rint(du * s)))
            b = depth_at(r + int(np.rint(ev * s)), c + int(np.rint(eu * s)))
            assert x[i, j] == np.float32(a - b), (i, j)
        for j, (du, dv, ch) in enumerate(bank.colour_probes):
            rr = min(max(r + int(np.rint(dv * s)), 0), h - 1)
            cc = min(max(c + int(np.rint(du * s)), 0), w - 1)
            assert x[i, nd + j] == ycc[rr, cc, int(ch)] - ycc[r, c, int(ch)], (i, j)
    assert x.shape[1] == nd + len(bank.colour_probes) + N_POSITION + N_COLOUR
    # A subset of columns, in any order, is those columns of the whole bank's features.
    pick = rng.permutation(bank.n_features)[:20]
    assert np.array_equal(features(g, bank, rows, cols, pick), x[:, pick])
