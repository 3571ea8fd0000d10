"""Perception benchmark on synthetic sessions: speed per stage and accuracy against the renderer.

    python -m bench.perception [--sessions 4] [--seed 5000] [--seconds 40] [--every 1]
        [--near-m 1.2 --far-m 1.8]

Prints, per stage, median and p95 ms per 640x480 frame (one process, one core; with --near-m
and --far-m only over the frames whose user stands that far away, as the speed target says),
the paper's figures for reference, the user-mask IoU of our depth MOG against OpenCV's MOG2 on
the same depth frames (both judged against the renderer's person labels, MOG2 timed in the
same run), part-box IoU per part, ellipsoid centre error per part and trunk-angle error on
declared static poses, and static-pose recall / spurious against the script's holds. Truth is
read here only, never in the pipeline. Development seeds are 1000-1999; report final figures
on seeds >= 5000.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from schemas.vocab import PARTS, STAGES, TRUTH_LABELS  # noqa: E402

PAPER_MS = {
    "extraction+segmentation": 53.0,
    "ellipsoids": 29.0,
    "classification": 7.0,
    "total": 89.0,
}
PERSON_LABELS = [
    i for i, n in enumerate(TRUTH_LABELS) if n not in ("background", "other_person", "furniture")
]


def box_iou(a, b) -> float:
    if a is None or b is None:
        return 0.0
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def truth_box(labels: np.ndarray, part: str):
    ys, xs = np.nonzero(labels == TRUTH_LABELS.index(part))
    if xs.size < 20:
        return None
    return (int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1)


def truth_primitives(world, t: float) -> dict:
    """Camera-frame primitives of the user at time t (the renderer's geometric truth)."""
    pb = world._posed(t)[0]
    prims, _ = world._to_cam(pb)
    return {p.name: p for p in prims}


def mask_iou(pred: np.ndarray | None, truth: np.ndarray) -> float:
    if pred is None:
        return 0.0
    u = np.count_nonzero(pred | truth)
    return np.count_nonzero(pred & truth) / u if u else 1.0


def run_session(
    seed: int, seconds: float, every: int, stats: dict, near_far: tuple[float, float]
) -> None:
    from services.perception.pipeline import PerceptionPipeline
    from services.perception.trunk import frontal_normal
    from services.sensor.world import SyntheticWorld
    from services.sensor.world.truth import signed_trunk_angle

    world = SyntheticWorld(seed=seed, fps=30.0, seconds=seconds)
    pipe = PerceptionPipeline(world.intrinsics, fps=30.0, gravity=world.gravity)
    bgs = world.background_frames(10)
    pipe.set_background(bgs)
    mog2 = cv2.createBackgroundSubtractorMOG2(history=200, varThreshold=16, detectShadows=False)
    for b in bgs:
        mog2.apply(b, learningRate=-1)
    poses = []
    open_pose = None
    for i in range(0, len(world), every):
        fr = world.render(i)
        truth = np.isin(fr.labels, PERSON_LABELS)
        t0 = time.perf_counter()
        res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s)
        ms = (time.perf_counter() - t0) * 1e3
        if near_far[0] <= fr.truth.pose.user_distance_m <= near_far[1]:
            stats["total_ms"].append(ms)
            for k, v in res.timings_ms.items():
                stats["stage_ms"].setdefault(k, []).append(v)
        t1 = time.perf_counter()
        fg2 = mog2.apply(fr.depth_mm, learningRate=0.002) > 0
        stats["mog2_ms"].append((time.perf_counter() - t1) * 1e3)
        stats["iou_ours"].append(mask_iou(res.user_mask, truth))
        # MOG2's foreground, restricted to our user's box to be fair to it (it finds no persons).
        stats["iou_mog2_raw"].append(mask_iou(fg2, truth))
        if res.user_mask is not None:
            x0, y0, x1, y1 = res.persons[0].bbox
            m = np.zeros_like(fg2)
            m[y0:y1, x0:x1] = fg2[y0:y1, x0:x1]
            stats["iou_mog2_box"].append(mask_iou(m, truth))
        stats["states"][res.state] = stats["states"].get(res.state, 0) + 1
        if res.state in ("ok", "user_partial") and fr.truth.in_hold:
            for p in PARTS:
                stats["box_iou"].setdefault(p, []).append(
                    box_iou(res.part_boxes.get(p), truth_box(fr.labels, p))
                )
        for ev in res.events:
            if ev.kind == "start":
                open_pose = [ev.start_frame, None, ev.frame_index]
            elif ev.kind == "end" and open_pose is not None:
                open_pose[1] = ev.end_frame
                poses.append(open_pose)
                open_pose = None
        sp = res.static_pose
        if sp is not None:
            prims = truth_primitives(world, fr.time_s)
            for p, e in sp.ellipsoids.items():
                if not e.estimated:
                    stats["centre_err"].setdefault(p, []).append(
                        float(np.linalg.norm(e.center - prims[p].centre))
                    )
            for p in ("upper_trunk", "lower_trunk"):
                e = sp.ellipsoids[p]
                if e.estimated:
                    continue
                est = signed_trunk_angle(frontal_normal(e), e.center, world.gravity)
                tru = getattr(fr.truth.pose, f"{p}_angle_deg")
                stats["trunk_err"].setdefault(p, []).append(est - tru)
    if open_pose is not None:
        open_pose[1] = len(world) - 1
        poses.append(open_pose)
    rows = world.pose_rows()
    matched = set()
    spurious = 0
    for s, e, _ in poses:
        hit = [k for k, r in enumerate(rows) if s <= r["end_frame"] and e >= r["start_frame"]]
        if not hit or all(k in matched for k in hit):
            spurious += 1
        matched.update(hit)
    stats["holds"] += len(rows)
    stats["found"] += len(matched)
    stats["spurious"] += spurious
    stats["detected"] += len(poses)
    for s, e, _d in poses:
        hit = [r for r in rows if s <= r["end_frame"] and e >= r["start_frame"]]
        if hit:
            stats["start_lag_s"].append((s - hit[0]["start_frame"]) / 30.0)


def _mp(v) -> str:
    v = np.asarray(v, float)
    return f"{np.median(v):7.2f} {np.percentile(v, 95):7.2f}" if v.size else "      -       -"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--sessions", type=int, default=4)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--seconds", type=float, default=40.0)
    ap.add_argument("--every", type=int, default=1, help="process every n-th frame")
    ap.add_argument("--near-m", type=float, default=0.0, help="time only users this far or more")
    ap.add_argument(
        "--far-m", type=float, default=math.inf, help="time only users this far or less"
    )
    args = ap.parse_args(argv)
    if not 0 <= args.near_m < args.far_m:
        print("bench/perception.py: error: need 0 <= --near-m < --far-m", file=sys.stderr)
        return 2
    cv2.setNumThreads(1)
    stats = {
        "total_ms": [],
        "stage_ms": {},
        "mog2_ms": [],
        "iou_ours": [],
        "iou_mog2_raw": [],
        "iou_mog2_box": [],
        "states": {},
        "box_iou": {},
        "centre_err": {},
        "trunk_err": {},
        "holds": 0,
        "found": 0,
        "spurious": 0,
        "detected": 0,
        "start_lag_s": [],
    }
    for s in range(args.seed, args.seed + args.sessions):
        run_session(s, args.seconds, args.every, stats, (args.near_m, args.far_m))
    print(
        f"perception bench: {args.sessions} sessions, seeds {args.seed}-"
        f"{args.seed + args.sessions - 1}, {len(stats['total_ms'])} frames 640x480 timed, 1 thread"
        + (
            f" (the user {args.near_m:g}-{args.far_m:g} m away)"
            if args.near_m > 0 or math.isfinite(args.far_m)
            else ""
        )
    )
    if not stats["total_ms"]:
        print("bench/perception.py: error: no frame in the distance range", file=sys.stderr)
        return 1
    print(f"states: {stats['states']}")
    print("\nstage            median     p95  (ms/frame)")
    for st in STAGES:
        if st in stats["stage_ms"]:
            print(f"  {st:14s} {_mp(stats['stage_ms'][st])}")
    print(
        f"  {'TOTAL':14s} {_mp(stats['total_ms'])}   paper: {PAPER_MS['total']:.0f} ms "
        f"(53 extraction+segmentation, 29 ellipsoids, 7 classification), every 10th frame"
    )
    med = float(np.median(stats["total_ms"]))
    print(
        f"  speed-up vs paper total: {PAPER_MS['total'] / med:.1f}x per frame, "
        f"{PAPER_MS['total'] / med * 5:.0f}x in frames covered (paper 6 Hz, ours 30 Hz)"
    )
    print("\nuser mask IoU vs renderer labels (median / mean)")
    print(
        f"  ours (MOG K=3 + components + head-shoulders) {np.median(stats['iou_ours']):.3f} / "
        f"{np.mean(stats['iou_ours']):.3f}"
    )
    print(
        f"  OpenCV MOG2 raw foreground                   {np.median(stats['iou_mog2_raw']):.3f} / "
        f"{np.mean(stats['iou_mog2_raw']):.3f}"
    )
    if stats["iou_mog2_box"]:
        print(
            f"  OpenCV MOG2 inside our user box              "
            f"{np.median(stats['iou_mog2_box']):.3f} / {np.mean(stats['iou_mog2_box']):.3f}"
        )
    print(
        f"  time: ours background stage {_mp(stats['stage_ms'].get('background', [0]))} ms, "
        f"MOG2 {_mp(stats['mog2_ms'])} ms (median p95)"
    )
    print("\npart box IoU during holds (median / mean)")
    for p in PARTS:
        v = stats["box_iou"].get(p, [])
        if v:
            print(f"  {p:16s} {np.median(v):.3f} / {np.mean(v):.3f}")
    print("\nellipsoid centre error on declared poses, m (median / p95)")
    for p in PARTS:
        v = stats["centre_err"].get(p, [])
        if v:
            print(f"  {p:16s} {np.median(v):.3f} / {np.percentile(v, 95):.3f}  (n={len(v)})")
    print("\ntrunk angle error, deg (signed mean, median |e|, p95 |e|, max |e|)")
    for p, v in stats["trunk_err"].items():
        a = np.abs(v)
        print(
            f"  {p:12s} {np.mean(v):+.2f}  {np.median(a):.2f}  {np.percentile(a, 95):.2f}  "
            f"{a.max():.2f}  (n={len(v)})"
        )
    print(
        f"\nstatic poses: {stats['found']}/{stats['holds']} holds found (recall "
        f"{stats['found'] / max(stats['holds'], 1):.3f}), {stats['spurious']} spurious of "
        f"{stats['detected']} detected; start lag vs hold start median "
        f"{np.median(stats['start_lag_s']) if stats['start_lag_s'] else float('nan'):.2f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
