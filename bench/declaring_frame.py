"""What the frame that declares a static pose costs perception, beside the other frames.

    python bench/declaring_frame.py SESSION... [--json OUT]
    python bench/declaring_frame.py --generate 2 --seed 4242 [--seconds 30] [--fps 15]

Runs `PerceptionPipeline` (its defaults: the shipped learned segmenter) over session folders
(`accessibot generate --label-margin` or an import) in one process and times every
`process` call (wall clock, ms). Frames fall into five kinds: *declaring* (a "start" event:
the hold model is combined), *after declaring* (the next frame, which fits the declaring
frame's points when that frame was kept: its fit is deferred past the model), *kept* (fitted
and its trunks refined into the hold buffer, `hold_keep_hz`), *refit* (a held pose recombined
over more frames) and *ordinary*. Prints per kind the count, median and p95 of the whole frame
and of its hold-model stage (``ellipsoids``), and for the declaring frames that stage's split:
the fitting it did (`HoldBuffer.last_fit_ms`) and the combination of the hold's fits with the
spread and confidence (the rest). A tree whose declaring frame still fits itself shows it in
the first, with no after-declaring row. The through-the-router
figure is bench/e2e.py's; this one isolates perception's share without the bus or the other
services. Timings are reported, never asserted; the machine's load is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from services.perception.pipeline import PerceptionPipeline  # noqa: E402
from services.sensor.session_format import SessionReader  # noqa: E402

KINDS = ("declaring", "after_declaring", "kept", "refit", "ordinary")


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0, "median_ms": None, "p95_ms": None}
    arr = np.asarray(values, float)
    return {
        "n": int(arr.size),
        "median_ms": round(float(np.median(arr)), 2),
        "p95_ms": round(float(np.percentile(arr, 95)), 2),
    }


def time_session(path: Path, rows: dict[str, dict[str, list[float]]]) -> None:
    """Adds each frame's total and hold-model stage time (ms) of one session to `rows`."""
    reader = SessionReader(path)
    pipe = PerceptionPipeline(reader.intrinsics, fps=float(reader.meta.fps), gravity=reader.gravity)
    pipe.set_background(reader.background())
    after_declaring = False
    for frame in reader:
        refit_t = pipe._refit_t  # moves when the frame recombined a held pose
        t0 = time.perf_counter()
        res = pipe.process(
            frame.color_bgr, frame.depth_mm, frame_index=frame.index, time_s=frame.timestamp_s
        )
        total = (time.perf_counter() - t0) * 1e3
        if res.state not in ("ok", "user_partial"):
            continue
        hold = res.timings_ms.get("ellipsoids", 0.0)
        was_after, after_declaring = after_declaring, False
        if any(ev.kind == "start" for ev in res.events):
            after_declaring = True
            kind = "declaring"
            rows["declaring_fit"]["ms"].append(pipe.hold.last_fit_ms)
            rows["declaring_combine"]["ms"].append(hold - pipe.hold.last_fit_ms)
        elif pipe._refit_t != refit_t:
            kind = "refit"
        elif was_after and pipe.hold.last_fit_ms > 0:
            kind = "after_declaring"
        elif pipe.hold.last_fit_ms > 0:
            kind = "kept"
        else:
            kind = "ordinary"
        rows[kind]["ms"].append(total)
        rows[kind]["hold_ms"].append(hold)


def _generate(out: Path, n: int, seed: int, seconds: float, fps: float) -> list[Path]:
    from services.sensor.generate import main as generate

    args = [str(out), "--sessions", str(n), "--seed", str(seed), "--seconds", f"{seconds:g}"]
    generate(args + ["--fps", f"{fps:g}", "--background", "5", "--label-margin"])
    return sorted(p for p in out.iterdir() if p.is_dir())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sessions", nargs="*", type=Path, help="session folders")
    parser.add_argument("--generate", type=int, default=0, help="render N sessions instead")
    parser.add_argument("--seed", type=int, default=4242, help="seed of the rendered sessions")
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each, s")
    parser.add_argument("--fps", type=float, default=15.0, help="their frame rate, Hz")
    parser.add_argument("--json", type=Path, default=None, help="also write the figures here")
    args = parser.parse_args(argv)
    if bool(args.sessions) == bool(args.generate):
        print(
            "bench/declaring_frame.py: error: give session folders or --generate N", file=sys.stderr
        )
        return 2
    missing = [str(p) for p in args.sessions if not (p / "meta.json").is_file()]
    if missing:
        print(
            f"bench/declaring_frame.py: error: not a session folder: {missing[0]}", file=sys.stderr
        )
        return 2
    rows = {k: {"ms": [], "hold_ms": []} for k in KINDS}
    rows["declaring_fit"] = {"ms": []}
    rows["declaring_combine"] = {"ms": []}
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="declaring-bench-") as tmp:
        paths = args.sessions or _generate(
            Path(tmp), args.generate, args.seed, args.seconds, args.fps
        )
        for path in paths:
            time_session(path, rows)
    load1 = os.getloadavg()[0]
    table = {
        k: {"frame": _stats(v["ms"]), **({"hold": _stats(v["hold_ms"])} if "hold_ms" in v else {})}
        for k, v in rows.items()
    }
    print(f"declaring-frame bench: {len(paths)} session(s), load {load0:.1f} -> {load1:.1f}")
    print(
        f"{'frames':<20} {'n':>5} {'median ms':>10} {'p95 ms':>8} {'hold median':>12} "
        f"{'hold p95':>9}"
    )
    for k, v in table.items():
        f, h = v["frame"], v.get("hold", {})
        name = {
            "declaring_fit": "  its fitting",
            "declaring_combine": "  the combination",
            "after_declaring": "after declaring",
        }.get(k, k)
        print(
            f"{name:<20} {f['n']:>5} {_fmt(f['median_ms']):>10} {_fmt(f['p95_ms']):>8} "
            f"{_fmt(h.get('median_ms')):>12} {_fmt(h.get('p95_ms')):>9}"
        )
    d, o = table["declaring"]["frame"], table["ordinary"]["frame"]
    if d["median_ms"] and o["median_ms"]:
        print(f"declaring / ordinary median: {d['median_ms'] / o['median_ms']:.2f}")
    if args.json is not None:
        args.json.write_text(json.dumps({"load": [load0, load1], "rows": table}, indent=1))
    return 0


def _fmt(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


if __name__ == "__main__":
    sys.exit(main())
