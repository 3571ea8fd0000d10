"""Body-part segmentation benchmark: the segmenters side by side on the same held-out frames.

    python -m bench.parts [--segmenter paper learned learned=FILE] [--seeds 30000:30012]
                          [--frames 6] [--world variety|standard] [--views FILE]

Per segmenter: pooled per-part IoU on the user's pixels against the renderer's part labels
(read here only), and median / p95 ms per frame of the segmentation stage (one core). The
frames pass through the pipeline's own stages first, so every segmenter sees the same views.
`--world variety` draws the widely randomised world the learned models train on (other seeds
than training's 20000-20479 and 21000-21439), `standard` the sessions `accessibot generate` writes.
`--views FILE` keeps the rendered views (a pickle, read when it exists, else written): models
compared in later runs then score the very same frames without rendering them again. The file
belongs to the code that wrote it; write a new one after changing the world or the pipeline.
"""

from __future__ import annotations

import argparse
import pickle
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from schemas.vocab import PARTS  # noqa: E402

TARGETS = {
    "head": 0.85,
    "upper_trunk": 0.85,
    "lower_trunk": 0.85,
    "left_upper_arm": 0.75,
    "right_upper_arm": 0.75,
    "left_lower_arm": 0.75,
    "right_lower_arm": 0.75,
}


def main(argv: list[str] | None = None) -> int:
    from services.perception.learned_data import labelled_views, part_iou, part_labels
    from services.perception.segmenters import make_segmenter
    from services.perception.train_parts import _seeds

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--segmenter",
        nargs="+",
        default=["paper", "learned"],
        help="paper, learned, or learned=FILE (a model file)",
    )
    ap.add_argument("--seeds", type=_seeds, default=_seeds("30000:30012"))
    ap.add_argument("--frames", type=int, default=6, help="frames per seed")
    ap.add_argument("--world", choices=("variety", "standard"), default="variety")
    ap.add_argument("--views", type=Path, help="pickle of the rendered views (read or written)")
    args = ap.parse_args(argv)
    segs = {}
    for spec in args.segmenter:
        name, _, model = spec.partition("=")
        try:
            segs[spec] = make_segmenter(name, **({"model": model} if model else {}))
        except ValueError as exc:
            print(f"bench.parts: {exc}", file=sys.stderr)
            return 2
    inter = {s: dict.fromkeys(PARTS, 0) for s in segs}
    union = {s: dict.fromkeys(PARTS, 0) for s in segs}
    ms = {s: [] for s in segs}
    n = 0
    key = (args.world, tuple(args.seeds), args.frames)
    views = None
    if args.views is not None and args.views.exists():
        try:
            stored = pickle.loads(args.views.read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as exc:
            print(f"bench.parts: --views {args.views}: cannot read ({exc})", file=sys.stderr)
            return 2
        if stored.get("key") != key:
            print(
                f"bench.parts: --views {args.views}: made for {stored.get('key')}", file=sys.stderr
            )
            return 2
        views = stored["views"]
    if views is None:
        views = labelled_views(
            args.seeds, frames_per_seed=args.frames, variety=args.world == "variety"
        )
        if args.views is not None:
            views = list(views)
            args.views.write_bytes(pickle.dumps({"key": key, "views": views}))
    for lv in views:
        truth = part_labels(lv.classes)
        mask = lv.view.user_mask[:: lv.view.scale, :: lv.view.scale]
        n += 1
        for s, seg in segs.items():
            t0 = time.perf_counter()
            lab = seg.segment(lv.view, {}).segmentation.labels
            ms[s].append((time.perf_counter() - t0) * 1e3)
            for p, (i, u) in part_iou(lab[: truth.shape[0], : truth.shape[1]], truth, mask).items():
                inter[s][p] += i
                union[s][p] += u
    print(f"{n} frames of seeds {args.seeds[0]}..{args.seeds[-1]} ({args.world} world)")
    head = f"{'part':<16}" + "".join(f"{_column(s):>20}" for s in segs) + f"{'target':>8}"
    print(head)
    iou = {s: [inter[s][p] / max(union[s][p], 1) for p in PARTS] for s in segs}
    for j, p in enumerate(PARTS):
        row = "".join(f"{iou[s][j]:>20.3f}" for s in segs)
        print(f"{p:<16}{row}{TARGETS[p]:>8.2f}")
    print(f"{'mean of seven':<16}" + "".join(f"{np.mean(iou[s]):>20.3f}" for s in segs))
    med = {s: float(np.median(ms[s])) for s in segs}
    print(f"{'ms median':<16}" + "".join(f"{med[s]:>20.2f}" for s in segs))
    print(f"{'ms p95':<16}" + "".join(f"{np.percentile(ms[s], 95):>20.2f}" for s in segs))
    first = next(iter(segs))
    # Per frame, each segmenter's time over the first's: the frames are the same, so the
    # median of the ratios is less swayed by what else the machine did than a ratio of medians.
    ratio = {s: float(np.median(np.array(ms[s]) / np.array(ms[first]))) for s in segs}
    print(f"{'ms ratio':<16}" + "".join(f"{ratio[s]:>20.2f}" for s in segs))
    return 0


def _column(spec: str) -> str:
    """A segmenter's column title: its name, and its model file's name without the folder."""
    name, _, model = spec.partition("=")
    return (f"{name}={Path(model).stem}" if model else name)[-18:]


if __name__ == "__main__":
    sys.exit(main())
