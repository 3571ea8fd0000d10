"""The part segmenters on real recordings (no labels there): overlay pictures side by side.

    python -m bench.parts_real SESSION [SESSION...] --out DIR [--pictures 3]
                               [--segmenter paper learned learned=FILE]

SESSION: a session folder with a background/ (e.g. `accessibot import xtion ...`). Every frame
runs through the whole pipeline once per segmenter; for `--pictures` frames spread over those
where every segmenter found the user, DIR gets one PNG with the segmenters' overlays side by
side (`debug_images.render_debug_image`: part colours, part boxes). Prints per segmenter the
frames with a user and the share of the user's pixels given to each part.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from schemas.vocab import PARTS  # noqa: E402


def run(session: Path, names: list[str]) -> tuple[list, dict]:
    from services.perception.pipeline import PerceptionPipeline
    from services.perception.segmenters import make_segmenter
    from services.sensor.session_format import SessionReader

    reader = SessionReader(session, labels=False)
    bg = reader.background()
    if not bg:
        raise ValueError(f"{session}: no background/ frames")
    pipes = {}
    for spec in names:
        name, _, model = spec.partition("=")
        seg = make_segmenter(name, **({"model": model} if model else {}))
        pipes[spec] = PerceptionPipeline(
            reader.intrinsics, fps=reader.meta.fps, gravity=reader.gravity, segmenter=seg
        )
        pipes[spec].set_background(bg)
    frames, results = [], {s: [] for s in names}
    for i in range(len(reader)):
        f = reader[i]
        frames.append(f)
        for s, p in pipes.items():
            results[s].append(
                p.process(f.color_bgr, f.depth_mm, frame_index=f.index, time_s=f.timestamp_s)
            )
    return frames, results


def main(argv: list[str] | None = None) -> int:
    from services.perception.debug_images import render_debug_image

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("sessions", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--segmenter", nargs="+", default=["paper", "learned"])
    ap.add_argument("--pictures", type=int, default=3)
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for session in args.sessions:
        try:
            frames, results = run(session, args.segmenter)
        except ValueError as exc:
            print(f"bench.parts_real: {exc}", file=sys.stderr)
            return 2
        ok = [
            i
            for i in range(len(frames))
            if all(results[s][i].segmentation is not None for s in args.segmenter)
        ]
        print(
            f"{session.name}: {len(frames)} frames, user segmented in "
            + ", ".join(
                f"{s} {sum(r.segmentation is not None for r in results[s])}" for s in args.segmenter
            )
        )
        for s in args.segmenter:
            counts = np.zeros(len(PARTS) + 1)
            for r in results[s]:
                if r.segmentation is not None:
                    counts += np.bincount(r.segmentation.labels.ravel(), minlength=len(PARTS) + 1)[
                        : len(PARTS) + 1
                    ]
            share = counts[1:] / max(counts.sum(), 1)
            print(
                f"  {s:<10} part share of user pixels: "
                + " ".join(f"{p}={v:.2f}" for p, v in zip(PARTS, share, strict=False))
            )
        if not ok:
            continue
        pick = [ok[int(j)] for j in np.linspace(0, len(ok) - 1, args.pictures)]
        for i in sorted(set(pick)):
            f = frames[i]
            tiles = []
            for s in args.segmenter:
                img = render_debug_image(f.color_bgr, results[s][i], _intr(session))
                name, _, model = s.partition("=")
                cv2.putText(
                    img,
                    Path(model).stem if model else name,  # a model file: which one, by name
                    (6, 20),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.6,
                    (255, 255, 255),
                    2,
                    cv2.LINE_AA,
                )
                tiles.append(img)
            path = args.out / f"parts_{session.name}_{f.index:04d}.png"
            cv2.imwrite(str(path), np.hstack(tiles))
            print(f"  wrote {path}")
    return 0


def _intr(session: Path) -> dict:
    from services.sensor.session_format import read_meta

    return read_meta(session).intrinsics


if __name__ == "__main__":
    sys.exit(main())
