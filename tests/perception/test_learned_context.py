"""The two-stage (auto-context) part segmenter's feature code: the context bank, the probability
map, the probes' offsets read on a hand-made map, the model file, and the segmenter running
its second stage on the sub-grid."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.learned_context import (
    MAX_CONTEXT_M,
    AutoContext,
    ContextBank,
    context_features,
    load_model,
    probability_map,
)
from services.perception.learned_forest import Forest
from services.perception.learned_segmenter import (
    DEFAULT_MODEL,
    LearnedSegmenter,
    sample_grid,
)

#: The shipped model is two-stage; Forest.load reads its first stage alone.
STAGE1 = DEFAULT_MODEL


def test_bank_is_seeded_and_reaches_at_most_its_range():
    a = ContextBank.sample(3, 13, 50)
    assert a.offsets.shape == (50, 2) and a.offsets.dtype == np.float32
    assert a.classes.shape == (50,) and set(np.unique(a.classes)) <= set(range(13))
    assert np.all(np.hypot(*a.offsets.T) <= MAX_CONTEXT_M + 1e-6)
    b = ContextBank.sample(3, 13, 50)
    assert np.array_equal(a.offsets, b.offsets) and np.array_equal(a.classes, b.classes)
    assert not np.array_equal(a.offsets, ContextBank.sample(4, 13, 50).offsets)


def test_probability_map_reads_none_off_the_samples():
    p = np.array([[0.1, 0.7, 0.2], [0.0, 0.0, 1.0]], np.float32)
    m = probability_map((3, 4), np.array([0, 2]), np.array([1, 3]), p)
    assert m.shape == (3, 4, 3) and m.dtype == np.float32
    assert np.array_equal(m[0, 1], p[0]) and np.array_equal(m[2, 3], p[1])
    others = np.ones((3, 4), bool)
    others[0, 1] = others[2, 3] = False
    assert np.all(m[others] == [1.0, 0.0, 0.0])


def test_probes_read_the_class_at_their_metric_offset_on_a_hand_made_map():
    h, w, n_cls, px_per_m = 20, 30, 4, 40.0
    rng = np.random.default_rng(0)
    pmap = rng.random((h, w, n_cls)).astype(np.float32)
    # 10 cm right and 5 cm up at 40 cells per metre: 4 cells right, 2 up; and one off the map.
    bank = ContextBank(
        np.array([[0.10, -0.05], [0.0, 0.0], [-0.3, 0.0], [0.0, 0.55]], np.float32),
        np.array([2, 1, 3, 0], np.int32),
        box_m=0.0,
    )
    rows, cols = np.array([10, 3, 19]), np.array([10, 27, 0])
    x = context_features(pmap, px_per_m, rows, cols, bank)
    assert x.shape == (3, 4) and x.dtype == np.float32
    assert x[0, 0] == pmap[8, 14, 2] and x[2, 0] == pmap[17, 4, 2]
    assert x[1, 0] == 0.0  # column 31 is off the map: class 2 reads 0 there
    assert x[0, 1] == pmap[10, 10, 1] and x[1, 1] == pmap[3, 27, 1] and x[2, 1] == pmap[19, 0, 1]
    # 30 cm left is 12 cells: on the map from column 27, off it from columns 10 and 0.
    assert x[1, 2] == pmap[3, 15, 3] and x[0, 2] == 0.0 and x[2, 2] == 0.0
    # 55 cm down is 22 rows: off the map from every row, and class 0 reads 1 there.
    assert np.all(x[:, 3] == 1.0)
    # A subset of probes, in any order, is those columns of the whole bank's.
    assert np.array_equal(context_features(pmap, px_per_m, rows, cols, bank, [3, 0]), x[:, [3, 0]])


def test_probes_read_the_mean_of_a_box_around_their_point():
    h, w, n_cls, px_per_m = 12, 9, 3, 40.0
    pmap = np.random.default_rng(1).random((h, w, n_cls)).astype(np.float32)
    # 7.5 cm at 40 cells per metre is 3 cells: the 3 x 3 cells around the probe's point.
    bank = ContextBank(
        np.array([[0.05, 0.0], [0.0, 0.0], [0.0, 0.0]], np.float32),
        np.array([1, 1, 0], np.int32),
        box_m=0.075,
    )
    x = context_features(pmap, px_per_m, np.array([5, 0]), np.array([2, 0]), bank)
    assert np.isclose(x[0, 0], pmap[4:7, 3:6, 1].mean(), atol=1e-6)  # 2 cells right of (5, 2)
    assert np.isclose(x[0, 1], pmap[4:7, 1:4, 1].mean(), atol=1e-6)
    # In the corner, 5 of the 9 cells are off the map: "none" there, probability 1 of class 0.
    assert np.isclose(x[1, 1], pmap[0:2, 0:2, 1].sum() / 9, atol=1e-6)
    assert np.isclose(x[1, 2], (pmap[0:2, 0:2, 0].sum() + 5) / 9, atol=1e-6)
    # A box of 5 cm is still one cell at 10 cells per metre.
    one = context_features(
        pmap,
        10.0,
        np.array([5]),
        np.array([2]),
        ContextBank(np.zeros((1, 2), np.float32), np.array([2], np.int32), box_m=0.05),
    )
    assert one[0, 0] == pmap[5, 2, 2]


def _one_leaf(stage1: Forest, n_ctx: int, cls: int) -> Forest:
    """A stage-2 forest of one tree that is one leaf: every cell is class `cls`."""
    f = stage1.bank.n_features + len(stage1.classes)
    prob = np.zeros((1, len(stage1.classes)), np.float16)
    prob[0, cls] = 1
    z = np.zeros(1, np.int32)
    return Forest(
        z, z.astype(np.float32), z - 1, z - 1, prob, z, 0, np.array([f + n_ctx - 1], np.int32),
        stage1.classes, stage1.bank,
    )  # fmt: skip


@pytest.fixture(scope="module")
def stage1():
    return Forest.load(STAGE1)


@pytest.mark.slow
def test_model_file_round_trip(tmp_path, stage1):
    bank = ContextBank.sample(0, len(stage1.classes), 8)
    model = AutoContext(stage1, _one_leaf(stage1, 8, 3), bank)
    assert [len(b) for b in model.split_columns()] == [0, 0, 1]
    model.save(tmp_path / "m.npz")
    back = load_model(tmp_path / "m.npz")
    assert isinstance(back, AutoContext)
    for k in ("feature", "threshold", "leaf_prob", "columns", "classes"):
        assert np.array_equal(getattr(back.stage1, k), getattr(stage1, k))
        assert np.array_equal(getattr(back.stage2, k), getattr(model.stage2, k))
    assert np.array_equal(back.context.offsets, bank.offsets)
    stage1.save(tmp_path / "one.npz")
    assert isinstance(load_model(tmp_path / "one.npz"), Forest)
    shipped = load_model(DEFAULT_MODEL)
    assert isinstance(shipped, AutoContext)
    assert np.array_equal(shipped.stage1.threshold, stage1.threshold)


@pytest.fixture(scope="module")
def view():
    pytest.importorskip("services.sensor.world")
    from services.perception.learned_data import labelled_views

    return next(iter(labelled_views([31000], frames_per_seed=1, variety=False))).view


def test_the_second_stage_labels_the_sub_grid_and_lone_pixels_keep_the_first(stage1, view):
    bank = ContextBank.sample(0, len(stage1.classes), 8)
    seg = LearnedSegmenter(AutoContext(stage1, _one_leaf(stage1, 8, 3), bank))
    lab = seg.labels(view)
    first = LearnedSegmenter(stage1).labels(view)
    from services.perception.learned_features import grid_view

    g = grid_view(view)
    s, o, sub = sample_grid(g.mask, g.px_per_m, seg.step_m)
    assert sub.sum() > 50
    # Every user pixel interpolated from the cells reads class 3; pixels away from every cell
    # (the lone ones) read what the first stage says.
    user = g.mask
    assert np.all(lab[~user] == 0)
    assert np.mean(lab[user] == 3) > 0.95
    lone = user & (lab != 3)
    assert np.array_equal(lab[lone], first[lone])
    assert np.mean(first[user] == 3) < 0.5
    assert np.array_equal(lab, seg.labels(view))  # deterministic
