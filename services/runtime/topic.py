"""`accessibot topic list | echo KEY | hz KEY`: the bus as `ros2 topic` shows it.

KEY is a topic of the registry (schemas/topics.py) under --robot-id, e.g. ``nisa/level``, or a
full key ``accessibot/robot1/nisa/level``. Messages are decoded to their pydantic type; a
payload that does not decode is reported, not fatal. Latched topics show their last value at
once.

  list   every registered topic: message type, delivery, messages seen over --duration
  echo   print each message (--json: one JSON object per line; byte fields as their length)
  hz     print ``N.N Hz`` every second (--json: {"hz": ..., "count": ...} per line)
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

from schemas.codec import DecodeError, decode
from schemas.topics import robot_keys

from .bus_tap import BusTap
from .client import Formatter, add_bus_arguments, open_client, tool_settings
from .session import BusConfigError
from .settings import ServiceSettings
from .signals import stop_on_signals
from .topic_stats import RateMeter, format_message, registered_topics, resolve_key


def _out(line: str) -> None:
    # flushed per line: piped into another program, hz and echo must still stream
    sys.stdout.write(line + "\n")
    sys.stdout.flush()


def list_topics(session, settings: ServiceSettings, duration_s: float) -> list[dict]:
    """Registered topics with what was seen of them in ``duration_s``, then unknown keys."""
    counts: dict[str, int] = {}
    lock = threading.Lock()

    def on_sample(key: str, _payload: bytes, _t: int, _p: int) -> None:
        with lock:
            counts[key] = counts.get(key, 0) + 1

    tap = BusTap(session, robot_keys(settings.robot_id), on_sample)
    time.sleep(duration_s)
    tap.close()
    rows = []
    for t in registered_topics():
        key = t.key(settings.robot_id)
        rows.append(
            {
                "key": key,
                "type": t.message.KIND,
                "delivery": t.delivery,
                "latched": t.latched,
                "messages": counts.pop(key, 0),
            }
        )
    rows += [
        {"key": k, "type": None, "delivery": None, "latched": False, "messages": n}
        for k, n in sorted(counts.items())
    ]
    return rows


def format_list(rows: list[dict], duration_s: float) -> str:
    head = ("key", "type", "delivery", f"msgs/{duration_s:g}s")
    table = [head] + [
        (
            r["key"],
            r["type"] or "(not registered)",
            (r["delivery"] or "-") + (", latched" if r["latched"] else ""),
            str(r["messages"]),
        )
        for r in rows
    ]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)).rstrip() for r in table
    )


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="accessibot topic", description=__doc__, formatter_class=Formatter
    )
    sub = parser.add_subparsers(dest="verb", required=True, metavar="{list,echo,hz}")
    p_list = sub.add_parser(
        "list", help="registered topics and what is on the bus", formatter_class=Formatter
    )
    p_list.add_argument("--duration", type=float, default=1.5, help="seconds to watch the bus")
    p_echo = sub.add_parser("echo", help="print each message of KEY", formatter_class=Formatter)
    p_echo.add_argument(
        "-n", "--count", type=int, default=0, help="stop after this many messages (0: at Ctrl-C)"
    )
    p_hz = sub.add_parser(
        "hz", help="print the rate of KEY every second", formatter_class=Formatter
    )
    p_hz.add_argument(
        "--window", type=float, default=5.0, help="seconds of messages each rate is computed over"
    )
    p_hz.add_argument(
        "--duration", type=float, default=0.0, help="stop after this many seconds (0: at Ctrl-C)"
    )
    for p in (p_echo, p_hz):
        p.add_argument("key", help="topic such as nisa/level, or a full accessibot/... key")
    for p in (p_list, p_echo, p_hz):
        add_bus_arguments(p)
        p.add_argument(
            "--json",
            nargs="?",
            const="-",
            default=None,
            metavar="FILE",
            help="machine-readable output: JSON lines to FILE (bare or '-': to standard output)",
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        settings = tool_settings("topic", args)
        key, topic = (
            resolve_key(args.key, settings.robot_id) if args.verb != "list" else (None, None)
        )
        if args.verb == "list" and not args.duration > 0:
            raise ValueError("--duration must be > 0")
        if args.verb == "hz" and not (args.window > 0 and args.duration >= 0):
            raise ValueError("--window must be > 0 and --duration >= 0")
        json_out = None
        if args.json not in (None, "-"):
            json_out = open(Path(args.json), "w")
        session = open_client(settings)
    except (ValueError, OSError, BusConfigError) as exc:
        print(f"accessibot topic: error: {exc}", file=sys.stderr)
        return 2
    as_json = args.json is not None
    emit = (
        _out if json_out is None else (lambda line: (json_out.write(line + "\n"), json_out.flush()))
    )
    try:
        if args.verb == "list":
            rows = list_topics(session, settings, args.duration)
            if as_json:
                for r in rows:
                    emit(json.dumps(r))
            if json_out is not None or not as_json:
                _out(format_list(rows, args.duration))
            return 0
        return _stream(session, args, key, topic, emit, as_json)
    finally:
        session.close()
        if json_out is not None:
            json_out.close()


def _stream(session, args, key: str, topic, emit, as_json: bool) -> int:
    stop = stop_on_signals()
    t0 = time.monotonic()
    meter = RateMeter(t0, args.window) if args.verb == "hz" else None
    lock = threading.Lock()
    seen = {"n": 0, "bad": 0}

    def on_sample(k: str, payload: bytes, _t: int, _p: int) -> None:
        if meter is not None:
            with lock:
                meter.add(time.monotonic())
            return
        try:
            msg = decode(payload, topic.message, max_bytes=topic.max_bytes)
        except DecodeError as exc:
            with lock:
                seen["bad"] += 1
            emit(
                json.dumps({"key": k, "malformed": str(exc)})
                if as_json
                else f"--- {k}: malformed ({exc})"
            )
            return
        with lock:
            seen["n"] += 1
            if args.count and seen["n"] > args.count:
                stop.set()
                return
            emit(format_message(k, msg, as_json=as_json))
            if args.count and seen["n"] >= args.count:
                stop.set()

    tap = BusTap(session, key, on_sample, history=meter is None)
    try:
        if meter is None:
            stop.wait()
        else:
            deadline = t0 + args.duration if args.duration else float("inf")
            next_t = t0 + 1.0
            while not stop.wait(max(0.0, min(next_t, deadline) - time.monotonic())):
                now = time.monotonic()
                if now >= next_t:
                    with lock:
                        hz, count = meter.rate(now), meter.count
                    emit(
                        json.dumps({"key": key, "hz": round(hz, 3), "count": count})
                        if as_json
                        else f"{hz:.1f} Hz"
                    )
                    next_t += 1.0
                if now >= deadline:
                    break
    finally:
        tap.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
