"""`accessibot replay FILE`: put a recording's messages back on the bus, byte for byte."""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from pathlib import Path

import zenoh

from schemas.topics import ROOT, check_robot_id
from services.runtime.client import (
    Formatter,
    add_bus_arguments,
    open_client,
    tool_settings,
)
from services.runtime.service import setup_logging
from services.runtime.session import BusConfigError
from services.runtime.signals import stop_on_signals

from .mcap_io import RecordingError, read_bus_records

log = logging.getLogger(__name__)


def remap_robot(key: str, robot_id: str | None) -> str:
    """Replace the robot id chunk of ``key`` (replaying one robot's data as another's)."""
    if robot_id is None:
        return key
    parts = key.split("/")
    if len(parts) > 2 and parts[0] == ROOT:
        parts[1] = robot_id
    return "/".join(parts)


def replay(
    session: zenoh.Session,
    path: str | Path,
    *,
    speed: float = 1.0,
    keys: str | None = None,
    robot_id: str | None = None,
    stop: threading.Event | None = None,
    progress_s: float = 0.0,
) -> int:
    """Publish the recording's samples with their original spacing divided by ``speed``.

    ``speed`` <= 0 replays as fast as possible. Delivery is reliable and blocking (no drops), so
    a replay into perception and nisa reproduces the live run. With ``progress_s`` > 0 a line
    is logged that often. Returns the number published.
    """
    next_progress = time.monotonic() + progress_s if progress_s > 0 else float("inf")
    selector = zenoh.KeyExpr(keys) if keys else None
    pubs: dict[str, zenoh.Publisher] = {}
    t0_rec = None
    t0 = time.monotonic()
    n = 0
    try:
        for rec in read_bus_records(path):
            if stop is not None and stop.is_set():
                break
            if selector is not None and not selector.intersects(zenoh.KeyExpr(rec.key)):
                continue
            if t0_rec is None:
                t0_rec = rec.log_time_ns
            if speed > 0:
                due = t0 + (rec.log_time_ns - t0_rec) / 1e9 / speed
                delay = due - time.monotonic()
                if delay > 0:
                    if stop is not None:
                        if stop.wait(delay):
                            break
                    else:
                        time.sleep(delay)
            key = remap_robot(rec.key, robot_id)
            pub = pubs.get(key)
            if pub is None:
                pub = pubs[key] = session.declare_publisher(
                    key,
                    congestion_control=zenoh.CongestionControl.BLOCK,
                    reliability=zenoh.Reliability.RELIABLE,
                )
            pub.put(rec.payload)
            n += 1
            if time.monotonic() >= next_progress:
                next_progress += progress_s
                log.info(
                    "replay: %d messages published, at %.1f s of the recording",
                    n,
                    (rec.log_time_ns - t0_rec) / 1e9,
                )
    finally:
        for pub in pubs.values():
            pub.undeclare()
    return n


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="accessibot replay", description=__doc__, formatter_class=Formatter
    )
    parser.add_argument("file", type=Path, help="MCAP recording")
    parser.add_argument("--speed", type=float, default=1.0, help="time factor (0 = no waiting)")
    parser.add_argument("--loop", action="store_true", help="start again at the end")
    parser.add_argument("--keys", default=None, help="replay only keys matching this expression")
    parser.add_argument(
        "--robot-id", default=None, help="publish under this robot id (default: the recorded ones)"
    )
    add_bus_arguments(parser, robot_id=False)
    parser.add_argument(
        "--progress-s", type=float, default=5.0, help="seconds between progress lines"
    )
    args = parser.parse_args(argv)
    try:
        settings = tool_settings("replay", args)
        setup_logging(settings.log_level)
        if args.robot_id is not None:
            check_robot_id(args.robot_id)
        if args.keys:
            zenoh.KeyExpr(args.keys)
        if not args.file.is_file():
            raise ValueError(f"{args.file}: no such recording")
        if not args.progress_s > 0:
            raise ValueError("--progress-s must be > 0")
        session = open_client(settings)
    except (ValueError, BusConfigError, zenoh.ZError) as exc:
        print(f"accessibot replay: error: {exc}", file=sys.stderr)
        return 2
    stop = stop_on_signals()
    t0 = time.monotonic()
    total = rounds = 0
    try:
        while True:
            total += replay(
                session,
                args.file,
                speed=args.speed,
                keys=args.keys,
                robot_id=args.robot_id,
                stop=stop,
                progress_s=args.progress_s,
            )
            rounds += 1
            if not args.loop or stop.is_set():
                break
    except RecordingError as exc:
        print(f"accessibot replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        session.close()
    print(
        f"accessibot replay: published {total} messages of {args.file} "
        f"({rounds} pass{'es' if rounds != 1 else ''}, {time.monotonic() - t0:.1f} s)"
        f"{' as ' + args.robot_id if args.robot_id else ''}",
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
