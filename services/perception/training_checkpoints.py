"""The checkpoints of `accessibot train-parts`, both stages: each chunk of training data and each
tree is written whole to the work folder as it is made, so that `--resume` continues an
interrupted run from the last file written (a file is there whole or not at all).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

log = logging.getLogger(__name__)


def save_chunk(path: Path, **arrays: np.ndarray) -> None:
    """Write `arrays` to the .npz `path` through a temporary file and a rename."""
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)


def checkpointed_trees(
    work: Path, prefix: str, n_trees: int, grow: Callable[[int], Any], what: str = "tree"
) -> list[Any]:
    """The `n_trees` trees of a forest, tree t loaded from `work/{prefix}_{t:03d}.joblib` when a
    run before wrote it, else grown by `grow(t)` (a fitted scikit-learn tree) and written there."""
    import joblib

    t0 = time.perf_counter()
    trees = []
    for t in range(n_trees):
        path = work / f"{prefix}_{t:03d}.joblib"
        if path.exists():
            trees.append(joblib.load(path))
            continue
        tree = grow(t)
        tmp = path.with_suffix(".tmp")
        joblib.dump(tree, tmp)
        tmp.replace(path)
        trees.append(tree)
        log.info(
            "%s %d/%d: %d nodes (%.0f s)",
            what,
            t + 1,
            n_trees,
            tree.tree_.node_count,
            time.perf_counter() - t0,
        )
    return trees
