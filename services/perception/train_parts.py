"""`accessibot train-parts`: learn the body-part segmentation from the synthetic world.

1. The training set: frames of the widely randomised world (`SyntheticWorld(variety=True)`) on
   training seeds, each through the pipeline's stages up to the segmentation; from every view a
   seeded sample of user pixels (rarer classes drawn more often: probability ~ frequency^-1/2),
   their features (learned_features) and truth classes. Written in chunks of seeds.
2. The forest: trees grown one at a time, each on its own seeded bootstrap of the set.
3. Held-out: per-part IoU of the forest on whole fresh seeds (never trained on).

With `--stage1 MODEL` the run grows instead the second stage of a two-stage (auto-context)
model over that first forest, on its own training seeds (learned_context_train).

Every step is checkpointed under --work; `--resume` skips the chunks and trees already there,
and the result is the same as an uninterrupted run from the same --seed.
"""

from __future__ import annotations

import argparse
import functools
import json
import logging
import sys
import time
from pathlib import Path

import numpy as np

from schemas.vocab import PARTS

from .learned_data import labelled_views, part_iou, part_labels, sample_pixels
from .learned_features import FeatureBank, features, grid_view
from .training_checkpoints import checkpointed_trees, save_chunk

log = logging.getLogger(__name__)


def _seeds(text: str) -> list[int]:
    """ "A:B" (B exclusive) or "a,b,c"."""
    try:
        if ":" in text:
            a, b = text.split(":")
            return list(range(int(a), int(b)))
        return [int(s) for s in text.split(",") if s]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected A:B or a,b,c") from None


def build_chunk(
    seeds: list[int],
    bank: FeatureBank,
    *,
    frames_per_seed: int,
    pixels: int,
    seed: int,
    variety: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X (N, F) float32, y (N,) uint8 CLASSES index, group (N,) world seed) of `seeds`."""
    xs, ys, gs = [], [], []
    for lv in labelled_views(seeds, frames_per_seed=frames_per_seed, variety=variety):
        g = grid_view(lv.view)
        rng = np.random.default_rng([seed, lv.seed, lv.frame])
        r, c = sample_pixels(lv.classes, g.mask, pixels, rng)
        xs.append(features(g, bank, r, c))
        ys.append(lv.classes[r, c])
        gs.append(np.full(len(r), lv.seed, np.int32))
    if not xs:
        return (
            np.zeros((0, bank.n_features), np.float32),
            np.zeros(0, np.uint8),
            np.zeros(0, np.int32),
        )
    return np.concatenate(xs), np.concatenate(ys), np.concatenate(gs)


class _Ensemble:
    """The two attributes Forest.from_sklearn reads, over trees grown one by one."""

    def __init__(self, trees: list, classes: np.ndarray) -> None:
        self.estimators_ = trees
        self.classes_ = classes


def tree_options(args) -> dict:
    """grow_tree's options from train-parts' arguments (both stages grow their trees alike)."""
    return {
        "seed": args.seed,
        "max_depth": args.max_depth,
        "min_leaf": args.min_leaf,
        "bootstrap": args.bootstrap,
    }


def grow_tree(
    x: np.ndarray,
    y: np.ndarray,
    *,
    seed: int,
    index: int,
    max_depth: int,
    min_leaf: int,
    bootstrap: int,
    max_features: float | str = "sqrt",
):
    from sklearn.tree import DecisionTreeClassifier

    rng = np.random.default_rng([seed, 53, index])
    pick = rng.integers(0, len(y), min(bootstrap, len(y)))
    tree = DecisionTreeClassifier(
        max_depth=max_depth,
        min_samples_leaf=min_leaf,
        max_features=max_features,
        random_state=int(seed) * 1000 + index,
    )
    return tree.fit(x[pick], y[pick])


def evaluate(segmenter, seeds: list[int], *, frames_per_seed: int, variety: bool = True) -> dict:
    """Pooled per-part IoU of `segmenter` (a PartSegmenter with `.labels(view)` or
    `.segment`) on the user's pixels of held-out seeds, and its median ms per frame."""
    inter = {p: 0 for p in PARTS}
    union = {p: 0 for p in PARTS}
    ms, n = [], 0
    for lv in labelled_views(seeds, frames_per_seed=frames_per_seed, variety=variety):
        t0 = time.perf_counter()
        seg = segmenter.segment(lv.view, {}).segmentation
        ms.append((time.perf_counter() - t0) * 1e3)
        pred = seg.labels[: lv.classes.shape[0], : lv.classes.shape[1]]
        mask = lv.view.user_mask[:: lv.view.scale, :: lv.view.scale]
        for p, (i, u) in part_iou(pred, part_labels(lv.classes), mask).items():
            inter[p] += i
            union[p] += u
        n += 1
    iou = {p: round(inter[p] / union[p], 3) if union[p] else None for p in PARTS}
    return {"frames": n, "iou": iou, "ms_median": round(float(np.median(ms)), 2) if ms else None}


def train_fcn_family(args, work: Path) -> dict:
    """The FCN family (fcn_train): the same seeds and frames, whole views instead of pixels."""
    from .fcn_train import build_chunk as fcn_chunk
    from .fcn_train import export_onnx, train_fcn
    from .learned_fcn import FcnSegmenter

    seeds = args.train_seeds
    chunks = [seeds[i : i + args.chunk_seeds] for i in range(0, len(seeds), args.chunk_seeds)]
    for ci, chunk in enumerate(chunks):
        path = work / f"fcn_chunk_{ci:04d}.npz"
        if not path.exists():
            x, y = fcn_chunk(chunk, frames_per_seed=args.frames_per_seed)
            tmp = path.with_suffix(".tmp.npz")
            np.savez(tmp, x=x, y=y)
            tmp.replace(path)
            log.info("fcn chunk %d/%d: %d views", ci + 1, len(chunks), len(y))
    data = [np.load(work / f"fcn_chunk_{ci:04d}.npz") for ci in range(len(chunks))]
    x = np.concatenate([d["x"] for d in data])
    y = np.concatenate([d["y"] for d in data])
    net = train_fcn(x, y, work, seed=args.seed, epochs=args.epochs)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    export_onnx(net, out)
    report = {"model": out.name, "family": "fcn", "bytes": out.stat().st_size, "views": int(len(y))}
    if args.heldout_seeds:
        report["heldout"] = evaluate(
            FcnSegmenter(out), args.heldout_seeds, frames_per_seed=args.heldout_frames
        )
    return report


def train(args) -> dict:
    from .learned_forest import Forest
    from .learned_segmenter import LearnedSegmenter

    work = Path(args.work)
    work.mkdir(parents=True, exist_ok=True)
    cfg = {
        k: getattr(args, k)
        for k in (
            "seed",
            "train_seeds",
            "frames_per_seed",
            "pixels",
            "trees",
            "max_depth",
            "min_leaf",
            "bootstrap",
            "chunk_seeds",
            "family",
            "epochs",
        )
    }
    if args.stage1:
        from .learned_context_train import file_digest

        cfg["context"] = args.context
        try:
            cfg["stage1"] = file_digest(Path(args.stage1))
        except OSError as exc:
            raise ValueError(f"--stage1 {args.stage1}: cannot read ({exc})") from None
    cfg_path = work / "config.json"
    if args.resume and cfg_path.exists():
        old = json.loads(cfg_path.read_text())
        if old != cfg:
            raise ValueError(f"--resume: {cfg_path} was made with other settings ({old})")
    elif any(
        p for pat in ("*chunk_*.npz", "*tree_*.joblib", "fcn_epoch_*.pt") for p in work.glob(pat)
    ):
        if not args.resume:
            raise ValueError(f"--work {work}: has a previous run; pass --resume or another dir")
    cfg_path.write_text(json.dumps(cfg))
    if args.family == "fcn":
        return train_fcn_family(args, work)
    if args.stage1:
        return train_two_stage(args, work, cfg)
    bank = FeatureBank.sample(args.seed)
    seeds = args.train_seeds
    chunks = [seeds[i : i + args.chunk_seeds] for i in range(0, len(seeds), args.chunk_seeds)]
    t0 = time.perf_counter()
    for ci, chunk in enumerate(chunks):
        path = work / f"chunk_{ci:04d}.npz"
        if path.exists():
            continue
        x, y, g = build_chunk(
            chunk, bank, frames_per_seed=args.frames_per_seed, pixels=args.pixels, seed=args.seed
        )
        save_chunk(path, x=x, y=y, g=g)
        log.info(
            "chunk %d/%d: %d pixels (%.0f s)", ci + 1, len(chunks), len(y), time.perf_counter() - t0
        )
    data = [np.load(work / f"chunk_{ci:04d}.npz") for ci in range(len(chunks))]
    x = np.concatenate([d["x"] for d in data])
    y = np.concatenate([d["y"] for d in data])
    grow = functools.partial(grow_tree, **tree_options(args))
    trees = checkpointed_trees(work, "tree", args.trees, lambda t: grow(x, y, index=t))
    forest = Forest.from_sklearn(_Ensemble(trees, np.unique(y)), np.arange(bank.n_features), bank)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    forest.save(out)
    report = {
        "model": str(out.name),
        "family": "forest",
        "bytes": out.stat().st_size,
        "pixels": int(len(y)),
        "config": cfg,
    }
    if args.heldout_seeds:
        report["heldout"] = evaluate(
            LearnedSegmenter(forest), args.heldout_seeds, frames_per_seed=args.heldout_frames
        )
    return report


def train_two_stage(args, work: Path, cfg: dict) -> dict:
    from .learned_context_train import train_stage2
    from .learned_segmenter import LearnedSegmenter

    model = train_stage2(args, work, functools.partial(grow_tree, **tree_options(args)), _Ensemble)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.save(out)
    report = {
        "model": str(out.name),
        "family": "forest, two-stage",
        "bytes": out.stat().st_size,
        "config": cfg,
    }
    if args.heldout_seeds:
        report["heldout"] = evaluate(
            LearnedSegmenter(model), args.heldout_seeds, frames_per_seed=args.heldout_frames
        )
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="accessibot train-parts", description=__doc__.split("\n")[0])
    ap.add_argument(
        "--out",
        help="model file (default: the package's models/parts-forest-v4-stage1.npz, "
        "parts-forest-v4.npz with --stage1, or parts-fcn-v1.onnx)",
    )
    ap.add_argument(
        "--work", default="train-parts-work", help="checkpoint folder (training set chunks, trees)"
    )
    ap.add_argument("--resume", action="store_true", help="continue the run in --work")
    ap.add_argument("--seed", type=int, default=0, help="feature bank, pixel samples, trees")
    ap.add_argument("--train-seeds", type=_seeds, default=_seeds("20000:20240"))
    ap.add_argument("--heldout-seeds", type=_seeds, default=_seeds("30000:30012"))
    ap.add_argument("--frames-per-seed", type=int, default=8)
    ap.add_argument("--heldout-frames", type=int, default=6)
    ap.add_argument("--pixels", type=int, default=600, help="pixels sampled per frame")
    ap.add_argument("--chunk-seeds", type=int, default=20)
    ap.add_argument("--family", choices=("forest", "fcn"), default="forest")
    ap.add_argument("--epochs", type=int, default=12, help="fcn: passes over the views")
    ap.add_argument("--trees", type=int, default=4)
    ap.add_argument("--max-depth", type=int, default=18)
    ap.add_argument("--min-leaf", type=int, default=10)
    ap.add_argument("--bootstrap", type=int, default=400_000, help="pixels per tree")
    ap.add_argument(
        "--stage1",
        help="grow the second stage of a two-stage (auto-context) model over this forest "
        "(.npz; of a two-stage model, its first stage), on --train-seeds it never saw",
    )
    ap.add_argument("--context", type=int, default=192, help="stage 2: context probes")
    ap.add_argument("--report", help="write the report JSON here too")
    args = ap.parse_args(argv)
    for name in (
        "frames_per_seed",
        "pixels",
        "epochs",
        "chunk_seeds",
        "trees",
        "max_depth",
        "min_leaf",
        "bootstrap",
        "context",
    ):
        if getattr(args, name) < 1:
            print(f"train-parts: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2
    if not args.train_seeds:
        print("train-parts: --train-seeds is empty", file=sys.stderr)
        return 2
    if args.stage1 and args.family != "forest":
        print("train-parts: --stage1 needs --family forest", file=sys.stderr)
        return 2
    if args.out is None and args.stage1:
        args.out = str(Path(__file__).parent / "models" / "parts-forest-v4.npz")
    if args.out is None:
        name = "parts-forest-v4-stage1.npz" if args.family == "forest" else "parts-fcn-v1.onnx"
        args.out = str(Path(__file__).parent / "models" / name)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(message)s")
    try:
        report = train(args)
    except ValueError as exc:
        print(f"train-parts: {exc}", file=sys.stderr)
        return 2
    except ImportError as exc:
        print(
            f"train-parts: --family {args.family} needs {exc.name!r} (pip install "
            f"'accessibot[train]')",
            file=sys.stderr,
        )
        return 2
    text = json.dumps(report, indent=1)
    print(text)
    if args.report:
        Path(args.report).write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
