"""The second stage of `accessibot train-parts --stage1 MODEL`: auto-context training.

The second forest must learn from the first's probabilities on worlds the first never saw (on
its own training worlds they are over-confident), so its training seeds are new ones. Each view
goes through the pipeline's stages and the first forest exactly as at inference (the sub-grid of
`learned_segmenter.sample_grid`, its probability map); a seeded sample of the sub-grid's cells
(P ~ class frequency^-1/2) gives the stacked features of `learned_context.AutoContext` and the
truth classes. Chunks of seeds and trees are checkpointed like the first stage's.
"""

from __future__ import annotations

import hashlib
import logging
import time
from pathlib import Path

import numpy as np

from .learned_context import AutoContext, ContextBank, context_features, probability_map
from .learned_data import labelled_views, sample_pixels
from .learned_features import features, grid_view
from .learned_forest import Forest
from .learned_segmenter import sample_grid
from .training_checkpoints import checkpointed_trees, save_chunk

log = logging.getLogger(__name__)

#: The sub-grid spacing (metres on the body) the stage-2 training set is drawn on: the
#: segmenter's default `step_m`.
STEP_M = 0.02
#: The share of the candidate features each split of a stage-2 tree draws. Higher than the
#: first stage's sqrt: among 216 candidates a sqrt draw rarely holds the pixel's own
#: probabilities, and trees built mostly on context alone scored below the first stage.
MAX_FEATURES = 0.3


def candidate_columns(stage1: Forest, n_context: int) -> np.ndarray:
    """The stacked features the second stage may split on: the first stage's position and
    colour features (not its depth and colour probes: with them the second stage relearns the
    first and scored lower), the pixel's own probabilities and the context probes."""
    f = stage1.bank.n_features
    n_probe = len(stage1.bank.depth_pairs) + len(stage1.bank.colour_probes)
    return np.arange(n_probe, f + len(stage1.classes) + n_context)


def build_context_chunk(
    seeds: list[int],
    stage1: Forest,
    bank: ContextBank,
    *,
    frames_per_seed: int,
    pixels: int,
    seed: int,
    variety: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X (N, F + C + K) float32 stacked stage-2 features, y (N,) uint8 CLASSES index, group
    (N,) world seed) of `seeds`."""

    n_feat = stage1.bank.n_features + len(stage1.classes) + len(bank)
    xs, ys, gs = [], [], []
    for lv in labelled_views(seeds, frames_per_seed=frames_per_seed, variety=variety):
        g = grid_view(lv.view)
        s, o, sub = sample_grid(g.mask, g.px_per_m, STEP_M)
        rows, cols = np.nonzero(sub)
        if not len(rows):
            continue
        x1 = features(g, stage1.bank, o + rows * s, o + cols * s)
        p = stage1.predict_proba(x1[:, stage1.columns])
        pmap = probability_map(sub.shape, rows, cols, p)
        truth = np.zeros(sub.shape, np.uint8)
        truth[rows, cols] = lv.classes[o + rows * s, o + cols * s]
        rng = np.random.default_rng([seed, 71, lv.seed, lv.frame])
        pr, pc = sample_pixels(truth, sub, pixels, rng)
        pick = np.flatnonzero(np.isin(rows * sub.shape[1] + cols, pr * sub.shape[1] + pc))
        ctx = context_features(pmap, g.px_per_m / s, rows[pick], cols[pick], bank)
        xs.append(np.hstack([x1[pick], p[pick], ctx]))
        ys.append(truth[rows[pick], cols[pick]])
        gs.append(np.full(len(pick), lv.seed, np.int32))
    if not xs:
        return np.zeros((0, n_feat), np.float32), np.zeros(0, np.uint8), np.zeros(0, np.int32)
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(gs)


def file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


def train_stage2(args, work: Path, grow_tree, ensemble) -> AutoContext:
    """Stage 2 on args.train_seeds over the stage-1 model args.stage1, checkpointed in `work`
    (ctx_chunk_*.npz, ctx_tree_*.joblib); `grow_tree` (train_parts' with its tree options
    bound) and `ensemble` are train_parts'."""
    stage1 = Forest.load(args.stage1)
    bank = ContextBank.sample(args.seed, len(stage1.classes), args.context)
    seeds = args.train_seeds
    chunks = [seeds[i : i + args.chunk_seeds] for i in range(0, len(seeds), args.chunk_seeds)]
    t0 = time.perf_counter()
    for ci, chunk in enumerate(chunks):
        path = work / f"ctx_chunk_{ci:04d}.npz"
        if path.exists():
            continue
        x, y, g = build_context_chunk(
            chunk,
            stage1,
            bank,
            frames_per_seed=args.frames_per_seed,
            pixels=args.pixels,
            seed=args.seed,
        )
        save_chunk(path, x=x, y=y, g=g)
        log.info(
            "chunk %d/%d: %d cells (%.0f s)", ci + 1, len(chunks), len(y), time.perf_counter() - t0
        )
    data = [np.load(work / f"ctx_chunk_{ci:04d}.npz") for ci in range(len(chunks))]
    cand = candidate_columns(stage1, len(bank))
    x = np.concatenate([d["x"][:, cand] for d in data])
    y = np.concatenate([d["y"] for d in data])
    trees = checkpointed_trees(
        work,
        "ctx_tree",
        args.trees,
        lambda t: grow_tree(x, y, index=t, max_features=MAX_FEATURES),
        "stage-2 tree",
    )
    stage2 = Forest.from_sklearn(ensemble(trees, np.asarray(stage1.classes)), cand, stage1.bank)
    return AutoContext(stage1, stage2, bank)
