"""`accessibot info FILE.mcap`: what a recording holds, as `ros2 bag info` shows a bag.

Per channel: topic, message encoding, schema, message count and mean rate over the file's
duration; for the file: duration, start and end (UTC), messages, size. The summary section is
read when the file has one (a recording that was closed cleanly), else every message is read.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from services.runtime.client import Formatter

from .mcap_io import RecordingError, open_recording


def recording_info(path: str | Path) -> dict:
    """The recording's channels, counts, rates, duration and size (RecordingError if not MCAP)."""
    path = Path(path)
    with open_recording(path) as reader:
        summary = reader.get_summary()
        counts: dict[int, int] = {}
        start = end = None
        if summary is not None and summary.statistics is not None:
            counts = dict(summary.statistics.channel_message_counts)
            stats = summary.statistics
            if stats.message_count:
                start, end = stats.message_start_time, stats.message_end_time
            channels, schemas = summary.channels, summary.schemas
        else:  # unfinished file (recorder killed): read it through
            channels, schemas = {}, {}
            for schema, channel, message in reader.iter_messages():
                channels[channel.id] = channel
                if schema is not None:
                    schemas[schema.id] = schema
                counts[channel.id] = counts.get(channel.id, 0) + 1
                start = message.log_time if start is None else min(start, message.log_time)
                end = message.log_time if end is None else max(end, message.log_time)
    duration = (end - start) / 1e9 if start is not None else 0.0
    rows = []
    for cid, ch in sorted(channels.items(), key=lambda kv: kv[1].topic):
        n = counts.get(cid, 0)
        schema = schemas.get(ch.schema_id)
        rows.append(
            {
                "topic": ch.topic,
                "encoding": ch.message_encoding,
                "schema": schema.name if schema is not None else None,
                "messages": n,
                "rate_hz": round(n / duration, 3) if duration > 0 else None,
            }
        )
    return {
        "file": str(path),
        "size_bytes": path.stat().st_size,
        "duration_s": round(duration, 3),
        "start_ns": start,
        "end_ns": end,
        "messages": sum(counts.values()),
        "channels": rows,
    }


def _utc(ns: int | None) -> str:
    if ns is None:
        return "-"
    ms = ns % 10**9 // 10**6
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns / 1e9)) + f".{ms:03d} UTC"


def format_info(info: dict) -> str:
    lines = [
        f"file:      {info['file']}",
        f"size:      {info['size_bytes'] / 1e6:.1f} MB",
        f"duration:  {info['duration_s']:.1f} s",
        f"start:     {_utc(info['start_ns'])}",
        f"end:       {_utc(info['end_ns'])}",
        f"messages:  {info['messages']} on {len(info['channels'])} channels",
        "",
    ]
    head = ("topic", "encoding", "schema", "messages", "rate")
    table = [head] + [
        (
            c["topic"],
            c["encoding"],
            c["schema"] or "-",
            str(c["messages"]),
            f"{c['rate_hz']:.1f} Hz" if c["rate_hz"] is not None else "-",
        )
        for c in info["channels"]
    ]
    widths = [max(len(r[i]) for r in table) for i in range(len(head))]
    just = [str.ljust, str.ljust, str.ljust, str.rjust, str.rjust]
    lines += [
        "  ".join(j(c, w) for c, w, j in zip(r, widths, just, strict=False)).rstrip() for r in table
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="accessibot info", description=__doc__, formatter_class=Formatter
    )
    parser.add_argument("file", type=Path, help="MCAP recording")
    parser.add_argument(
        "--json",
        nargs="?",
        const="-",
        default=None,
        metavar="FILE",
        help="write the information as JSON to FILE (bare or '-': print it instead of the table)",
    )
    args = parser.parse_args(argv)
    try:
        info = recording_info(args.file)
    except RecordingError as exc:
        print(f"accessibot info: error: {exc}", file=sys.stderr)
        return 2
    text = json.dumps(info, indent=2)
    if args.json == "-":
        print(text)
        return 0
    print(format_info(info))
    if args.json is not None:
        try:
            Path(args.json).write_text(text + "\n")
        except OSError as exc:
            print(f"accessibot info: error: {args.json}: {exc.strerror}", file=sys.stderr)
            return 2
        print(f"information written to {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
