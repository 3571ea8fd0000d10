"""A randomised decision forest as flat numpy arrays, evaluated by vectorised traversal.

Training uses scikit-learn; inference needs only numpy: every pixel walks every tree at once,
in lock step (a handful of gathers per level over pixels x trees), so a forest over a few
thousand pixels costs about a millisecond on one core. The file is an .npz of the node arrays
and the feature bank they index.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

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
        n = len(x)
        out = np.zeros((n, len(self.classes)), np.float32)
        if n == 0:
            return out
        w = self._tables()
        n_feat = x.shape[1]
        flat = np.ascontiguousarray(x).ravel()
        # One walker per (tree, pixel): slot j of tree t is pixel j, so the walk needs no
        # bookkeeping of who is still walking (leaves loop to themselves) and no copies per tree.
        node = np.repeat(w.root2, n)
        row = np.tile(np.arange(n, dtype=np.intp) * n_feat, len(self.roots))
        for _ in range(self.depth):
            # Every index is in range by construction; take's "wrap" mode skips the bounds
            # check of its default mode (the walk measured about a fifth faster).
            held = _take(flat, row + _take(w.feature2, node)) <= _take(w.threshold2, node)
            node = _take(w.child2, node + held)
        # Trees summed in order, as float32: the same sums, bit for bit, as one tree at a time.
        leaves = _take(w.leaf_prob, node >> 1, axis=0).reshape(len(self.roots), n, -1)
        for t in range(len(self.roots)):
            out += leaves[t]
        return out / len(self.roots)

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


def _take(a: np.ndarray, idx: np.ndarray, axis: int | None = None) -> np.ndarray:
    return np.take(a, idx, axis=axis, mode="wrap")


@dataclass(frozen=True)
class _Walk:
    """The node arrays laid out for the lock-step walk. A walker holds 2 n for node n, so that
    2 n + 1 (the test "<= threshold" held) and 2 n (it failed) index `child2`, which holds the
    doubled left and right child; a leaf's two entries point back at itself. `feature2` and
    `threshold2` repeat each node's test at both of its slots; a leaf tests column 0 (any
    column: both answers lead back to the leaf). The feature table has the smallest integer
    type that holds the columns (less memory to gather from: the walk waits on memory)."""

    root2: np.ndarray
    feature2: np.ndarray
    threshold2: np.ndarray
    child2: np.ndarray
    leaf_prob: np.ndarray

    @classmethod
    def of(cls, f: Forest) -> _Walk:
        n = len(f.feature)
        node = np.arange(n, dtype=np.intp)
        leaf = f.left < 0
        child2 = np.empty(2 * n, np.intp)
        child2[0::2] = 2 * np.where(leaf, node, f.right)
        child2[1::2] = 2 * np.where(leaf, node, f.left)
        return cls(
            2 * np.asarray(f.roots, np.intp),
            np.repeat(np.where(leaf, 0, f.feature).astype(np.min_scalar_type(-len(f.columns))), 2),
            np.repeat(np.asarray(f.threshold, np.float32), 2),
            child2,
            np.asarray(f.leaf_prob, np.float32),
        )
