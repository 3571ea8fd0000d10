"""`accessibot train-parts --stage1 MODEL` on a tiny set: the second stage is reproducible from
its seed, an interrupted run resumed gives the same model, bad arguments exit 2, and the
features it learns from are the ones the segmenter computes at inference."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception import train_parts
from services.perception.learned_context import AutoContext, load_model
from services.perception.learned_forest import Forest
from services.perception.learned_segmenter import DEFAULT_MODEL, LearnedSegmenter, sample_grid

pytest.importorskip("sklearn")
pytest.importorskip("services.sensor.world")

#: The shipped two-stage model: --stage1 keeps its first stage and grows a new second one.
STAGE1 = DEFAULT_MODEL
TINY = [
    "--stage1",
    str(STAGE1),
    "--train-seeds",
    "21000,21001",
    "--frames-per-seed",
    "2",
    "--chunk-seeds",
    "1",
    "--pixels",
    "300",
    "--trees",
    "2",
    "--max-depth",
    "6",
    "--bootstrap",
    "500",
    "--context",
    "24",
    "--heldout-seeds",
    "",
    "--seed",
    "7",
]


def _run(tmp, name, *extra) -> AutoContext:
    out = tmp / f"{name}.npz"
    rc = train_parts.main([*TINY, "--work", str(tmp / name), "--out", str(out), *extra])
    assert rc == 0
    model = load_model(out)
    assert isinstance(model, AutoContext)
    return model


def _same(a: AutoContext, b: AutoContext) -> bool:
    keys = ("feature", "threshold", "left", "right", "leaf_prob", "roots", "columns", "classes")
    return all(np.array_equal(getattr(a.stage2, k), getattr(b.stage2, k)) for k in keys) and (
        np.array_equal(a.context.offsets, b.context.offsets)
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train2")
    return tmp, _run(tmp, "a")


@pytest.mark.slow
def test_second_stage_is_reproducible_from_its_seed(reference):
    tmp, a = reference
    assert len(a.stage2.roots) == 2 and a.stage2.depth <= 6 and len(a.stage2.feature) > 3
    assert len(a.context) == 24
    # The first stage is the given model, unchanged.
    first = Forest.load(STAGE1)
    assert np.array_equal(a.stage1.threshold, first.threshold)
    assert np.array_equal(a.classes, first.classes)
    assert _same(a, _run(tmp, "b"))
    args = [*TINY[:-1], "8", "--work", str(tmp / "c"), "--out", str(tmp / "c.npz")]
    assert train_parts.main(args) == 0 and not _same(a, load_model(tmp / "c.npz"))


def test_chunk_holds_stage_two_features(reference):
    tmp, a = reference
    d = np.load(tmp / "a" / "ctx_chunk_0000.npz")
    f, c = a.stage1.bank.n_features, len(a.stage1.classes)
    x, y = d["x"], d["y"]
    assert x.shape == (len(y), f + c + 24) and len(y) > 100 and x.dtype == np.float32
    assert np.allclose(x[:, f : f + c].sum(1), 1.0, atol=1e-3)  # own probabilities
    assert x[:, f + c :].min() >= 0 and x[:, f + c :].max() <= 1  # probabilities read around
    assert np.all(d["g"] == 21000) and len(np.unique(y)) >= 5


def test_resume_after_interruption_gives_the_same_model(reference, grow_dies_on_second_tree):
    tmp, a = reference
    with pytest.raises(KeyboardInterrupt):  # the run dies while growing its second tree
        _run(tmp, "r")
    assert len(list((tmp / "r").glob("ctx_tree_*.joblib"))) == 1
    assert len(list((tmp / "r").glob("ctx_chunk_*.npz"))) == 2
    grow_dies_on_second_tree()  # the real grow_tree again
    assert _same(a, _run(tmp, "r", "--resume"))
    # A previous run needs --resume; --resume with other settings is refused.
    assert train_parts.main([*TINY, "--work", str(tmp / "r"), "--out", str(tmp / "x.npz")]) == 2
    other = [*TINY, "--work", str(tmp / "r"), "--out", str(tmp / "x.npz"), "--resume"]
    assert train_parts.main([*other, "--context", "12"]) == 2


def test_bad_second_stage_arguments_exit_2(tmp_path, capsys):
    args = [*TINY, "--work", str(tmp_path / "w"), "--out", str(tmp_path / "m.npz")]
    args[args.index(str(STAGE1))] = str(tmp_path / "missing.npz")
    assert train_parts.main(args) == 2
    assert "--stage1" in capsys.readouterr().err
    assert train_parts.main([*TINY, "--context", "0", "--work", str(tmp_path / "v")]) == 2
    assert train_parts.main([*TINY, "--family", "fcn", "--work", str(tmp_path / "u")]) == 2
    assert "--stage1" in capsys.readouterr().err


def test_training_features_are_the_ones_inference_computes(reference):
    """Every cell of one view in a chunk (pixels above the cell count): the second forest on
    the chunk's features gives what the segmenter's second stage gives those cells."""
    from services.perception.learned_context_train import STEP_M, build_context_chunk
    from services.perception.learned_data import labelled_views
    from services.perception.learned_features import grid_view

    _, model = reference
    x, y, _ = build_context_chunk(
        [21001], model.stage1, model.context, frames_per_seed=1, pixels=100_000, seed=7
    )
    lv = next(iter(labelled_views([21001], frames_per_seed=1)))
    seg = LearnedSegmenter(model, step_m=STEP_M)
    g = grid_view(lv.view)
    s, o, sub = sample_grid(g.mask, g.px_per_m, STEP_M)
    rows, cols = np.nonzero(sub)
    assert len(rows) == len(y) > 100
    assert np.array_equal(y, lv.classes[o + rows * s, o + cols * s])
    got = seg._two_stage(g, o + rows * s, o + cols * s, rows, cols, sub.shape, s)
    assert np.array_equal(got, model.stage2.predict_proba(x[:, model.stage2.columns]))
