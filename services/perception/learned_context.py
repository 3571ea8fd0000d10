"""Auto-context for the learned part segmenter (Tu & Bai, PAMI 2010): a second forest whose
features include the first forest's class probabilities read around the pixel.

A forest labels each pixel from its own surroundings' depth and colour; it cannot say "20 cm up
the arm is upper arm, so this is forearm". The second stage can: its candidate features are the
first stage's probability of class c at a metric offset u from the pixel, P_c(x + u), offsets in
metres at the user's distance (scaled like the depth probes of learned_features), the pixel's own
probabilities, and the first stage's position and colour features. Both stages run on the
segmenter's sub-grid; the probability map is that sub-grid, and cells with no user sample (off
the user, off the grid) read class 0 ("none") with probability 1. A probe reads the map's mean
over a box `box_m` wide around its point, not one cell: one cell's probabilities are noisy, and
on held-out worlds of the training seeds a 10 cm box scored about 0.03 mean IoU above single
cells.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .learned_forest import Forest

#: The reach of a context probe from its pixel, metres at the user's distance.
MAX_CONTEXT_M = 0.6


@dataclass(frozen=True)
class ContextBank:
    """The candidate context features: `offsets` (K, 2) float32 metric offsets (du, dv: metres,
    image right / down), `classes` (K,) int32, the probability column each probe reads, and
    `box_m` the side (metres) of the box each probe averages over (0: one cell)."""

    offsets: np.ndarray
    classes: np.ndarray
    box_m: float = 0.10

    def __len__(self) -> int:
        return len(self.classes)

    @classmethod
    def sample(cls, seed: int, n_classes: int, n: int = 192, box_m: float = 0.10) -> ContextBank:
        rng = np.random.default_rng([seed, 67])
        # Less crowded near the pixel than the depth probes: the pixel's own probabilities are
        # features already, and the context worth reading is a limb's length away.
        r = MAX_CONTEXT_M * rng.random(n) ** 1.2
        a = rng.uniform(0, 2 * np.pi, n)
        uv = np.stack([r * np.cos(a), r * np.sin(a)], axis=1).astype(np.float32)
        return cls(uv, rng.integers(0, n_classes, n).astype(np.int32), float(box_m))

    def as_dict(self) -> dict:
        return {
            "ctx_offsets": self.offsets,
            "ctx_classes": self.classes,
            "ctx_box_m": np.float32(self.box_m),
        }


def probability_map(shape: tuple[int, int], rows, cols, prob: np.ndarray) -> np.ndarray:
    """(h, w, C) float32 map of the class probabilities `prob` (N, C) of cells (rows, cols);
    every other cell reads class 0 with probability 1."""
    out = np.zeros((*shape, prob.shape[1]), np.float32)
    out[..., 0] = 1.0
    out[rows, cols] = prob
    return out


def context_features(
    pmap: np.ndarray,
    px_per_m: float,
    rows: np.ndarray,
    cols: np.ndarray,
    bank: ContextBank,
    which: np.ndarray | None = None,
) -> np.ndarray:
    """(N, K) float32 P_c(x + u) of cells (rows, cols) of `pmap` (h, w, C), the map's cells
    `px_per_m` apart per metre at the user's distance; `which` picks probes of the bank (in that
    order), else all. Each probe reads the mean over a box of odd side nearest `bank.box_m`
    (cells) centred on its point; beyond the map is class 0 with probability 1."""
    idx = np.arange(len(bank)) if which is None else np.asarray(which, np.intp)
    h, w, n_cls = pmap.shape
    pad = int(np.ceil(MAX_CONTEXT_M * px_per_m)) + 1
    big = np.zeros((h + 2 * pad, w + 2 * pad, n_cls), np.float32)
    big[..., 0] = 1.0
    big[pad : pad + h, pad : pad + w] = pmap
    k = max(1, 2 * int(round((bank.box_m * px_per_m - 1) / 2)) + 1)
    if k > 1:
        # The padding is "none" already, so replicating it beyond the padding keeps it so.
        big = cv2.blur(big, (k, k), borderType=cv2.BORDER_REPLICATE)
    dc = np.rint(bank.offsets[idx, 0] * px_per_m).astype(np.intp)
    dr = np.rint(bank.offsets[idx, 1] * px_per_m).astype(np.intp)
    wp = w + 2 * pad
    base = ((np.asarray(rows, np.intp) + pad) * wp + np.asarray(cols, np.intp) + pad) * n_cls
    probe = (dr * wp + dc) * n_cls + bank.classes[idx]
    return np.take(big.ravel(), base[:, None] + probe[None, :])


@dataclass
class AutoContext:
    """The two stages: `stage1` a Forest over its bank's features; `stage2` a Forest whose
    columns index the stacked vector [stage 1's bank features (F), the pixel's own stage-1
    probabilities (C), the context bank's probes (K)], in ascending order (as from_sklearn
    keeps them), so the three blocks stacked side by side are the forest's input."""

    stage1: Forest
    stage2: Forest
    context: ContextBank

    @property
    def classes(self) -> np.ndarray:
        return self.stage2.classes

    def split_columns(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Stage 2's columns as (bank features, own probabilities, context probes) indices,
        each into its own block."""
        f = self.stage1.bank.n_features
        c = len(self.stage1.classes)
        cols = np.asarray(self.stage2.columns)
        return cols[cols < f], cols[(cols >= f) & (cols < f + c)] - f, cols[cols >= f + c] - f - c

    def second(
        self,
        x_bank: np.ndarray,
        prob: np.ndarray,
        pmap: np.ndarray,
        px_per_m: float,
        rows: np.ndarray,
        cols: np.ndarray,
    ) -> np.ndarray:
        """(N, C) stage-2 probabilities of cells (rows, cols) of the stage-1 map `pmap`;
        `x_bank` (N, F') the bank features in the order of `split_columns()[0]`, `prob` (N, C)
        the cells' own stage-1 probabilities."""
        _, own, ctx = self.split_columns()
        x = np.hstack(
            [x_bank, prob[:, own], context_features(pmap, px_per_m, rows, cols, self.context, ctx)]
        )
        return self.stage2.predict_proba(x.astype(np.float32, copy=False))

    def save(self, path: str | Path) -> None:
        s2 = self.stage2.arrays("s2_")
        for k in ("s2_depth_pairs", "s2_colour_probes"):  # the same bank as stage 1's
            del s2[k]
        np.savez_compressed(path, **self.stage1.arrays(), **s2, **self.context.as_dict())

    @classmethod
    def from_arrays(cls, z) -> AutoContext:
        s1 = Forest.from_arrays(z)
        shared = {"s2_depth_pairs": z["depth_pairs"], "s2_colour_probes": z["colour_probes"]}
        keys = ("feature", "threshold", "left", "right", "leaf_prob", "roots", "depth")
        s2 = {f"s2_{k}": z[f"s2_{k}"] for k in (*keys, "columns", "classes")}
        return cls(
            s1,
            Forest.from_arrays({**s2, **shared}, "s2_"),
            ContextBank(z["ctx_offsets"], z["ctx_classes"], float(z["ctx_box_m"])),
        )


def load_model(path: str | Path) -> Forest | AutoContext:
    """The forest or two-stage model in the .npz at `path`."""
    with np.load(path) as z:
        if "s2_feature" in z.files:
            return AutoContext.from_arrays(z)
        return Forest.from_arrays(z)
