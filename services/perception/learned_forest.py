"""A randomised decision forest as flat numpy arrays, evaluated by vectorised traversal.

Training uses scikit-learn; inference needs only numpy: every pixel walks every tree at once,
in lock step (forest_walk: compiled by numba where it is installed, numpy's gathers level by
level where not), so a forest over a few thousand pixels costs well under a millisecond on one
core. The file is an .npz of the node arrays and the feature bank they index.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .forest_walk import walk
from .learned_features import FeatureBank


@dataclass
class Forest:
    """Trees laid end to end: node n tests `X[:, feature[n]] <= threshold[n]` and goes to
    `left[n]` or `right[n]`; leaves have left == -1 and `leaf_prob[n]` (C,) class probabilities.
    `columns` maps the forest's feature index to the bank's; `roots` the first node of each tree;
    `classes` the truth label of each probability column."""

    feature: np.ndarray
    threshold: np.ndarray
    left: np.ndarray
    right: np.ndarray
    leaf_prob: np.ndarray
    roots: np.ndarray
    depth: int
    columns: np.ndarray
    classes: np.ndarray
    bank: FeatureBank
    _walk: _Walk | None = field(default=None, init=False, repr=False, compare=False)

    @classmethod
    def from_sklearn(cls, model, columns: np.ndarray, bank: FeatureBank) -> Forest:
        """From a fitted sklearn forest over `bank` features `columns`; only the features the
        trees test are kept (and renumbered)."""
        feats, thr, lt, rt, prob, roots = [], [], [], [], [], []
        used = sorted({int(f) for est in model.estimators_ for f in est.tree_.feature if f >= 0})
        remap = {f: i for i, f in enumerate(used)}
        n0, depth = 0, 0
        for est in model.estimators_:
            t = est.tree_
            leaf = t.children_left < 0
            roots.append(n0)
            feats.append(np.array([remap.get(int(f), 0) for f in t.feature], np.int32))
            thr.append(t.threshold.astype(np.float32))
            lt.append(np.where(leaf, -1, t.children_left + n0).astype(np.int32))
            rt.append(np.where(leaf, -1, t.children_right + n0).astype(np.int32))
            # A tree that saw fewer classes than the forest puts its columns in the forest's.
            v = np.zeros((t.node_count, len(model.classes_)))
            cols = np.searchsorted(model.classes_, est.classes_)
            v[:, cols] = t.value[:, 0, :]
            prob.append((v / np.maximum(v.sum(1, keepdims=True), 1e-12)).astype(np.float16))
            n0 += t.node_count
            depth = max(depth, int(t.max_depth))
        return cls(
            np.concatenate(feats),
            np.concatenate(thr),
            np.concatenate(lt),
            np.concatenate(rt),
            np.concatenate(prob),
            np.array(roots, np.int32),
            depth,
            np.asarray(columns)[used].astype(np.int32),
            np.asarray(model.classes_, np.int32),
            bank,
        )

    def predict_proba(self, x: np.ndarray) -> np.ndarray:
        """(N, C) float32 mean leaf probabilities of rows x (N, len(columns))."""
        if len(x) == 0:
            return np.zeros((0, len(self.classes)), np.float32)
        w = self._tables()
        return walk(w.nodes, w.thresholds, w.roots, w.leaf_prob, x, self.depth) / len(w.roots)

    def _tables(self) -> _Walk:
        if self._walk is None:
            self._walk = _Walk.of(self)
        return self._walk

    def arrays(self, prefix: str = "") -> dict[str, np.ndarray]:
        """The forest as named arrays (keys prefixed by `prefix`), the bank's included."""
        named = {
            "feature": self.feature,
            "threshold": self.threshold,
            "left": self.left,
            "right": self.right,
            "leaf_prob": self.leaf_prob,
            "roots": self.roots,
            "depth": np.int32(self.depth),
            "columns": self.columns,
            "classes": self.classes,
            **self.bank.as_dict(),
        }
        return {prefix + k: v for k, v in named.items()}

    @classmethod
    def from_arrays(cls, z, prefix: str = "") -> Forest:
        """The forest whose arrays (as `arrays(prefix)` names them) are in the mapping `z`."""
        bank = FeatureBank(z[prefix + "depth_pairs"], z[prefix + "colour_probes"])
        return cls(
            *(
                z[prefix + k]
                for k in ("feature", "threshold", "left", "right", "leaf_prob", "roots")
            ),
            int(z[prefix + "depth"]),
            z[prefix + "columns"],
            z[prefix + "classes"],
            bank,
        )

    def save(self, path: str | Path) -> None:
        np.savez_compressed(path, **self.arrays())

    @classmethod
    def load(cls, path: str | Path) -> Forest:
        with np.load(path) as z:
            return cls.from_arrays(z)


@dataclass(frozen=True)
class _Walk:
    """The node arrays laid out for the lock-step walk: row n of `nodes` (int32) is node n's
    tested column, its threshold's float32 bits, and the child for "<= threshold" held and
    failed; a leaf tests column 0 (any column) and is both its own children. The rows are in
    level order within each tree (`level_order`), which keeps the nodes a level's walkers reach
    closer together than depth-first order does (the walk measured faster on the small trees,
    no slower on the large); `roots` and `leaf_prob` follow that order, and `thresholds` is
    the float32 threshold column on its own (the compiled walk's comparison)."""

    roots: np.ndarray
    nodes: np.ndarray
    thresholds: np.ndarray
    leaf_prob: np.ndarray

    @classmethod
    def of(cls, f: Forest) -> _Walk:
        n = len(f.feature)
        node = np.arange(n, dtype=np.int32)
        leaf = f.left < 0
        order = level_order(f.left, f.right, f.roots)
        at = np.empty(n, np.int32)
        at[order] = node
        nodes = np.empty((n, 4), np.int32)
        nodes[:, 0] = np.where(leaf, 0, f.feature)
        nodes[:, 1] = np.asarray(f.threshold, np.float32).view(np.int32)
        nodes[:, 2] = at[np.where(leaf, node, f.left)]
        nodes[:, 3] = at[np.where(leaf, node, f.right)]
        nodes = np.ascontiguousarray(nodes[order])
        return cls(
            at[np.asarray(f.roots)],
            nodes,
            np.ascontiguousarray(nodes[:, 1]).view(np.float32),
            np.asarray(f.leaf_prob, np.float32)[order],
        )


def level_order(left: np.ndarray, right: np.ndarray, roots: np.ndarray) -> np.ndarray:
    """Node indices tree by tree, each tree's level by level, left to right within a level;
    leaves have left == right == -1."""
    depth = np.full(len(left), -1, np.int64)
    frontier = np.asarray(roots, np.int64)
    level = 0
    while len(frontier):
        depth[frontier] = level
        inner = frontier[left[frontier] >= 0]
        frontier = np.concatenate([left[inner], right[inner]]).astype(np.int64)
        level += 1
    tree = np.searchsorted(np.asarray(roots), np.arange(len(left)), side="right") - 1
    # Within a level of a tree, ascending depth-first index is left to right.
    return np.lexsort((np.arange(len(left)), depth, tree))
