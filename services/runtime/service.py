"""Service lifecycle shared by every service: settings, session, liveliness, health, shutdown.

A service subclasses :class:`Service`, sets ``name`` and ``Settings``, declares its publishers
and subscriptions in :meth:`Service.setup` and, if it has a loop of its own (a frame source),
overrides :meth:`Service.run`, which must return soon after ``self.stopping`` is set.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from typing import Callable, ClassVar

import zenoh

from schemas.topics import health_topic, liveliness_key

from .bus import Bus
from .health import HealthReporter
from .session import BusConfigError, open_session, zenoh_config
from .settings import ServiceSettings, SettingsError, load_settings
from .signals import on_signals

log = logging.getLogger(__name__)


class Service:
    """Base of every service process. Not an algorithm: it only wires the bus."""

    name: ClassVar[str] = "service"
    Settings: ClassVar[type[ServiceSettings]] = ServiceSettings
    #: process exit status after a normal stop (a scripted run may set 1 when a step failed)
    exit_code: int = 0

    def __init__(self, settings: ServiceSettings, *, session: zenoh.Session | None = None) -> None:
        self.settings = settings
        self.log = logging.getLogger(f"services.{self.name}")
        self.stopping = threading.Event()
        self.health = HealthReporter(self.name)
        self._own_session = session is None
        self._session = session
        self.bus: Bus | None = None
        self._token = None
        self._timers: list[threading.Thread] = []
        self._health_pub = None

    # --- to override -------------------------------------------------------------------
    def prepare(self) -> None:
        """Open files, devices and models before the bus (fail fast on a bad argument)."""

    def setup(self) -> None:
        """Declare publishers and subscriptions (called once the bus is open)."""

    def run(self) -> None:
        """Main loop; the default only waits for shutdown."""
        self.stopping.wait()

    def teardown(self) -> None:
        """Release resources (called before the session closes)."""

    # --- helpers for subclasses --------------------------------------------------------
    def every(self, period_s: float, fn: Callable[[], None], name: str = "timer") -> None:
        """Call ``fn`` every ``period_s`` seconds on its own thread until shutdown."""

        def loop() -> None:
            while not self.stopping.wait(period_s):
                try:
                    fn()
                except Exception as exc:
                    self.health.error(f"{name}: {type(exc).__name__}: {exc}")
                    self.log.exception("%s failed", name)

        t = threading.Thread(target=loop, name=f"{self.name}:{name}", daemon=True)
        self._timers.append(t)
        t.start()

    # --- lifecycle -----------------------------------------------------------------------
    def open(self) -> None:
        s = self.settings
        self.prepare()
        if self._session is None:
            conf = zenoh_config(
                mode=s.mode, connect=s.connect, listen=s.listen, config_file=s.zenoh_config
            )
            self._session = open_session(conf, retry_s=30.0, stop=self.stopping)
        self.bus = Bus(self._session, s.robot_id, self.health)
        self._health_pub = self.bus.publisher(health_topic(self.name))
        self.setup()
        # alive only once the subscriptions exist: "alive" means "ready"
        self._token = self._session.liveliness().declare_token(
            liveliness_key(s.robot_id, self.name, self.health.instance)
        )
        self.health.set_state("ok")
        self.publish_health()
        self.every(s.health_period_s, self.publish_health, name="health")

    def publish_health(self) -> None:
        if self._health_pub is not None:
            self._health_pub.put(self.health.snapshot())

    def close(self) -> None:
        self.stopping.set()
        self.health.set_state("stopping")
        try:
            self.teardown()
        finally:
            for t in self._timers:
                t.join(timeout=2.0)
            if self.bus is not None:
                self.bus.close()
            if self._token is not None:
                try:
                    self._token.undeclare()
                except Exception:
                    pass
            if self._own_session and self._session is not None:
                self._session.close()
            self._session = None

    def stop(self) -> None:
        self.stopping.set()

    def serve(self) -> None:
        """open, run until stopped, close."""
        try:
            self.open()
            self.log.info(
                "%s up (robot %s, %s)", self.name, self.settings.robot_id, self.health.instance
            )
            self.run()
        finally:
            self.close()


def setup_logging(level: str = "INFO") -> None:
    logging.basicConfig(
        level=getattr(logging, level, logging.INFO),
        format="%(asctime)s %(levelname).1s %(name)s: %(message)s",
        datefmt="%H:%M:%S",
        stream=sys.stderr,
        force=True,
    )
    # transitions logs every state change at INFO; the behaviour service logs its own
    logging.getLogger("transitions").setLevel(
        logging.NOTSET if level == "DEBUG" else logging.WARNING
    )


def run_service(cls: type[Service], argv: list[str] | None = None) -> int:
    """Entry point of a service process: parse settings, run until SIGINT/SIGTERM."""
    try:
        settings = load_settings(cls.Settings, cls.name, argv)
    except SettingsError as exc:
        print(f"accessibot {cls.name}: error: {exc}", file=sys.stderr)
        return 2
    setup_logging(settings.log_level)
    try:
        service = cls(settings)
    except (ValueError, OSError) as exc:
        print(f"accessibot {cls.name}: error: {exc}", file=sys.stderr)
        return 2

    def on_signal(signum: int) -> None:
        log.info("%s: signal %d, stopping", cls.name, signum)
        service.stop()

    on_signals(on_signal)
    try:
        service.serve()
    except (BusConfigError, ValueError, OSError) as exc:
        # a bad source, file or argument found while setting up: one line, no traceback
        print(
            f"accessibot {cls.name}: error: {str(exc).splitlines()[0] if str(exc) else exc!r}",
            file=sys.stderr,
        )
        return 2
    return service.exit_code


class ServiceThread:
    """Run a service in a thread of this process (tests, the offline tools)."""

    def __init__(self, service: Service) -> None:
        self.service = service
        self._error: BaseException | None = None
        self._ready = threading.Event()
        self._thread = threading.Thread(target=self._main, name=f"svc:{service.name}", daemon=True)

    def _main(self) -> None:
        try:
            self.service.open()
            self._ready.set()
            self.service.run()
        except BaseException as exc:  # surfaced by start()/stop()
            self._error = exc
            self._ready.set()
        finally:
            self.service.close()

    def start(self, timeout: float = 10.0) -> "ServiceThread":
        self._thread.start()
        if not self._ready.wait(timeout):
            raise TimeoutError(f"{self.service.name} did not start within {timeout} s")
        if self._error is not None:
            raise self._error
        return self

    def stop(self, timeout: float = 10.0) -> None:
        self.service.stop()
        self._thread.join(timeout)
        if self._error is not None:
            raise self._error

    def __enter__(self) -> "ServiceThread":
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


def wait_until(predicate: Callable[[], bool], timeout: float = 5.0, interval: float = 0.02) -> bool:
    """Poll ``predicate`` until true or timeout; returns its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
