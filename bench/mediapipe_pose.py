"""Our perception pipeline against MediaPipe Pose on the same frames, back to back in one run.

    python -m bench.mediapipe_pose --mediapipe-python MP_VENV/bin/python
        [--sessions 3] [--seed 5001] [--seconds 10] [--near-m 1.2] [--far-m 1.8] [--cpu N]

MediaPipe 0.10.21 needs numpy < 2, so it runs from a venv of its own:

    python3 -m venv MP_VENV && MP_VENV/bin/pip install mediapipe==0.10.21 "numpy<2" \\
        opencv-python-headless

Frames: generated sessions (the synthetic world, 640x480, 30 fps), the first `--sessions` seeds
from `--seed` on whose participant stands `--near-m`..`--far-m` away; only frames whose user is
in that range are counted (the others are still processed, in order: both methods track over
time). Per session, ours (`PerceptionPipeline`, the shipped default, background learned from
the session's empty-room frames) runs over the frames, then MediaPipe Pose
(`solutions.pose.Pose(model_complexity=1, static_image_mode=False)`: video mode, tracking
between frames) in a subprocess of that venv on the same frames, written for it to a temporary
.npy (RGB). Decoding is excluded from both: each times only its per-frame call on a frame in
memory. Both are pinned to the same single core (`--cpu`, -1: no pinning) and the first
`--warmup` frames of each session are not counted. Prints medians, p95 and the ratio ours /
MediaPipe (the target is <= 2/3), and ours per stage.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: The target: our median at most this share of MediaPipe's (issue's speed target).
TARGET_RATIO = 2 / 3

#: Run by the MediaPipe venv's python: argv = frames.npy, out.json, cpu (-1: no pinning).
MP_CHILD = r"""
import json, os, sys, time
cpu = int(sys.argv[3])
if cpu >= 0:
    os.sched_setaffinity(0, {cpu})  # before MediaPipe starts its threads: they inherit it
import numpy as np
import mediapipe as mp
frames = np.load(sys.argv[1])  # (N, H, W, 3) uint8 RGB, read whole before any timing
pose = mp.solutions.pose.Pose(model_complexity=1, static_image_mode=False)
ms, found = [], []
for f in frames:
    t0 = time.perf_counter()
    r = pose.process(f)
    ms.append((time.perf_counter() - t0) * 1e3)
    found.append(r.pose_landmarks is not None)
pose.close()
with open(sys.argv[2], "w") as fh:
    json.dump({"ms": ms, "found": found, "mediapipe": mp.__version__, "numpy": np.__version__}, fh)
"""

PROBE = "import mediapipe, numpy; print(mediapipe.__version__, numpy.__version__)"


class BenchError(Exception):
    """A bad argument or environment, said in one line."""


def check_mediapipe(python: str) -> str:
    """'mediapipe X, numpy Y' of the venv's python, or BenchError naming what is wrong."""
    if not (os.path.isfile(python) and os.access(python, os.X_OK)):
        raise BenchError(f"--mediapipe-python {python}: not an executable file")
    try:
        r = subprocess.run([python, "-c", PROBE], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise BenchError(f"--mediapipe-python {python}: cannot run it ({exc})") from None
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise BenchError(f"--mediapipe-python {python}: cannot import mediapipe ({last})")
    mp_v, np_v = r.stdout.split()[:2]
    return f"mediapipe {mp_v}, numpy {np_v}"


def pick_seeds(first: int, n: int, seconds: float, near: float, far: float) -> list[int]:
    """The first n seeds from `first` whose scripted participant stands near..far m away."""
    from services.sensor.world.sampling import sample_script

    seeds, s = [], first
    while len(seeds) < n:
        if s - first > 200 * n:
            raise BenchError(f"no {n} seeds from {first} with a participant {near}-{far} m away")
        if near <= sample_script(s, seconds).z <= far:
            seeds.append(s)
        s += 1
    return seeds


def run_mediapipe(python: str, rgb: np.ndarray, cpu: int, tmp: Path) -> dict:
    """MediaPipe Pose over `rgb` (N, H, W, 3) in the venv's python: its per-frame ms."""
    frames, out = tmp / "frames.npy", tmp / "mediapipe.json"
    np.save(frames, rgb)
    try:
        r = subprocess.run(
            [python, "-c", MP_CHILD, str(frames), str(out), str(cpu)],
            capture_output=True,
            text=True,
            timeout=1800,
        )
    finally:
        frames.unlink(missing_ok=True)
    if r.returncode != 0 or not out.exists():
        last = (r.stderr.strip().splitlines() or ["no output"])[-1]
        raise BenchError(f"MediaPipe run failed (exit {r.returncode}): {last}")
    return json.loads(out.read_text())


def run_session(seed: int, args, tmp: Path) -> dict:
    """One session: ours, then MediaPipe, on the same frames; the counted frames' times."""
    import cv2

    from services.perception.pipeline import PerceptionPipeline
    from services.sensor.world import SyntheticWorld

    world = SyntheticWorld(seed=seed, fps=30.0, seconds=args.seconds)
    n, w, h = len(world), world.intr.width, world.intr.height
    # Rendered first, so that neither method's timing has the renderer in between.
    colour = np.empty((n, h, w, 3), np.uint8)
    depth = np.empty((n, h, w), np.uint16)
    counted = np.zeros(n, bool)
    for i in range(n):
        fr = world.render(i)
        colour[i], depth[i] = fr.color_bgr, fr.depth_mm
        d = fr.truth.pose.user_distance_m
        counted[i] = i >= args.warmup and args.near_m <= d <= args.far_m
    pipe = PerceptionPipeline(world.intrinsics, fps=30.0, gravity=world.gravity)
    pipe.set_background(world.background_frames(10))
    ours, stages, states = [], {}, {}
    for i in range(n):
        t0 = time.perf_counter()
        res = pipe.process(colour[i], depth[i], frame_index=i, time_s=i / world.fps)
        ms = (time.perf_counter() - t0) * 1e3
        if counted[i]:
            ours.append(ms)
            states[res.state] = states.get(res.state, 0) + 1
            for k, v in res.timings_ms.items():
                stages.setdefault(k, []).append(v)
    del depth
    for i in range(n):  # BGR -> RGB here, outside MediaPipe's timer (ours takes BGR)
        cv2.cvtColor(colour[i], cv2.COLOR_BGR2RGB, dst=colour[i])
    mp = run_mediapipe(args.mediapipe_python, colour, args.cpu, tmp)
    return {
        "seed": seed,
        "frames": int(counted.sum()),
        "ours_ms": ours,
        "ours_stages_ms": stages,
        "ours_states": states,
        "mediapipe_ms": [float(m) for m in np.asarray(mp["ms"])[counted]],
        "mediapipe_found": int(np.asarray(mp["found"])[counted].sum()),
    }


def _med_p95(v) -> tuple[float, float]:
    a = np.asarray(v, float)
    return float(np.median(a)), float(np.percentile(a, 95))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--mediapipe-python",
        required=True,
        metavar="PATH",
        help="python of a venv with mediapipe==0.10.21 and numpy<2",
    )
    ap.add_argument("--sessions", type=int, default=3)
    ap.add_argument("--seed", type=int, default=5001, help="first seed tried")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of each session, s")
    ap.add_argument("--near-m", type=float, default=1.2)
    ap.add_argument("--far-m", type=float, default=1.8)
    ap.add_argument("--warmup", type=int, default=10, help="frames of each session not counted")
    ap.add_argument("--cpu", type=int, default=None, help="core both run on (-1: no pinning)")
    ap.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = ap.parse_args(argv)
    try:
        if args.sessions < 1 or not 2 <= args.seconds <= 120:
            raise BenchError("--sessions must be >= 1 and --seconds within 2..120")
        if not 0 < args.near_m < args.far_m:
            raise BenchError("--near-m and --far-m: need 0 < near < far")
        allowed = sorted(os.sched_getaffinity(0))
        if args.cpu is None:
            args.cpu = allowed[0]
        elif args.cpu >= 0 and args.cpu not in allowed:
            raise BenchError(f"--cpu {args.cpu}: not one of this process's cores {allowed}")
        versions = check_mediapipe(args.mediapipe_python)
        seeds = pick_seeds(args.seed, args.sessions, args.seconds, args.near_m, args.far_m)
        import cv2

        cv2.setNumThreads(1)
        if args.cpu >= 0:
            os.sched_setaffinity(0, {args.cpu})
        with tempfile.TemporaryDirectory(prefix="mp-bench-") as tmp:
            rows = [run_session(s, args, Path(tmp)) for s in seeds]
    except BenchError as exc:
        print(f"bench/mediapipe_pose.py: error: {exc}", file=sys.stderr)
        return 2
    ours = [m for r in rows for m in r["ours_ms"]]
    theirs = [m for r in rows for m in r["mediapipe_ms"]]
    n = sum(r["frames"] for r in rows)
    if not n:
        print("bench/mediapipe_pose.py: error: no frame in the distance range", file=sys.stderr)
        return 1
    om, op = _med_p95(ours)
    mm, mpp = _med_p95(theirs)
    pin = "not pinned" if args.cpu < 0 else f"both pinned to core {args.cpu}"
    print(
        f"ours vs MediaPipe Pose (model_complexity=1, video mode; {versions}): seeds "
        f"{', '.join(map(str, seeds))}, {n} frames 640x480 with the user "
        f"{args.near_m}-{args.far_m} m away, {pin}, decode excluded"
    )
    print(f"{'':24s} {'median ms':>10s} {'p95 ms':>8s}")
    print(f"{'ours (perception)':24s} {om:10.2f} {op:8.2f}")
    print(f"{'MediaPipe Pose':24s} {mm:10.2f} {mpp:8.2f}")
    ratio = om / mm
    print(
        f"ratio ours / MediaPipe: median {ratio:.2f}, p95 {op / mpp:.2f} (target <= "
        f"{TARGET_RATIO:.2f}: {'met' if ratio <= TARGET_RATIO else 'not met'})"
    )
    found = sum(r["mediapipe_found"] for r in rows)
    states: dict[str, int] = {}
    for r in rows:
        for k, v in r["ours_states"].items():
            states[k] = states.get(k, 0) + v
    print(f"MediaPipe found a pose on {found} of {n} frames; our states {states}")
    stages = {}
    for r in rows:
        for k, v in r["ours_stages_ms"].items():
            stages.setdefault(k, []).extend(v)
    print(
        "ours per stage (median / p95 ms): "
        + ", ".join(
            f"{k} {np.median(v):.2f} / {np.percentile(v, 95):.2f}" for k, v in stages.items()
        )
    )
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {
                    "seeds": seeds,
                    "frames": n,
                    "cpu": args.cpu,
                    "versions": versions,
                    "ours_ms": {"median": om, "p95": op},
                    "mediapipe_ms": {"median": mm, "p95": mpp},
                    "ratio_median": ratio,
                    "ratio_p95": op / mpp,
                    "mediapipe_found": found,
                    "ours_stage_median_ms": {k: float(np.median(v)) for k, v in stages.items()},
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
