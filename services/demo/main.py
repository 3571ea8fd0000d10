"""`accessibot demo`: the whole system on its embedded default, end to end.

The `up` launcher starts the router and every service as its own process: the synthetic
participant as the sensor source, perception, nisa, behaviour, and the scripted participant as
the wizard (or the web console with --interactive). The driver runs the study's scenarios (the
scenario registry's: one Robot Tutor and one Restaurant Finder), or those of --scenarios, each by
its registered wizard script; it shows live what happens, ends by itself and prints a summary. The
session log, the services' log, the summary and a level timeline land in --out (default: the
state folder's runs/demo-<time>/); a recording of the bus only with --record. No network,
camera or GPU.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Sequence

from schemas.topics import robot_keys
from services.behaviour.scenarios import registry
from services.recorder.record import Recorder
from services.runtime import ServiceSettings, free_tcp_port
from services.runtime.client import Formatter
from services.runtime.launcher import Launcher, system_specs
from services.runtime.signals import stop_on_signals
from services.runtime.state import (
    add_state_dir_argument,
    console_token_file,
    private_dir,
    state_dir,
)
from services.wizard.inputs import InputError, parse_scenario_order

from .observer import DemoObserver
from .summary import detected_holds, format_summary, plural, scored_holds, summarise


def demo_script(
    behaviour_type: str,
    *,
    scenarios: Sequence[str] | None = None,
    participant_id: str = "demo01",
    participant_name: str = "Alex",
) -> dict:
    """One participant session: the registered wizard script of each of ``scenarios`` (default:
    the study's scenarios), in order, behaviour type as asked. ValueError names a scenario that
    is unknown or has no script."""
    order = registry.check_order(registry.study_scenarios() if scenarios is None else scenarios)
    steps: list[dict] = [
        {
            "session_start": {
                "participant_id": participant_id,
                "participant_name": participant_name,
                "behaviour_type": behaviour_type,
                "scenario_order": list(order),
            }
        }
    ]
    timeouts = {}
    for name in order:
        script = registry.get(name).script
        if script is None:
            raise ValueError(f"scenario {name!r} has no wizard script to play")
        try:
            data = json.loads(Path(script).read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise ValueError(f"scenario {name!r}: script {script}: {exc}") from None
        timeouts = {k: v for k, v in data.items() if k.endswith("timeout_s")}
        steps += [s for s in data["steps"] if "session_start" not in s and "stop" not in s]
    steps.append({"stop": True})
    return {
        "description": f"accessibot demo: {', '.join(order)}, {behaviour_type} robot",
        **timeouts,
        "steps": steps,
    }


def write_timeline(path: Path, obs) -> Path | None:
    """Detected levels against the synthetic ground truth over time (PNG), if matplotlib is in.

    The grey holds are exactly those the summary scores (summary.scored_holds)."""
    try:
        from services.nisa.plots import plot_levels
        from services.nisa.scoring import ScoredPose
    except ImportError:
        return None
    frames = max([*obs.truth, *[e for _, e, _, _ in detected_holds(obs)], 0]) + 1
    return plot_levels(
        path,
        times_s=[k / obs.fps for k in range(frames)],
        detected=[ScoredPose(*h) for h in detected_holds(obs)],
        labelled=[ScoredPose(*h) for h, _ in scored_holds(obs)],
        labelled_name="ground truth",
        title="accessibot demo: detected level vs synthetic ground truth",
    )


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="accessibot demo", description=__doc__, formatter_class=Formatter
    )
    p.add_argument(
        "--behaviour",
        choices=("aware", "non-aware"),
        default="aware",
        help="the robot's behaviour type (Table VII aware, Table VI non-aware)",
    )
    p.add_argument(
        "--interactive",
        action="store_true",
        help="the web console instead of the scripted participant",
    )
    p.add_argument(
        "--scenarios",
        default=None,
        help="scenarios to run, in order (names or short names, e.g. rt,rrf; default: the "
        "study's scenarios)",
    )
    p.add_argument("--fps", type=float, default=15.0, help="synthetic camera frame rate, Hz")
    p.add_argument("--seed", type=int, default=7, help="synthetic participant seed")
    p.add_argument(
        "--label-margin",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="the participant's holds clear of the thresholds by what a coder tells apart, as "
        "in the evaluation sets (generate --label-margin); --no-label-margin: a hold may sit "
        "a fraction of a degree from one, where no coder's label is sure",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output folder (default: <state dir>/runs/demo-<time>)",
    )
    add_state_dir_argument(p)
    p.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the summary as JSON to FILE",
    )
    p.add_argument(
        "--record",
        action=argparse.BooleanOptionalAction,
        default=False,
        help="record the bus into OUT/recording.mcap (about 100 MB a run)",
    )
    p.add_argument("--voice", action="store_true", help="let the robot speak with espeak-ng")
    p.add_argument("--max-seconds", type=float, default=420.0, help="give up after this long")
    p.add_argument("--http-port", type=int, default=8088, help="web console port (--interactive)")
    p.add_argument("--verbose", action="store_true", help="show the services' own logs")
    p.add_argument("--robot-id", default="demo")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.fps <= 0 or args.fps > 60:
        print("accessibot demo: error: --fps must be in (0, 60]", file=sys.stderr)
        return 2
    btype = "aware" if args.behaviour == "aware" else "non_aware"
    try:
        order = None if args.scenarios is None else parse_scenario_order(args.scenarios)
        plan = demo_script(btype, scenarios=order)
    except (InputError, ValueError) as exc:
        print(f"accessibot demo: error: --scenarios: {exc}", file=sys.stderr)
        return 2
    out = args.out or state_dir(args.state_dir) / "runs" / time.strftime("demo-%Y%m%d-%H%M%S")
    try:
        private_dir(out)
    except OSError as exc:
        print(f"accessibot demo: error: cannot create {out}: {exc.strerror}", file=sys.stderr)
        return 2
    script = out / "script.json"
    script.write_text(json.dumps(plan, indent=1))
    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    wizard = (
        ["--http", "--http-port", str(args.http_port)]
        if args.interactive
        else ["--no-http", "--script", str(script)]
    )
    extra = {
        "sensor": [
            "--source",
            "synthetic",
            "--fps",
            str(args.fps),
            "--seed",
            str(args.seed),
            "--seconds",
            str(max(60.0, args.max_seconds)),
            "--label-margin" if args.label_margin else "--no-label-margin",
        ],
        "behaviour": [
            "--log-dir",
            str(out / "logs"),
            "--behaviour-type",
            btype,
            "--tts" if args.voice else "--no-tts",
            "--no-console",
        ],
        "wizard": wizard,
    }
    log_file = open(out / "services.log", "w")
    state = state_dir(args.state_dir)
    specs = system_specs(
        services=["sensor", "perception", "nisa", "behaviour", "wizard"],
        robot_id=args.robot_id,
        endpoint=endpoint,
        extra=extra,
        state_dir=str(state),
    )
    for spec in specs:
        if spec.name == "wizard" and not args.interactive:
            spec.restart = "on-signal"  # exit 1 = a script step failed: do not replay the script
    launcher = Launcher(specs, out=sys.stderr if args.verbose else log_file)
    kind = "an accessibility-aware" if btype == "aware" else "a non-aware"
    print(
        f"accessibot demo: {kind} robot and a synthetic participant at {args.fps:g} Hz, "
        f"router {endpoint}",
        flush=True,
    )
    print(
        f"writing the session log, the services' log and the summary to {out}/"
        + (
            f"; recording the bus into {out / 'recording.mcap'}"
            if args.record
            else " (add --record for a recording of the bus)"
        ),
        flush=True,
    )
    stop = stop_on_signals()
    t0 = time.monotonic()
    observer = recorder = None
    launcher.start()
    try:
        settings = ServiceSettings(robot_id=args.robot_id, connect=[endpoint])
        observer = DemoObserver(settings, fps=args.fps)
        observer.open()
        if args.record:
            recorder = Recorder(
                observer.bus.session, out / "recording.mcap", robot_keys(args.robot_id), viewer=True
            )
        if args.interactive:
            print(
                f"web console: http://127.0.0.1:{args.http_port}/ (open the tokenised URL in "
                f"{console_token_file(state, args.robot_id)}; Ctrl-C to end)",
                flush=True,
            )
        while not stop.is_set() and not observer.done.is_set():
            if time.monotonic() - t0 > args.max_seconds:
                observer.say(f"time limit of {args.max_seconds:.0f} s reached")
                break
            stop.wait(0.5)
        stop.wait(1.0)  # let the last actions and health arrive
        observer.flush_poses()
    finally:
        if recorder is not None:
            recorder.close()
        if observer is not None:
            observer.close()
        launcher.stop()
        log_file.close()
    summary = summarise(observer.obs)
    summary.update(
        behaviour_type=btype,
        duration_s=round(time.monotonic() - t0, 1),
        restarts=launcher.restarts(),
        output=str(out),
        session_logs=sorted(str(p) for p in (out / "logs").glob("*.jsonl")),
        recording=str(out / "recording.mcap") if args.record else None,
    )
    print(format_summary(summary))
    print(f"session log: {', '.join(summary['session_logs']) or '-'}")
    if args.record:
        size = (out / "recording.mcap").stat().st_size / 1e6
        print(
            f"recording: {out / 'recording.mcap'} ({size:.0f} MB, "
            f"{plural(recorder.count, 'message')}; `accessibot info` lists it, Foxglove "
            "opens it)"
        )
    timeline = write_timeline(out / "levels.png", observer.obs)
    if timeline is not None:
        print(f"level timeline: {timeline}")
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    if args.json:
        args.json.write_text(json.dumps(summary, indent=2))
    print(f"accessibot demo: done in {summary['duration_s']:.0f} s; everything is in {out}/")
    return 0 if summary["status"] in ("finished", "stopped") or args.interactive else 1


if __name__ == "__main__":
    sys.exit(main())
