"""`accessibot generate OUT --sessions N --seed S [--fps F] [--seconds T] [--label-margin]
[--variety] [--camera kinect1|kinect2] [--check]`

Writes N synthetic session folders OUT/session_000, OUT/session_001, ... in the
"accessibot-rgbd/1" format with the truth/ extension (docs/sensor.md). Deterministic: the same
arguments give byte-identical files. Session k uses seed SeedSequence(S).spawn(N)[k].
`--label-margin` keeps every hold's true measures clear of the class thresholds by what a
human coder tells apart (world.truth.CODER_MARGINS). `--variety` draws each session's person,
outfit, camera mount, distance, light, furniture and second person as widely as the part
segmenter's training worlds (world.variety), the camera framing the person, and draws the
holds anew for that person and place: held-out seeds of it test what a model learned beyond
the standard world's draws. `--camera kinect2` renders the same sessions through another
image size and field of view. Each session is written into a hidden
folder and renamed when complete, so a failed run leaves no half-written session.
"""

from __future__ import annotations

import argparse
import logging
import math
import shutil
import sys
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .session_check import check_session
from .session_format import SessionWriter, truth_row
from .world import SyntheticWorld
from .world.primitives import Intrinsics
from .world.sampling import sample_script
from .world.script_file import load_script
from .world.truth import CODER_MARGINS, SWAY_MARGINS

log = logging.getLogger(__name__)

#: Bounds of the numeric flags (a Kinect streams at 30 fps; an hour is a long session).
MAX_FPS = 120.0
MAX_SECONDS = 3600.0
MAX_BACKGROUND = 1000
MAX_SESSIONS = 1000


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line, exit 2
        raise SystemExit(f"accessibot generate: error: {message}")


#: `--camera`'s choices: image size and pinhole intrinsics (pixels), principal point centred;
#: kinect1 is the renderer's default camera
CAMERAS = {
    "kinect1": Intrinsics(),
    "kinect2": Intrinsics(512, 424, 365.0, 365.0, 255.5, 211.5),
}


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="accessibot generate", description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path, help="output folder")
    p.add_argument("--sessions", type=int, default=1, help="number of sessions (default 1)")
    p.add_argument("--seed", type=int, default=0, help="master seed (default 0)")
    p.add_argument("--fps", type=float, default=15.0, help="frames per second (default 15)")
    p.add_argument("--seconds", type=float, default=60.0, help="length of a session (default 60)")
    p.add_argument(
        "--background", type=int, default=10, help="empty-room depth frames (default 10)"
    )
    p.add_argument("--color-format", choices=("png", "jpg"), default="png")
    p.add_argument("--script", type=Path, help="interaction script JSON (all sessions use it)")
    p.add_argument("--no-gravity", action="store_true", help="omit gravity from meta.json")
    p.add_argument("--overwrite", action="store_true", help="replace existing session folders")
    p.add_argument("--check", action="store_true", help="check every session after writing")
    p.add_argument(
        "--label-margin",
        action="store_true",
        help="every hold's true measures clear of the thresholds by what a coder "
        "tells apart (trunks 1.5 deg from 3 and 3 deg from 15, lean 4 deg from "
        "10, arms 3 cm from 0.08 m)",
    )
    p.add_argument(
        "--camera",
        choices=tuple(CAMERAS),
        default="kinect1",
        help="the depth camera: kinect1 640x480 at 525 px (62 x 49 deg), kinect2 512x424 at "
        "365 px (the Kinect v2 depth camera's 70 x 60 deg); the same depth noise model",
    )
    p.add_argument(
        "--variety",
        action="store_true",
        help="the person, outfit, camera mount, distance (1-3 m), light, furniture and "
        "second person drawn as widely as the part segmenter's training worlds",
    )
    return p


def _bad_flag(a: argparse.Namespace) -> str | None:
    """The first flag out of its bounds, as a message, or None."""
    checks = (
        ("--sessions", a.sessions, 1 <= a.sessions <= MAX_SESSIONS, f"1..{MAX_SESSIONS}"),
        ("--seed", a.seed, a.seed >= 0, ">= 0"),
        ("--fps", a.fps, math.isfinite(a.fps) and 0 < a.fps <= MAX_FPS, f"in (0, {MAX_FPS:g}]"),
        (
            "--seconds",
            a.seconds,
            math.isfinite(a.seconds) and 0 < a.seconds <= MAX_SECONDS,
            f"in (0, {MAX_SECONDS:g}]",
        ),
        ("--background", a.background, 0 <= a.background <= MAX_BACKGROUND, f"0..{MAX_BACKGROUND}"),
    )
    for name, value, ok, bounds in checks:
        if not ok:
            return (
                f"{name} must be {bounds}, got {value:g}"
                if isinstance(value, float)
                else f"{name} must be {bounds}, got {value}"
            )
    if a.label_margin and a.script is not None:
        return "--label-margin applies to sampled scripts, not to --script"
    if a.variety and a.script is not None:
        return "--variety draws the holds anew for each person, so it cannot keep --script's"
    return None


def session_seeds(seed: int, n: int) -> list[int]:
    """Per-session seeds derived from the master seed."""
    return [int(s.generate_state(1)[0]) for s in np.random.SeedSequence(seed).spawn(n)]


def write_session(
    world: SyntheticWorld,
    out: Path,
    *,
    background: int = 10,
    color_format: str = "png",
    overwrite: bool = False,
    progress=None,
) -> Path:
    """Render every frame of `world` into the session folder `out`."""
    with SessionWriter(out, world.meta, color_format=color_format, overwrite=overwrite) as w:
        for d in world.background_frames(background):
            w.write_background(d)
        for f in world:
            w.write_frame(
                f.color_bgr,
                f.depth_mm,
                timestamp_s=f.time_s,
                index=f.index,
                labels=f.labels,
                joints=f.joints,
                truth=truth_row(f.truth),
            )
            if progress is not None:
                progress.update(1)
        w.write_poses(world.pose_rows())
    world.script.save(out / "truth" / "script.json")
    return out


def main(argv: list[str] | None = None) -> int:
    try:
        a = _parser().parse_args(argv)
    except SystemExit as exc:
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
            return 2
        return int(exc.code or 0)
    problem = _bad_flag(a)
    if problem:
        print(f"accessibot generate: error: {problem}", file=sys.stderr)
        return 2
    try:
        script = load_script(a.script) if a.script else None
        seeds = session_seeds(a.seed, a.sessions)
        targets = [a.out / f"session_{k:03d}" for k in range(a.sessions)]
        if a.out.exists() and not a.out.is_dir():
            raise ValueError(f"{a.out} is not a folder")
        for t in targets:
            if t.exists() and any(t.iterdir()) and not a.overwrite:
                raise ValueError(f"path {t} exists and is not empty (use --overwrite)")

        margins = CODER_MARGINS if a.label_margin else SWAY_MARGINS

        def world_of(s: int) -> SyntheticWorld:
            sc = sample_script(s, a.seconds, margins=CODER_MARGINS) if a.label_margin else script
            return SyntheticWorld(
                s,
                a.fps,
                seconds=a.seconds,
                script=sc,
                write_gravity=not a.no_gravity,
                variety=a.variety,
                margins=margins if a.variety else None,
                intrinsics=CAMERAS[a.camera],
            )

        first = world_of(seeds[0])
        a.out.mkdir(parents=True, exist_ok=True)
        bad = 0
        with tqdm(
            total=a.sessions * len(first), unit="frame", file=sys.stderr, disable=None
        ) as bar:
            for k, (s, target) in enumerate(zip(seeds, targets, strict=False)):
                world = first if k == 0 else world_of(s)
                path = _write_whole(world, target, a, bar)
                if a.check:
                    rep = check_session(path)
                    for p in rep.problems:
                        print(p, file=sys.stderr)
                    bad += not rep.ok
    except (ValueError, OSError) as exc:
        print(f"accessibot generate: error: {exc}", file=sys.stderr)
        return 2
    if a.check:
        print(f"checked {a.sessions} session(s): {a.sessions - bad} ok, {bad} with problems")
    return 1 if bad else 0


def _write_whole(world: SyntheticWorld, target: Path, a: argparse.Namespace, bar) -> Path:
    """Write a session into a hidden sibling folder, then move it to `target`."""
    tmp = target.with_name(f".{target.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        write_session(
            world, tmp, background=a.background, color_format=a.color_format, progress=bar
        )
        if target.exists():
            shutil.rmtree(target)
        tmp.rename(target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target


if __name__ == "__main__":
    sys.exit(main())
