"""`accessibot train-parts` on a tiny set: reproducible from its seed, and an interrupted run
resumed with --resume gives the same model as an uninterrupted one."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception import train_parts
from services.perception.learned_forest import Forest

pytest.importorskip("sklearn")
pytest.importorskip("services.sensor.world")

TINY = [
    "--train-seeds",
    "20000,20001",
    "--frames-per-seed",
    "2",
    "--chunk-seeds",
    "1",
    "--pixels",
    "300",
    "--trees",
    "3",
    "--max-depth",
    "6",
    "--bootstrap",
    "500",
    "--heldout-seeds",
    "",
    "--seed",
    "7",
]


def _run(tmp, name, *extra):
    out = tmp / f"{name}.npz"
    rc = train_parts.main([*TINY, "--work", str(tmp / name), "--out", str(out), *extra])
    assert rc == 0
    return Forest.load(out)


def _same(a: Forest, b: Forest) -> bool:
    return (
        all(
            np.array_equal(getattr(a, k), getattr(b, k))
            for k in (
                "feature",
                "threshold",
                "left",
                "right",
                "leaf_prob",
                "roots",
                "columns",
                "classes",
            )
        )
        and a.depth == b.depth
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("train")
    return tmp, _run(tmp, "a")


def test_training_is_reproducible_from_its_seed(reference):
    tmp, a = reference
    assert len(a.roots) == 3 and a.depth <= 6 and len(a.feature) > 3
    assert _same(a, _run(tmp, "b"))
    other = train_parts.main(
        [*TINY[:-1], "8", "--work", str(tmp / "c"), "--out", str(tmp / "c.npz")]
    )
    assert other == 0 and not _same(a, Forest.load(tmp / "c.npz"))


def test_resume_after_interruption_gives_the_same_model(reference, grow_dies_on_second_tree):
    tmp, a = reference
    with pytest.raises(KeyboardInterrupt):  # the run dies while growing its second tree
        _run(tmp, "r")
    assert len(list((tmp / "r").glob("tree_*.joblib"))) == 1
    assert len(list((tmp / "r").glob("chunk_*.npz"))) == 2
    grow_dies_on_second_tree()  # the real grow_tree again
    assert _same(a, _run(tmp, "r", "--resume"))


def test_a_previous_run_needs_resume_and_bad_arguments_exit_2(reference, capsys):
    tmp, _ = reference
    assert train_parts.main([*TINY, "--work", str(tmp / "a"), "--out", str(tmp / "x.npz")]) == 2
    assert "--resume" in capsys.readouterr().err
    assert (
        train_parts.main(
            [
                *TINY,
                "--work",
                str(tmp / "a"),
                "--out",
                str(tmp / "x.npz"),
                "--resume",
                "--trees",
                "4",
            ]
        )
        == 2
    )
    assert "other settings" in capsys.readouterr().err
    assert train_parts.main(["--trees", "0", "--work", str(tmp / "z")]) == 2
    with pytest.raises(SystemExit) as e:
        train_parts.main(["--train-seeds", "x:y"])
    assert e.value.code == 2


def test_network_family_without_torch_exits_2(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "torch", None)  # `import torch` now fails
    rc = train_parts.main(
        [
            *TINY,
            "--family",
            "fcn",
            "--epochs",
            "1",
            "--work",
            str(tmp_path / "f"),
            "--out",
            str(tmp_path / "f.onnx"),
        ]
    )
    assert rc == 2 and "accessibot[train]" in capsys.readouterr().err


def test_a_chunk_depends_only_on_its_seeds(reference):
    """A chunk of the training set is the same whichever run renders it, so the chunks of a
    larger seed range can be rendered by several runs at once and gathered in one --work."""
    tmp, _ = reference
    args = [*TINY, "--work", str(tmp / "part"), "--out", str(tmp / "part.npz")]
    args[args.index("20000,20001")] = "20001,20000"  # seed 20000 now in another chunk
    assert train_parts.main(args) == 0
    alone = np.load(tmp / "part" / "chunk_0001.npz")
    within = np.load(tmp / "a" / "chunk_0000.npz")
    assert len(alone["y"]) > 100
    for k in ("x", "y", "g"):
        assert np.array_equal(alone[k], within[k]), k
