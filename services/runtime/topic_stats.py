"""What `accessibot topic` computes, without Zenoh: key resolution, rates, readable messages."""

from __future__ import annotations

import collections
import json
from typing import Any

from schemas.base import Message
from schemas.topics import (
    ALL_TOPICS,
    ROOT,
    SERVICES,
    Topic,
    check_robot_id,
    health_topic,
    topic_for_key,
)


def registered_topics() -> list[Topic]:
    """Every topic of the registry, the services' health included."""
    return [*ALL_TOPICS, *(health_topic(s) for s in SERVICES)]


def resolve_key(key: str, robot_id: str) -> tuple[str, Topic]:
    """``sensor/rgbd`` (under ``robot_id``) or a full ``accessibot/<robot>/sensor/rgbd`` key ->
    (full key, its topic). ValueError naming the key and the known ones when it is not one."""
    key = key.strip().strip("/")
    full = key if key.startswith(ROOT + "/") else f"{ROOT}/{check_robot_id(robot_id)}/{key}"
    topic = topic_for_key(full)
    if topic is None:
        known = ", ".join(t.suffix for t in registered_topics())
        raise ValueError(
            f"{key!r} is not a topic of the registry (schemas/topics.py); known: {known}"
        )
    return full, topic


class RateMeter:
    """Messages per second over a sliding window of ``window_s`` seconds (times in s, any clock
    as long as it is the same for ``start_s``, :meth:`add` and :meth:`rate`)."""

    def __init__(self, start_s: float, window_s: float = 5.0) -> None:
        if not window_s > 0:
            raise ValueError("window_s must be > 0")
        self.window_s, self.start_s = window_s, start_s
        self._times: collections.deque[float] = collections.deque()
        self.count = 0

    def add(self, t: float) -> None:
        self._times.append(t)
        self.count += 1

    def rate(self, now: float) -> float:
        """Messages in the last window over its length (shorter while the window fills), so a
        stream that stops decays to 0 within one window."""
        while self._times and self._times[0] <= now - self.window_s:
            self._times.popleft()
        span = min(self.window_s, now - self.start_s)
        return len(self._times) / span if span > 0 else 0.0


def _readable(value: Any) -> Any:
    if isinstance(value, (bytes, bytearray)):
        return f"<{len(value)} bytes>"
    if isinstance(value, dict):
        return {k: _readable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_readable(v) for v in value]
    return value


def message_dict(msg: Message) -> dict:
    """The message's fields, byte fields shown as their length (echo output)."""
    return _readable(msg.model_dump(mode="python"))


def format_message(key: str, msg: Message, *, as_json: bool) -> str:
    """One echoed message: a JSON line, or an indented block headed by its key and kind."""
    body = message_dict(msg)
    if as_json:
        return json.dumps({"key": key, **body}, separators=(",", ":"), default=str)
    lines = [f"--- {key} ({msg.KIND})"]
    lines += [f"{k}: {json.dumps(v, default=str)}" for k, v in body.items() if k != "kind"]
    return "\n".join(lines)
