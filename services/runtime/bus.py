"""Typed publish/subscribe over a Zenoh session.

Decode and validate happen here, at the boundary: a malformed payload is counted in health,
logged once per burst and dropped, and the callback never sees it. A handler that finds a
decoded message unusable (a NaN pose, a frame at the wrong resolution) raises
:class:`MessageRejected`: counted and logged the same way. ``latest`` topics keep only the newest
sample per subscription (a slow consumer drops old frames, never builds a backlog); ``reliable``
topics are delivered in order through a queue drained by a worker thread, so a slow callback
never blocks Zenoh's own threads.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from typing import Callable, Generic, TypeVar

import zenoh
import zenoh.ext as zext

from schemas.base import Message
from schemas.codec import DecodeError, decode, encode
from schemas.topics import Topic

from .burst_log import BurstLog
from .health import HealthReporter

log = logging.getLogger(__name__)
M = TypeVar("M", bound=Message)
Callback = Callable[[M], None]


class MessageRejected(ValueError):
    """Raised by a handler for a well-formed message it cannot use; counted as malformed."""


class TypedPublisher(Generic[M]):
    """Publishes messages of one topic; refuses messages of another type."""

    def __init__(self, bus: "Bus", topic: Topic, *, reliable: bool | None = None) -> None:
        self.topic = topic
        self.key = topic.key(bus.robot_id)
        self._health = bus.health
        latest = topic.delivery == "latest" if reliable is None else not reliable
        cc = zenoh.CongestionControl.DROP if latest else zenoh.CongestionControl.BLOCK
        # Puts from several threads are serialised: an advanced (latched) publisher numbers its
        # samples, and its subscribers drop a sample that arrives after a later-numbered one
        # (two puts ~1 ms apart from two callback threads lost one of them).
        self._put_lock = threading.Lock()
        if topic.latched:
            self._pub = zext.declare_advanced_publisher(
                bus.session,
                self.key,
                congestion_control=cc,
                express=latest,
                cache=zext.CacheConfig(1),
                publisher_detection=True,
            )
        else:
            self._pub = bus.session.declare_publisher(
                self.key, congestion_control=cc, express=latest
            )

    def put(self, msg: M) -> None:
        if not isinstance(msg, self.topic.message):
            raise TypeError(
                f"{self.key} carries {self.topic.message.__name__}, not {type(msg).__name__}"
            )
        payload = encode(msg)
        if len(payload) > self.topic.max_bytes:
            raise ValueError(
                f"{self.key}: message of {len(payload)} bytes exceeds {self.topic.max_bytes}"
            )
        with self._put_lock:
            self._pub.put(payload)
        self._health.published(self.topic.suffix)

    @property
    def has_subscribers(self) -> bool:
        """Whether anyone listens (always True for latched topics, which cache for later)."""
        status = getattr(self._pub, "matching_status", None)
        return True if status is None else bool(status.matching)

    def undeclare(self) -> None:
        try:
            self._pub.undeclare()
        except Exception:  # session already closed
            pass


class Subscription:
    """One typed subscription with its worker thread."""

    def __init__(
        self,
        bus: "Bus",
        topic: Topic,
        callback: Callback,
        *,
        latest: bool,
        key: str | None = None,
        name: str | None = None,
    ) -> None:
        self.topic = topic
        self.key = key or topic.key(bus.robot_id)
        self._bus = bus
        self._callback = callback
        self._latest = latest
        self._label = name or topic.suffix
        self._stop = threading.Event()
        self._cond = threading.Condition()
        self._slot: bytes | None = None
        self._queue: queue.SimpleQueue[bytes | None] = queue.SimpleQueue()
        self._worker = threading.Thread(target=self._run, name=f"sub:{self._label}", daemon=True)
        self._worker.start()
        if topic.latched:
            self._sub = zext.declare_advanced_subscriber(
                bus.session,
                self.key,
                self._on_sample,
                history=zext.HistoryConfig(detect_late_publishers=True, max_samples=1),
            )
        else:
            self._sub = bus.session.declare_subscriber(self.key, self._on_sample)

    # Zenoh thread: copy the bytes and hand over; never decode or run user code here.
    def _on_sample(self, sample: zenoh.Sample) -> None:
        data = sample.payload.to_bytes()
        if self._latest:
            with self._cond:
                if self._slot is not None:
                    self._bus.health.stale(self._label)
                self._slot = data
                self._cond.notify()
        else:
            self._queue.put(data)

    def _next(self) -> bytes | None:
        if self._latest:
            with self._cond:
                while self._slot is None and not self._stop.is_set():
                    self._cond.wait(0.5)
                data, self._slot = self._slot, None
                return data
        while not self._stop.is_set():
            try:
                return self._queue.get(timeout=0.5)  # None = woken by signal_stop
            except queue.Empty:
                continue
        return None

    def _run(self) -> None:
        health = self._bus.health
        while not self._stop.is_set():
            data = self._next()
            if data is None:
                continue
            try:
                msg = decode(data, self.topic.message, max_bytes=self.topic.max_bytes)
            except DecodeError as exc:
                health.malformed(self._label, str(exc))
                self._bus.burst_log.warning(
                    self._label, "dropped malformed message on %s: %s", self.key, exc
                )
                continue
            health.received(self._label)
            try:
                self._callback(msg)
            except MessageRejected as exc:
                health.malformed(self._label, str(exc))
                self._bus.burst_log.warning(
                    self._label, "rejected message on %s: %s", self.key, exc
                )
            except Exception as exc:  # a bug in a handler must not kill the service
                health.error(f"handler for {self._label}: {type(exc).__name__}: {exc}")
                log.exception("handler for %s failed", self.key)

    def signal_stop(self) -> None:
        """Stop delivering and wake the worker (no waiting)."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        self._queue.put(None)
        try:
            self._sub.undeclare()
        except Exception:
            pass

    def close(self) -> None:
        self.signal_stop()
        if threading.current_thread() is not self._worker:
            self._worker.join(timeout=2.0)


class Bus:
    """A service's view of the bus: typed publishers and subscriptions under one robot id."""

    def __init__(self, session: zenoh.Session, robot_id: str, health: HealthReporter) -> None:
        self.session = session
        self.robot_id = robot_id
        self.health = health
        self.burst_log = BurstLog(log)
        self._subs: list[Subscription] = []
        self._pubs: list[TypedPublisher] = []

    def publisher(self, topic: Topic, *, reliable: bool | None = None) -> TypedPublisher:
        """Publisher for ``topic``; ``reliable=True`` forces blocking no-drop delivery."""
        pub = TypedPublisher(self, topic, reliable=reliable)
        self._pubs.append(pub)
        return pub

    def subscribe(
        self,
        topic: Topic,
        callback: Callback,
        *,
        latest: bool | None = None,
        key: str | None = None,
    ) -> Subscription:
        """Subscribe with decode-validate-count-drop at the boundary.

        latest: override the topic's delivery (``False`` = every message, in order, e.g. for
        offline equivalence runs). key: a different key expression of the same type (e.g.
        another robot's or a wildcard).
        """
        use_latest = topic.delivery == "latest" if latest is None else latest
        sub = Subscription(self, topic, callback, latest=use_latest, key=key)
        self._subs.append(sub)
        return sub

    def wait_for_subscribers(self, pub: TypedPublisher, timeout: float = 5.0) -> bool:
        """Block until a subscriber matches ``pub`` (or timeout). True if matched."""
        probe = pub._pub
        temp = None
        if not hasattr(probe, "matching_status"):  # advanced publishers have no matching API
            probe = temp = self.session.declare_publisher(pub.key)
        try:
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                if probe.matching_status.matching:
                    return True
                time.sleep(0.02)
            return False
        finally:
            if temp is not None:
                temp.undeclare()

    def close(self) -> None:
        for sub in self._subs:  # wake every worker first, then join: no serial timeouts
            sub.signal_stop()
        for sub in self._subs:
            sub.close()
        for pub in self._pubs:
            pub.undeclare()
        self._subs.clear()
        self._pubs.clear()
