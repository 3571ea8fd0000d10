"""Where the trunk yaw's bias on twisted trunks comes from: one body, one factor at a time.

    python bench/trunk_yaw.py [--seed 3] [--frames 3] [--methods pca,slope] [--json FILE]

One body of a sampled world (`SyntheticWorld`) is posed with the world's own API at a
controlled lower-trunk yaw, twist, arm state and distance, rendered, and each estimator of
`services.perception.trunk` is run on the renderer's own part labels (what
`eval --segmentation truth` sees: every 2nd pixel, labels 1..7 where there is depth), with the
spine axis from the two trunks' centres as the hold model gives it. Depth is either the exact
z-buffer ("exact") or the Kinect model's ("kinect", a new noise window per frame). The error is
signed toward the other trunk: (measured - truth) * sign(other trunk's truth - truth), degrees,
so a positive median means "read toward the other trunk's yaw". Per condition the median and
the 95th percentile of |error| over the poses (lower yaws x signs x frames) are printed.

Conditions vary one factor from the base (twist 12 deg, arms hanging, 1.5 m, exact depth):
twist 0 / 6 / 12 / 20 deg, arms hanging / forearms forward / raised sideways / removed / the
world's hips, clasped, crossed, behind-back, touch-head, touch-arm-and-head and reach
configurations, the other trunk's primitive removed, distance 1 / 1.5 / 2 / 3 m, Kinect noise
on. Each estimator is "method/columns"
(`refine_trunk_orientation`'s columns: "extent" the visible extent's middle, "rims" the
trunk's own rims, `trunk_visibility`).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from services.perception.hold_model import frame_fits, spine_axis  # noqa: E402
from services.perception.trunk import frontal_normal, refine_trunk_orientation  # noqa: E402
from services.sensor.world import SyntheticWorld  # noqa: E402
from services.sensor.world.arms import arm_states, fk_state  # noqa: E402
from services.sensor.world.pose import PoseState, pose_body  # noqa: E402
from services.sensor.world.render import composite  # noqa: E402
from services.sensor.world.truth import signed_trunk_angle  # noqa: E402

TRUNKS = ("lower_trunk", "upper_trunk")
#: the world's arm configurations that put a hand, forearm or upper arm beside or before the
#: trunk (with their default parameters: touch_head's hand at the chin, elbow in front)
TRUNK_CONFIGS = (
    "hips",
    "clasped_front",
    "crossed",
    "behind_back",
    "touch_head",
    "touch_arm_head",
    "reach",
)
ARM_PRIMS = ("left_upper_arm", "left_lower_arm", "left_hand")
ARM_PRIMS += tuple(n.replace("left", "right") for n in ARM_PRIMS)


@dataclass(frozen=True)
class Condition:
    """One rendering condition: twist (deg), arms ("hanging" | "raised" | "removed"), the other
    trunk drawn or not, hip distance from the camera (m), Kinect noise or exact depth."""

    name: str
    twist_deg: float = 12.0
    arms: str = "hanging"
    other_trunk: bool = True
    distance_m: float = 1.5
    kinect: bool = False


def conditions() -> list[Condition]:
    base = Condition("base: twist 12, hanging, 1.5 m, exact")
    out = [base]
    out += [replace(base, name=f"twist {t:g}", twist_deg=t) for t in (0.0, 6.0, 20.0)]
    out += [replace(base, name=f"arms {a}", arms=a) for a in ("forward", "raised", "removed")]
    out += [replace(base, name=f"arms {a}", arms=a) for a in TRUNK_CONFIGS]
    out.append(replace(base, name="other trunk removed", other_trunk=False))
    out.append(
        replace(base, name="arms removed, other trunk removed", arms="removed", other_trunk=False)
    )
    out += [replace(base, name=f"distance {d:g} m", distance_m=d) for d in (1.0, 2.0, 3.0)]
    out.append(replace(base, name="kinect noise", kinect=True))
    return out


def arm_state(world: SyntheticWorld, arms: str) -> np.ndarray:
    """(2, 3, 3) arm states: hanging at the sides, hanging with the forearms forward, raised
    sideways to the horizontal, or one of the world's configurations with its defaults."""
    b = world.script.body
    if arms == "forward":  # hanging, flexed 15 deg forward, elbows bent 30 deg: the forearms
        # come down before the lower trunk's rims
        return np.stack([fk_state(b, s, 15.0, 6.0, 30.0, 40.0) for s in (+1, -1)])
    if arms == "raised":
        return np.stack([fk_state(b, s, 0.0, 90.0, 5.0, 40.0) for s in (+1, -1)])
    if arms in TRUNK_CONFIGS:
        return arm_states(b, arms, {})
    return arm_states(b, "sides", {})


def grid_points(world: SyntheticWorld, depth_m: np.ndarray, step: int = 2) -> np.ndarray:
    """(h, w, 3) camera-frame points (m, NaN = no depth) on every `step`-th pixel."""
    i = world.intr
    v, u = np.mgrid[0 : i.height : step, 0 : i.width : step]
    z = depth_m[::step, ::step].astype(np.float64)
    z = np.where(z > 0, z, np.nan)
    return np.stack([(u - i.cx) / i.fx * z, (v - i.cy) / i.fy * z, z], axis=-1).astype(np.float32)


def measure_pose(world, cond: Condition, lower_yaw: float, frame: int, methods) -> list[dict]:
    """Signed errors of each trunk under each method for one rendered pose."""
    s = world.script
    st = PoseState(
        lower_yaw_deg=lower_yaw,
        twist_deg=cond.twist_deg,
        x=s.x,
        z=cond.distance_m,
        arms=arm_state(world, cond.arms),
    )
    return measure_state(world, st, cond, frame, methods)


def measure_state(world, st: PoseState, cond: Condition, frame: int, methods) -> list[dict]:
    """Signed errors of each trunk under each method for the pose `st` drawn as `cond` says
    (arms removed, the other trunk removed, Kinect depth); cond's pose fields are not read."""
    s = world.script
    pb = pose_body(s.body, st, world.camera.centre_world, world._maps[0])
    r, t = world.camera.world_to_camera()
    prims = [p.transformed(r, t) for p in pb.primitives]
    by = {p.name: p for p in prims}
    down = world.gravity
    truth = {k: signed_trunk_angle(by[k].rotation[:, 2], by[k].centre, down) for k in TRUNKS}
    rows = []
    for part in TRUNKS:
        other = TRUNKS[1 - TRUNKS.index(part)]
        drawn = [
            p
            for p in prims
            if not (cond.arms == "removed" and p.name in ARM_PRIMS)
            and not (not cond.other_trunk and p.name == other)
        ]
        comp = composite(drawn, world.scene, world.materials, world.intr, world._light)
        if cond.kinect:
            holes = world.kinect.holes(comp.z, frame)
            depth = world.kinect.depth(comp.z, comp.ir_dropout, frame, static_holes=holes) / 1e3
        else:
            depth = np.where(np.isfinite(comp.z), comp.z, 0.0)
        pts = grid_points(world, depth)
        lab = comp.label[::2, ::2].copy()
        lab[~((lab >= 1) & (lab <= 7))] = 0
        ff = frame_fits(pts, lab, frame)
        e = ff.fits[part]
        if e is None:
            continue
        # the spine from both trunks' centres, as the hold model has it (with the other trunk
        # removed its primitive's centre stands in)
        oc = ff.fits[other].center if ff.fits[other] is not None else by[other].centre
        cu, cl = (e.center, oc) if part == "upper_trunk" else (oc, e.center)
        spine = spine_axis(cu, cl, down)
        sgn = float(np.sign(truth[other] - truth[part])) or 1.0
        for m in methods:
            name, _, columns = m.partition("/")
            ref = refine_trunk_orientation(
                e, ff.points[part], down, axis=spine, method=name, columns=columns or None
            )
            y = signed_trunk_angle(frontal_normal(ref), ref.center, down)
            rows.append(
                dict(
                    part=part,
                    method=m,
                    frame=frame,
                    truth=truth[part],
                    measured=y,
                    toward_other=(y - truth[part]) * sgn,
                )
            )
    return rows


def summarise(rows: list[dict]) -> dict:
    e = np.array([r["toward_other"] for r in rows])
    return {
        "n": int(e.size),
        "median": float(np.median(e)),
        "p95_abs": float(np.percentile(np.abs(e), 95)),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=3, help="world whose body, room and camera pose")
    p.add_argument("--frames", type=int, default=2, help="noise windows per pose (kinect only)")
    p.add_argument("--yaws", default="-10,-1,5,20", help="lower-trunk yaws, degrees")
    p.add_argument(
        "--methods",
        default="slope/extent,slope/rims,pca/extent,pca/rims",
        help="estimators, method[/columns] (columns: extent, rims; none: the method's default)",
    )
    p.add_argument("--json", type=Path, default=None)
    a = p.parse_args(argv)
    methods = a.methods.split(",")
    yaws = [float(v) for v in a.yaws.split(",")]
    world = SyntheticWorld(seed=a.seed, fps=15.0, seconds=10.0)
    table = {}
    print(
        f"seed {a.seed}: toward-other error (deg), median / p95 |.| over {len(yaws)} yaws x 2 "
        "twist signs"
    )
    head = " | ".join(f"{t[:5]} {m}" for t in TRUNKS for m in methods)
    print(f"{'condition':40s} | {head}")
    for cond in conditions():
        rows = []
        for ly in yaws:
            for sign in (+1, -1):
                c = replace(cond, twist_deg=sign * cond.twist_deg)
                for f in range(a.frames if cond.kinect else 1):
                    rows += measure_pose(world, c, ly, f, methods)
        cells, table[cond.name] = [], {}
        for t in TRUNKS:
            for m in methods:
                s = summarise([r for r in rows if r["part"] == t and r["method"] == m])
                table[cond.name][f"{t}/{m}"] = s
                cells.append(f"{s['median']:+5.1f} / {s['p95_abs']:4.1f}")
        print(f"{cond.name:40s} | " + " | ".join(f"{c:>15s}" for c in cells), flush=True)
    if a.json:
        a.json.write_text(json.dumps(table, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
