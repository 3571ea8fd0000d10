"""Skin detection benchmark: the fixed Chai-Ngan rule and the face-adapted rule.

    python -m bench.skin [--sessions 12] [--seed 5000] [--frames 4]

1. UCI Skin Segmentation (../shared/data/skin/uci, skipped when absent): TPR, FPR, F1 of the fixed
   rule (published: TPR ~99.6 %, FPR ~1.4 %). The adaptive rule needs a face, which single
   pixels do not have, so UCI measures the fixed rule only.
2. Synthetic sweep (skin tones very light to very dark, skin-like clothes, exposure and white
   balance drift): renderer labels give skin = face, neck, forearms, hands; non-skin = trunk,
   legs, hair, room; upper arms (sleeve + bare skin) are not scored. Scored inside the user's mask
   (what the pipeline uses) and over the whole frame; the adaptive rule is seeded as in the
   pipeline (fixed-rule pixels inside the head prior of the head-and-shoulders fit).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from schemas.vocab import TRUTH_LABELS  # noqa: E402
from services.perception.skin import (  # noqa: E402
    face_luma_floor,
    fit_skin_gaussian,
    gaussian_skin_mask,
    scores,
    skin_mask,
)

SKIN = [
    TRUTH_LABELS.index(n)
    for n in ("head", "neck", "left_hand", "right_hand", "left_lower_arm", "right_lower_arm")
]
IGNORE = [TRUTH_LABELS.index(n) for n in ("left_upper_arm", "right_upper_arm")]


def uci(path: Path) -> None:
    if not path.is_file():
        print(f"UCI: {path} not present, skipped")
        return
    d = np.loadtxt(path, dtype=np.uint8)
    t0 = time.perf_counter()
    m = skin_mask(d[:, :3])
    dt = (time.perf_counter() - t0) * 1e3
    s = scores(m, d[:, 3] == 1)
    print(
        f"UCI ({len(d)} pixels): fixed rule TPR {s['tpr']:.4f} FPR {s['fpr']:.4f} "
        f"precision {s['precision']:.4f} F1 {s['f1']:.4f}  ({dt:.1f} ms)  "
        f"published TPR ~0.996 FPR ~0.014"
    )


def synthetic(sessions: int, seed: int, frames: int) -> None:
    from services.perception.pipeline import PerceptionPipeline
    from services.perception.segmentation import head_prior
    from services.perception.train_regions import _AnyRegion
    from services.sensor.world import SyntheticWorld

    acc = {k: {"pred": [], "truth": []} for k in ("fixed_user", "adaptive_user", "fixed_frame")}
    per_tone = []
    for s in range(seed, seed + sessions):
        w = SyntheticWorld(seed=s, fps=30.0, seconds=20.0)
        pipe = PerceptionPipeline(
            w.intrinsics, fps=30.0, gravity=w.gravity, region_model=_AnyRegion(), bg_update_rows=0
        )
        pipe.set_background(w.background_frames(6))
        tone = float(np.mean(w.script.body.skin))
        tone_stats = []
        for i in np.linspace(0, len(w) - 1, frames).astype(int):
            fr = w.render(int(i))
            res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=int(i), time_s=fr.time_s)
            truth = np.isin(fr.labels, SKIN)
            scored = ~np.isin(fr.labels, IGNORE)
            fixed = skin_mask(fr.color_bgr)
            acc["fixed_frame"]["pred"].append(fixed[scored])
            acc["fixed_frame"]["truth"].append(truth[scored])
            if res.user_mask is None:
                continue
            u = res.persons[0]
            x0, y0, x1, y1 = u.bbox
            crop = np.ascontiguousarray(fr.color_bgr[y0:y1, x0:x1])
            um = res.user_mask[y0:y1, x0:x1]
            sc = scored[y0:y1, x0:x1] & um
            tr = truth[y0:y1, x0:x1]
            fx = fixed[y0:y1, x0:x1] & um
            seed_m = head_prior(u.head, u.bbox, um.shape) & fx
            fit = fit_skin_gaussian(crop, seed_m, min_pixels=40)
            if fit is not None:
                floor = max(20, face_luma_floor(crop, seed_m))
                ad = gaussian_skin_mask(crop, *fit, min_luma=floor) & um
            else:
                ad = fx
            for k, m in (("fixed_user", fx), ("adaptive_user", ad)):
                acc[k]["pred"].append(m[sc])
                acc[k]["truth"].append(tr[sc])
            tone_stats.append((scores(fx[sc], tr[sc])["f1"], scores(ad[sc], tr[sc])["f1"]))
        if tone_stats:
            per_tone.append((tone, *np.mean(tone_stats, axis=0), str(w.script.body.shirt)))
    print(
        f"\nsynthetic sweep: {sessions} sessions (seeds {seed}-{seed + sessions - 1}), "
        f"{frames} frames each"
    )
    for k, v in acc.items():
        if v["pred"]:
            s = scores(np.concatenate(v["pred"]), np.concatenate(v["truth"]))
            print(
                f"  {k:14s} TPR {s['tpr']:.4f} FPR {s['fpr']:.4f} precision "
                f"{s['precision']:.4f} F1 {s['f1']:.4f}"
            )
    print("  per session (skin albedo mean, 0 dark .. 1 light): F1 fixed / adaptive (user mask)")
    for tone, ff, fa, _ in sorted(per_tone):
        print(f"    tone {tone:.2f}: {ff:.3f} / {fa:.3f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sessions", type=int, default=12)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument(
        "--uci",
        type=Path,
        default=ROOT / ".." / "shared" / "data" / "skin" / "uci" / "Skin_NonSkin.txt",
    )
    args = ap.parse_args(argv)
    uci(args.uci.resolve())
    synthetic(args.sessions, args.seed, args.frames)
    return 0


if __name__ == "__main__":
    sys.exit(main())
