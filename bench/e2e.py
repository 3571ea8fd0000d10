"""End-to-end latency of the whole system: router + every service as its own OS process.

    python bench/e2e.py [--seconds 60] [--rates 30 15] [--seed 7] [--hold-s S] [--json OUT]
                        [--log FILE]

For each sensor rate the launcher (services.runtime.supervisor, the layout of `accessibot up`
/ `accessibot demo`) starts the router on a free port and sensor (synthetic participant),
perception, nisa, behaviour and wizard (idle: no script, no web console). This process joins as
a client (bench/e2e_probe.py) and plays the operator: it starts a session (OperatorAction
session_start) and types a participant answer (SpeechInput) every ``--speech-period-s``
seconds. Over a measuring window of ``--seconds`` (after start-up, the background model and the
session are in place) it measures, on the one wall clock every process shares (``time.time()``):

- frame -> parts: RgbdFrame.capture_time_s (carried in FrameParts.capture_time_s) to the
  FrameParts arriving here;
- static pose -> level: capture of the frame that completes a static pose
  (AccessibilityLevel.capture_time_s) to the level arriving here (first level of each pose);
- speech -> action: SpeechInput.sent_time_s to the RobotAction with ``in_reply_to`` = its id;
- frames dropped: 1 - FrameParts / RgbdFrame messages seen here during the window (the bench
  counts raw rgbd samples without decoding them), beside perception's own stale-drop counter.

Diagnostic rows (indented, no target): perception compute = the sum of FrameParts.timings_ms
(decode + the pipeline stages that ran before the parts went out: up to ``static_pose`` where
the parts are published before the hold stage, all of them in a tree that publishes after it);
capture -> StaticPose and StaticPose -> level split the second path into perception's and
nisa's share; declaring frame compute / hold = the sum of the declaring frame's
FrameParts.timings_ms and its hold-model stage (``ellipsoids``: the combination of the hold's
fits) alone, which only a tree publishing the parts after the hold stage carries there (else
no samples; the stages line, from perception's health, has its median over all frames).

A static pose gives one pose -> level sample, and the participant's sampled script holds each
pose 5-10 s: ~4 in 40 s, too few for a p95. ``--hold-s S`` gives the sensor a script of the
same seed whose every hold lasts S seconds (>= the 4 s a pose needs to be declared, plus the
time to see it move: 5 s gives ~6.3 s a pose), and a longer ``--seconds`` gathers more; the
row keeps its samples (<= 100) so that runs can be pooled.

Targets (printed beside the figures): p95 <= 50 ms for the first two paths, <= 100 ms for
speech. Speed targets are reported, never asserted. Run time: per rate ~15-25 s start-up plus
``--seconds``.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench.e2e_probe import ROBOT, E2EProbe  # noqa: E402
from schemas import topics  # noqa: E402
from schemas.topics import SERVICES  # noqa: E402
from services.runtime import ServiceSettings, free_tcp_port, wait_until  # noqa: E402
from services.runtime.supervisor import Launcher, system_specs  # noqa: E402

TARGETS_MS = {"frame_to_parts": 50.0, "pose_to_level": 50.0, "speech_to_action": 100.0}
PATH_NAMES = {
    "frame_to_parts": "frame -> parts",
    "pose_to_level": "static pose -> level",
    "speech_to_action": "speech -> action",
    "perception_compute": "  perception compute",
    "pose_capture_to_pose": "  capture -> StaticPose",
    "pose_to_level_nisa": "  StaticPose -> level",
    "declaring_compute": "  declaring frame compute",
    "declaring_hold": "  declaring frame hold",
}
#: participant answers the bench types, in turn (the engine answers every one while running)
ANSWERS = (
    "cat and dog",
    "grass and lawn",
    "fifteen degrees",
    "all of them",
    "eight",
    "apple",
    "italian food",
    "in the centre",
    "moderate",
    "yes please",
)


def stats(values: list[float], target: float | None = None) -> dict:
    """n, median and p95 (ms) of ``values``, and whether the p95 meets ``target``; the samples
    themselves when there are few (static poses: runs can then be pooled)."""
    if not values:
        return {"n": 0, "median_ms": None, "p95_ms": None, "target_p95_ms": target, "meets": None}
    arr = np.asarray(values, dtype=float)
    p95 = float(np.percentile(arr, 95))
    return {
        "n": int(arr.size),
        "median_ms": round(float(np.median(arr)), 2),
        "p95_ms": round(p95, 2),
        "target_p95_ms": target,
        "meets": None if target is None else bool(p95 <= target),
        **({"samples_ms": [round(float(v), 2) for v in arr]} if arr.size <= 100 else {}),
    }


def short_holds_script(seed: int, hold_s: float, duration_s: float, path: Path) -> Path:
    """The sensor's script of `seed` (world.sampling.sample_script) with every hold `hold_s`
    seconds long, written to `path` as JSON (`accessibot sensor --script`)."""
    from services.sensor.world.sampling import sample_script

    script = sample_script(seed, 2.0 * duration_s)  # enough holds once each is shortened
    holds, t = [], 0.0
    for hold in script.holds:
        if t >= duration_s:
            break
        hold.hold_s = float(hold_s)
        t += hold.hold_s + (hold.transition_s if holds else 0.0)
        holds.append(hold)
    script.holds, script.duration_s = holds, t
    script.save(path)
    return path


def run_rate(
    fps: float,
    *,
    seconds: float,
    seed: int,
    speech_period_s: float,
    log_file,
    startup_timeout_s: float = 90.0,
    hold_s: float | None = None,
) -> dict:
    """One measured run of the whole system at ``fps``; returns its row. hold_s: every hold of
    the participant's script lasts this long (s; None: the script as sampled)."""
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    tmp = Path(tempfile.mkdtemp(prefix="e2e-bench-"))
    common = ["--health-period-s", "1"]
    length_s = max(120.0, seconds + startup_timeout_s + 30)
    script = (
        []
        if hold_s is None
        else ["--script", str(short_holds_script(seed, hold_s, length_s, tmp / "script.json"))]
    )
    extra = {
        "sensor": common
        + [
            "--source",
            "synthetic",
            "--fps",
            f"{fps:g}",
            "--seed",
            str(seed),
            "--seconds",
            str(length_s),
            *script,
        ],
        "perception": common,
        "nisa": common,
        "behaviour": common + ["--log-dir", str(tmp / "logs"), "--no-tts", "--no-console"],
        "wizard": common + ["--no-http", "--no-audio"],
    }
    launcher = Launcher(
        system_specs(services=list(SERVICES), robot_id=ROBOT, endpoint=endpoint, extra=extra),
        out=log_file,
    )
    probe = E2EProbe(ServiceSettings(robot_id=ROBOT, connect=[endpoint], health_period_s=10))
    launcher.start()
    try:
        probe.open()
        t0 = time.monotonic()
        if not wait_until(
            lambda: set(SERVICES) <= set(probe.services_health) and probe.parts_ok >= 5,
            startup_timeout_s,
            interval=0.2,
        ):
            raise RuntimeError(
                f"{fps:g} Hz: system not up within {startup_timeout_s:.0f} s "
                f"(health from {sorted(probe.services_health)}, "
                f"{probe.parts_ok} frames with parts)"
            )
        participants = (f"bench{i:02d}" for i in itertools.count(1))
        probe.session_start(next(participants))
        if not wait_until(probe.running, 20, interval=0.05):
            raise RuntimeError(f"{fps:g} Hz: the session did not start")
        startup_s = time.monotonic() - t0
        h0 = dict(probe.services_health)
        probe.measuring = True
        t_start = time.monotonic()
        answers = itertools.cycle(ANSWERS)
        n_restarts = 0
        while time.monotonic() - t_start < seconds:
            if not probe.running():  # the scenarios ran out: start the next participant
                probe.session_start(next(participants))
                n_restarts += 1
                wait_until(probe.running, 10, interval=0.05)
            probe.say(next(answers))
            time.sleep(speech_period_s)  # pacing of the operator, not a wait for a result
        window_s = time.monotonic() - t_start
        probe.measuring = False
        wait_until(lambda: len(probe.reply_ms) >= len(probe.sent), 3.0)
        wait_until(
            lambda: all(
                probe.services_health[s].time_s > time.time() - 0.5
                for s in ("sensor", "perception")
            ),
            3.0,
        )
        h1 = dict(probe.services_health)
    finally:
        probe.close()
        launcher.stop()

    def delta(svc: str, counter: str) -> float:
        return h1[svc].counters.get(counter, 0.0) - h0[svc].counters.get(counter, 0.0)

    stale = h1["perception"].dropped_stale.get(topics.RGBD_FRAME.suffix, 0) - h0[
        "perception"
    ].dropped_stale.get(topics.RGBD_FRAME.suffix, 0)
    published = delta("sensor", "frames")
    processed = delta("perception", "frames")
    stages = {k: round(v.median_ms, 2) for k, v in h1["perception"].stages.items()}
    replies = list(probe.reply_ms.values())
    return {
        "fps": fps,
        "hold_s": hold_s,
        "window_s": round(window_s, 1),
        "startup_s": round(startup_s, 1),
        "paths": {
            "frame_to_parts": stats(probe.parts_ms, TARGETS_MS["frame_to_parts"]),
            "pose_to_level": stats(probe.level_ms, TARGETS_MS["pose_to_level"]),
            "speech_to_action": stats(replies, TARGETS_MS["speech_to_action"]),
        },
        "diagnostics": {  # where the time of the first two paths goes
            "perception_compute": stats(probe.compute_ms),
            "pose_capture_to_pose": stats(probe.pose_ms),
            "pose_to_level_nisa": stats(probe.nisa_ms),
            "declaring_compute": stats(probe.declaring_compute_ms),
            # 0.0 from a tree whose FrameParts no longer carry the hold stage: not a sample
            "declaring_hold": stats(
                probe.declaring_hold_ms if any(probe.declaring_hold_ms) else []
            ),
        },
        "speech": {
            "sent": len(probe.sent),
            "answered": len(replies),
            "session_restarts": n_restarts,
        },
        "frames": {
            "rgbd_seen": probe.rgbd_count,
            "parts_seen": probe.parts_count,
            # window edges: parts of a frame seen just before the window may land inside it
            "dropped_share": (
                round(max(0.0, 1 - probe.parts_count / probe.rgbd_count), 4)
                if probe.rgbd_count
                else None
            ),
            "sensor_published": int(published),
            "perception_processed": int(processed),
            "perception_stale_drops": int(stale),
            "health_dropped_share": round(1 - processed / published, 4) if published else None,
            "sensor_hz": round(probe.rgbd_count / window_s, 2),
            "late_frames": int(delta("sensor", "late_frames")),
        },
        "perception_stage_median_ms": stages,
    }


def _ms(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f}"


def format_table(rows: list[dict]) -> str:
    head = (
        f"{'rate':>6}  {'path':<24} {'n':>5} {'median ms':>10} {'p95 ms':>8} "
        f"{'target p95':>11} {'meets':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        for key, st in {**r["paths"], **r["diagnostics"]}.items():
            meets = "-" if st["meets"] is None else ("yes" if st["meets"] else "NO")
            lines.append(
                f"{r['fps']:>4g}Hz  {PATH_NAMES[key]:<24} {st['n']:>5} "
                f"{_ms(st['median_ms']):>10} {_ms(st['p95_ms']):>8} "
                f"{_ms(st['target_p95_ms']):>11} {meets:>6}"
            )
        f = r["frames"]
        share = "-" if f["dropped_share"] is None else f"{100 * f['dropped_share']:.1f} %"
        hshare = (
            "-" if f["health_dropped_share"] is None else f"{100 * f['health_dropped_share']:.1f} %"
        )
        lines.append(
            f"{r['fps']:>4g}Hz  {'frames dropped':<24} {f['rgbd_seen']:>5} "
            f"{share:>10}   (health counters: {f['perception_processed']} of "
            f"{f['sensor_published']} processed, {hshare} dropped; "
            f"sensor {f['sensor_hz']:.1f} Hz, {f['late_frames']} late re-anchors)"
        )
        stages = " ".join(f"{k}={v:.1f}" for k, v in r["perception_stage_median_ms"].items())
        lines.append(f"{'':>8}perception stages (median ms): {stages}")
        s = r["speech"]
        lines.append(
            f"{'':>8}speech: {s['answered']} of {s['sent']} answered; window "
            f"{r['window_s']:.0f} s after {r['startup_s']:.0f} s start-up"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=60.0, help="measuring window per rate, s")
    parser.add_argument(
        "--rates", type=float, nargs="+", default=[30.0, 15.0], help="sensor frame rates to run, Hz"
    )
    parser.add_argument("--seed", type=int, default=7, help="synthetic participant seed")
    parser.add_argument(
        "--speech-period-s",
        type=float,
        default=1.0,
        help="seconds between the operator's speech inputs",
    )
    parser.add_argument(
        "--hold-s",
        type=float,
        default=None,
        help="every hold of the participant's script lasts this long, s (default: as sampled)",
    )
    parser.add_argument("--json", type=Path, default=None, help="also write the table here")
    parser.add_argument(
        "--log", type=Path, default=None, help="the services' merged output (default: discarded)"
    )
    args = parser.parse_args(argv)
    if not 5 <= args.seconds <= 600:
        print("bench/e2e.py: error: --seconds must be within 5..600", file=sys.stderr)
        return 2
    if any(not 0 < r <= 60 for r in args.rates):
        print("bench/e2e.py: error: --rates must be within (0, 60]", file=sys.stderr)
        return 2
    if not 0.2 <= args.speech_period_s <= 10:
        print("bench/e2e.py: error: --speech-period-s must be within 0.2..10", file=sys.stderr)
        return 2
    if args.hold_s is not None and not 4.5 <= args.hold_s <= 30:
        print("bench/e2e.py: error: --hold-s must be within 4.5..30", file=sys.stderr)
        return 2
    log_file = open(args.log, "w") if args.log else open("/dev/null", "w")
    rows = []
    try:
        for fps in args.rates:
            rows.append(
                run_rate(
                    fps,
                    seconds=args.seconds,
                    seed=args.seed,
                    speech_period_s=args.speech_period_s,
                    log_file=log_file,
                    hold_s=args.hold_s,
                )
            )
    except RuntimeError as exc:
        print(f"bench/e2e.py: error: {exc}", file=sys.stderr)
        return 1
    finally:
        log_file.close()
    print(
        f"e2e bench: router + {len(SERVICES)} services as processes (launcher), synthetic "
        f"participant seed {args.seed}"
        + ("" if args.hold_s is None else f", every hold {args.hold_s:g} s")
        + ", one wall clock"
    )
    print(format_table(rows))
    if args.json is not None:
        args.json.write_text(
            json.dumps(
                {"seconds": args.seconds, "seed": args.seed, "hold_s": args.hold_s, "rows": rows},
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
