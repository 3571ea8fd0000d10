"""What a person turned away from the robot reads as: per lower-trunk yaw, the truth and the eval.

    python bench/back_view.py OUT [--fps 10] [--hold-s 4.5] [--near-m 1.4] [--far-m 2.2]
                              [--seed 3] [--json FILE] [--reuse]

Two scripted sessions (`world.script_file.script_from_dict`, the body, room and camera drawn
from `--seed`) are rendered into OUT: at `--near-m`, holds at lower-trunk yaws 0, 60, 90, 120,
150, 180, -150, -120 deg, each with twist 0, +20 and -20 deg; at `--far-m` the same yaws with
twist 0. The arms cycle through hanging, crossed, clasped in front and hands on the hips.
`accessibot eval` is run on both at the coder's hold timing with the learned segmenter and with
the oracle segmentation (`--segmentation truth`). One row per hold: the truth (classes of
lower / upper trunk, lean and arms, its trunk angles in degrees, level) and what each reads
(its classes, measured trunk angles, level). A last block counts, per segmentation, the holds
whose level is right and the turned-away holds (true lower trunk beyond 90 deg) read as level
III or IV. `--reuse` evaluates sessions already in OUT.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("OMP_NUM_THREADS", "1")

from services.nisa.evaluate import evaluate  # noqa: E402
from services.sensor.generate import write_session  # noqa: E402
from services.sensor.world import SyntheticWorld  # noqa: E402
from services.sensor.world.script_file import script_from_dict  # noqa: E402

YAWS = (0, 60, 90, 120, 150, 180, -150, -120)
ARMS = ("sides", "crossed", "clasped_front", "hips")
COMPS = ("lower_trunk", "upper_trunk", "lean", "arms")


def holds_of(twists: tuple[float, ...], hold_s: float) -> list[dict]:
    """Scripted holds: every yaw x twist, the arms cycling through ARMS."""
    out = []
    for k, (yaw, tw) in enumerate((y, t) for y in YAWS for t in twists):
        pose = {"lower_yaw_deg": yaw, "twist_deg": tw, "arms": ARMS[k % len(ARMS)]}
        out.append({"pose": pose, "hold_s": hold_s, "transition_s": 1.0})
    return out


def make_sessions(out: Path, a: argparse.Namespace) -> list[Path]:
    plans = (("near", a.near_m, (0.0, 20.0, -20.0)), ("far", a.far_m, (0.0,)))
    paths = []
    for name, dist, twists in plans:
        target = out / f"back_{name}"
        paths.append(target)
        if a.reuse and (target / "poses.csv").exists():
            continue
        script = script_from_dict(
            {"seed": a.seed, "x": 0.0, "z": dist, "holds": holds_of(twists, a.hold_s)}
        )
        world = SyntheticWorld(a.seed, a.fps, seconds=script.duration_s, script=script)
        write_session(world, target, color_format="png", overwrite=True)
    return paths


def _reading(p) -> dict:
    if p is None or not p.components:
        return {"classes": "-", "lower": None, "upper": None, "level": "-"}
    c = p.components
    return {
        "classes": "/".join(str(c[k])[:2] for k in COMPS),
        "lower": c.get("lower_trunk_angle_deg"),
        "upper": c.get("upper_trunk_angle_deg"),
        "level": f"{p.level}/{p.finer}",
    }


def rows_of(paths: list[Path]) -> list[dict]:
    runs = {}
    for seg in ("learned", "oracle"):
        kw = {"segmentation": "truth"} if seg == "oracle" else {"segmenter": "learned"}
        _, results = evaluate([str(p) for p in paths], holds="labels", **kw)
        runs[seg] = results
    rows = []
    for k, path in enumerate(paths):
        script = json.loads((path / "truth" / "script.json").read_text())
        truth = runs["learned"][k]
        for j, lab in enumerate(truth.labelled or []):
            tv = (truth.truth_values or [None] * (j + 1))[j] or {}
            pose = script["holds"][j]["pose"]
            row = {
                "session": path.name,
                "yaw": pose["lower_yaw_deg"],
                "twist": pose["twist_deg"],
                "arms": pose["arms"],
                "truth": {
                    "classes": "/".join(str(lab.components[c])[:2] for c in COMPS),
                    "lower": tv.get("lower_trunk_angle_deg"),
                    "upper": tv.get("upper_trunk_angle_deg"),
                    "level": f"{lab.level}/{lab.finer}",
                },
            }
            for seg, res in runs.items():
                got = {p.start_frame: p for p in res[k].detected}
                row[seg] = _reading(got.get(lab.start_frame))
            rows.append(row)
    return rows


def _f(x) -> str:
    return "   -" if x is None else f"{abs(x):4.0f}"


def print_table(rows: list[dict]) -> None:
    print(
        "session   yaw  tw arms          | truth classes  lo  up  lvl  | learned classes  lo  up"
        "  lvl  | oracle classes   lo  up  lvl"
    )
    for r in rows:
        cells = [f"{r['session'][5:]:8s} {r['yaw']:4.0f} {r['twist']:3.0f} {r['arms']:13s}"]
        for seg in ("truth", "learned", "oracle"):
            v = r[seg]
            cells.append(f"{v['classes']:14s} {_f(v['lower'])}{_f(v['upper'])} {v['level']:5s}")
        print(" | ".join(cells))
    print()
    away = [r for r in rows if r["truth"]["lower"] is not None and abs(r["truth"]["lower"]) > 90]
    for seg in ("learned", "oracle"):
        right = sum(
            r[seg]["level"].split("/")[0] == r["truth"]["level"].split("/")[0] for r in rows
        )
        high = sum(r[seg]["level"].split("/")[0] in ("III", "IV") for r in away)
        print(
            f"{seg:8s}: level right {right}/{len(rows)}; turned away (> 90 deg) read III/IV "
            f"{high}/{len(away)}"
        )


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("out", type=Path)
    p.add_argument("--fps", type=float, default=10.0)
    p.add_argument("--hold-s", type=float, default=4.5)
    p.add_argument("--near-m", type=float, default=1.4)
    p.add_argument("--far-m", type=float, default=2.2)
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--json", type=Path)
    p.add_argument("--reuse", action="store_true")
    a = p.parse_args()
    rows = rows_of(make_sessions(a.out, a))
    print_table(rows)
    if a.json:
        a.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
