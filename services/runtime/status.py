"""`accessibot status`: which services are alive (liveliness) and their health."""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import textwrap
import threading
import time
from pathlib import Path

import zenoh
import zenoh.ext as zext

from schemas.codec import DecodeError, decode
from schemas.health import Health
from schemas.topics import SERVICES, health_key_all, liveliness_key_all

from .client import Formatter, add_bus_arguments, open_client, tool_settings
from .session import BusConfigError


def collect_status(session: zenoh.Session, robot_id: str, *, wait_s: float = 1.5) -> dict:
    """Alive instances per service and the latest health of each (``{service: {...}}``)."""
    alive: dict[str, list[str]] = {}
    prefix = liveliness_key_all(robot_id)[:-2]
    for reply in session.liveliness().get(liveliness_key_all(robot_id), timeout=wait_s):
        if reply.ok is None:
            continue
        rest = str(reply.ok.key_expr)[len(prefix) :].split("/")
        if rest and rest[0]:
            alive.setdefault(rest[0], []).append(rest[1] if len(rest) > 1 else "")
    health: dict[str, Health] = {}
    lock = threading.Lock()

    def on_health(sample: zenoh.Sample) -> None:
        try:
            h = decode(sample.payload.to_bytes(), Health)
        except DecodeError:
            return
        with lock:
            prev = health.get(h.service)
            if prev is None or h.time_s >= prev.time_s:
                health[h.service] = h

    sub = zext.declare_advanced_subscriber(
        session,
        health_key_all(robot_id),
        on_health,
        history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
    )
    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline and not set(alive) <= set(health):
        time.sleep(0.05)
    sub.undeclare()
    out = {}
    for name in sorted(set(SERVICES) | set(alive) | set(health)):
        h = health.get(name)
        out[name] = {
            "alive": name in alive,
            "instances": sorted(alive.get(name, [])),
            "health": h.model_dump(mode="json") if h is not None else None,
        }
    return out


LEGEND = """\
alive: a liveliness token of the service is on the bus (instances in --json)
state: the service's own report (ok, starting, degraded, stopping)
recv / pub: messages decoded / sent since the service started, all topics together
bad: malformed messages dropped (undecodable, wrong version, oversize, invalid fields)
superseded: frames dropped unread because a newer one came (latest-only topics such as rgbd)
stages: median milliseconds per processing stage over the last window (p95 in --json)"""


def _clip(text: str, width: int) -> str:
    return text if len(text) <= width else text[: width - 3] + "..."


def format_table(status: dict, *, width: int = 100, legend: bool = True) -> str:
    """The status as a table no wider than ``width`` columns, stages and errors below it."""
    rows = [("service", "alive", "state", "recv", "pub", "bad", "superseded")]
    below: list[str] = []
    for name, st in status.items():
        h = st["health"] or {}
        rows.append(
            (
                name,
                "yes" if st["alive"] else "NO",
                h.get("state", "-"),
                str(sum((h.get("received") or {}).values())),
                str(sum((h.get("published") or {}).values())),
                str(sum((h.get("malformed") or {}).values())),
                str(sum((h.get("dropped_stale") or {}).values())),
            )
        )
        stages = [f"{k} {v['median_ms']:.1f}" for k, v in (h.get("stages") or {}).items()]
        if stages:
            lead = f"  {name} stages (ms): "
            below += textwrap.wrap(
                ", ".join(stages),
                width=width,
                initial_indent=lead,
                subsequent_indent=" " * len(lead),
                break_on_hyphens=False,
            )
        if h.get("last_error"):
            below.append(_clip(f"  {name} last error: {h['last_error']}", width))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=False)).rstrip() for r in rows]
    if below:
        lines += [""] + below
    if legend:
        lines += [""] + LEGEND.splitlines()
    return "\n".join(_clip(line, width) for line in lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="accessibot status", description=__doc__, formatter_class=Formatter
    )
    add_bus_arguments(parser)
    parser.add_argument("--timeout", type=float, default=1.5, help="seconds to wait for answers")
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        nargs="?",
        const=Path("-"),
        metavar="FILE",
        help="also write the status as JSON to FILE (bare or '-': print JSON instead of the table)",
    )
    parser.add_argument("--no-legend", action="store_true", help="leave out the column legend")
    args = parser.parse_args(argv)
    try:
        settings = tool_settings("status", args)
        session = open_client(settings)
    except (ValueError, BusConfigError) as exc:
        print(f"accessibot status: error: {exc}", file=sys.stderr)
        return 2
    try:
        status = collect_status(session, settings.robot_id, wait_s=args.timeout)
    finally:
        session.close()
    text = json.dumps(status, indent=2)
    if args.json is not None and str(args.json) == "-":
        print(text)
    else:
        width = min(100, shutil.get_terminal_size((100, 24)).columns)
        print(format_table(status, width=width, legend=not args.no_legend))
        if args.json is not None:
            try:
                args.json.write_text(text + "\n")
            except OSError as exc:
                print(f"accessibot status: error: {args.json}: {exc.strerror}", file=sys.stderr)
                return 2
            print(f"status of {len(status)} services written to {args.json}")
    return 0 if all(s["alive"] for n, s in status.items() if n in SERVICES) else 1


if __name__ == "__main__":
    sys.exit(main())
