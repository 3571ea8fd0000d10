"""A randomised decision forest as flat numpy arrays, evaluated by vectorised traversal.

Training uses scikit-learn; inference needs only numpy: every pixel walks all trees in lock
step (one gather per level), so a forest over a few thousand pixels costs a few milliseconds on
one core. The file is an .npz of the node arrays and the feature bank they index.
"""

from __future__ import annotations

from dataclasses import dataclass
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
        rows = np.arange(n)
        for root in self.roots:
            node = np.full(n, root, np.int32)
            live = rows
            for _ in range(self.depth):
                nd = node[live]
                go_left = x[live, self.feature[nd]] <= self.threshold[nd]
                nxt = np.where(go_left, self.left[nd], self.right[nd])
                keep = nxt >= 0
                node[live[keep]] = nxt[keep]
                live = live[keep]
                if not len(live):
                    break
            out += self.leaf_prob[node]
        return out / len(self.roots)

    def save(self, path: str | Path) -> None:
        np.savez_compressed(
            path,
            feature=self.feature,
            threshold=self.threshold,
            left=self.left,
            right=self.right,
            leaf_prob=self.leaf_prob,
            roots=self.roots,
            depth=np.int32(self.depth),
            columns=self.columns,
            classes=self.classes,
            **self.bank.as_dict(),
        )

    @classmethod
    def load(cls, path: str | Path) -> Forest:
        with np.load(path) as z:
            bank = FeatureBank(z["depth_pairs"], z["colour_probes"])
            return cls(
                z["feature"],
                z["threshold"],
                z["left"],
                z["right"],
                z["leaf_prob"],
                z["roots"],
                int(z["depth"]),
                z["columns"],
                z["classes"],
                bank,
            )
