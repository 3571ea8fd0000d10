"""Fixtures of the wizard tests: a fake behaviour service, a bus probe, the wizard, Chromium."""

from __future__ import annotations

import shutil
import tempfile
import threading
import time

import pytest

from schemas import topics
from schemas.interaction import InteractionState, OperatorAction, RobotAction, SpeechInput
from services.runtime import Service, ServiceSettings, ServiceThread, free_tcp_port, wait_until
from services.wizard.service import WizardService, WizardSettings
from tests.chromium import CHROMIUM, CHROMIUM_ARGS


class FakeBehaviour(Service):
    """Stands in for services/behaviour: acknowledges inputs and answers speech.

    ack: publish InteractionState.last_input_id for each input. reply: a RobotAction after
    session_start, speech and say. no_response_s: prompt again when the participant stays
    silent that long after the robot spoke (the paper's 10 s, shortened).
    """

    name = "behaviour"

    def __init__(
        self, settings, *, ack: bool = True, reply: bool = True, no_response_s: float | None = None
    ) -> None:
        super().__init__(settings)
        self.ack, self.reply, self.no_response_s = ack, reply, no_response_s
        self.speech: list[SpeechInput] = []
        self.operator: list[OperatorAction] = []
        self._n = 0
        self._lock = threading.Lock()
        self._last_robot = None
        self._status = "idle"
        self.prompts = 0

    def setup(self) -> None:
        self.action_pub = self.bus.publisher(topics.ROBOT_ACTION)
        self.state_pub = self.bus.publisher(topics.INTERACTION_STATE)
        self.bus.subscribe(topics.SPEECH, self.on_speech)
        self.bus.subscribe(topics.OPERATOR, self.on_operator)
        if self.no_response_s:
            self.every(0.05, self._check_silence, name="no-response")

    def _say(self, text: str, reply_to: str | None, rule: str, silence: bool = False) -> None:
        with self._lock:
            self._n += 1
            n = self._n
            self._last_robot = time.monotonic()
        self.action_pub.put(
            RobotAction(
                action_id=f"fake-{n}",
                utterance=text,
                valence="neutral",
                face="neutral",
                voice_rate_wpm=160,
                voice_pitch=50,
                gestures=["trunk_sway"],
                rule=rule,
                scenario="robot_tutor",
                stage="logic",
                in_reply_to=reply_to,
                silence=silence,
                time_s=time.time(),
            )
        )

    def _state(self, last: str | None) -> None:
        self.state_pub.put(
            InteractionState(
                status=self._status,
                scenario="robot_tutor",
                stage="logic",
                last_input_id=last,
                time_s=time.time(),
            )
        )

    def _check_silence(self) -> None:
        with self._lock:
            due = (
                self._status == "running"
                and self._last_robot is not None
                and time.monotonic() - self._last_robot > self.no_response_s
            )
            if due:
                self._last_robot = None  # one prompt per silence, like the real timeout
        if due:
            self.prompts += 1
            self._say("Would you like me to repeat the question?", None, "VI.no_response")
            with self._lock:
                self._last_robot = None

    def on_speech(self, msg: SpeechInput) -> None:
        self.speech.append(msg)
        if self.ack:
            self._state(msg.input_id)
        if self.reply:
            self._say(f"You said {msg.transcript or msg.category}.", msg.input_id, "VI.positive")

    def on_operator(self, msg: OperatorAction) -> None:
        self.operator.append(msg)
        self._status = {
            "session_start": "running",
            "pause": "paused",
            "resume": "running",
            "stop": "stopped",
            "emergency_stop": "emergency_stopped",
        }.get(msg.action, self._status)
        if self.ack:
            self._state(msg.action_id)
        if not self.reply:
            return
        if msg.action == "session_start":
            self._say(f"Hello {msg.participant_name or 'there'}!", msg.action_id, "greeting")
        elif msg.action == "say":
            self._say(msg.text, msg.action_id, "operator.say")
        elif msg.action == "emergency_stop":
            self._say("", msg.action_id, "emergency_stop", silence=True)


class Probe(Service):
    """A test client on the bus: records what the wizard publishes, publishes what it reads."""

    name = "probe"

    def setup(self) -> None:
        self.speech: list[SpeechInput] = []
        self.operator: list[OperatorAction] = []
        self.bus.subscribe(topics.SPEECH, self.speech.append)
        self.bus.subscribe(topics.OPERATOR, self.operator.append)
        self.level_pub = self.bus.publisher(topics.LEVEL)
        self.parts_pub = self.bus.publisher(topics.FRAME_PARTS)
        self.mask_pub = self.bus.publisher(topics.USER_MASK)
        self.rgbd_pub = self.bus.publisher(topics.RGBD_FRAME)
        self.audio_pub = self.bus.publisher(topics.AUDIO)


@pytest.fixture
def probe(router):
    p = Probe(ServiceSettings(connect=[router.endpoint]))
    p.open()
    yield p
    p.close()


@pytest.fixture
def make_behaviour(router):
    """Start fake behaviour services: ``make_behaviour(ack=..., reply=...) -> FakeBehaviour``."""
    threads: list[ServiceThread] = []

    def make(**kw) -> FakeBehaviour:
        fb = FakeBehaviour(ServiceSettings(connect=[router.endpoint], health_period_s=0.5), **kw)
        threads.append(ServiceThread(fb).start())
        fb.thread = threads[-1]
        return fb

    yield make
    for t in threads:
        if t._thread.is_alive():
            t.stop()


@pytest.fixture
def behaviour(make_behaviour):
    """A running fake behaviour service (acks and replies)."""
    return make_behaviour()


def wizard_settings(router, **kw) -> WizardSettings:
    kw.setdefault("http", False)
    kw.setdefault("ack_timeout_s", 2.0)
    return WizardSettings(connect=[router.endpoint], health_period_s=0.5, **kw)


@pytest.fixture
def web_wizard(make_wizard):
    """Start wizards with their web console on a free port: ``web_wizard(**settings)``; the
    service gets ``url``, the console's address."""

    def make(**kw):
        kw.setdefault("http_port", free_tcp_port())
        wiz = make_wizard(http=True, **kw)
        wiz.url = wiz.web.url
        return wiz

    return make


@pytest.fixture
def make_wizard(router, tmp_path):
    """Start wizards in this process: ``make_wizard(**settings) -> WizardService``."""
    threads: list[ServiceThread] = []

    def make(*, stdin=None, stdout=None, **kw) -> WizardService:
        kw.setdefault("token_file", tmp_path / f"wizard-{len(threads)}.tokens")
        svc = WizardService(wizard_settings(router, **kw), stdin=stdin, stdout=stdout)
        threads.append(ServiceThread(svc).start())
        svc.thread = threads[-1]
        return svc

    yield make
    for t in threads:
        t.stop()


@pytest.fixture(scope="session")
def browser():
    """Headless Debian Chromium driven by Playwright (one per test session)."""
    if not CHROMIUM.exists():
        # apt may still be installing it: give it a little while before skipping
        wait_until(CHROMIUM.exists, timeout=60, interval=2)
    if not CHROMIUM.exists():
        pytest.skip("Debian chromium is not installed at /usr/bin/chromium (apt install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api")
    profile = tempfile.mkdtemp(prefix="wizard-chromium-")
    pw = sync_api.sync_playwright().start()
    try:
        ctx = pw.chromium.launch_persistent_context(
            profile,
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1400, "height": 900},
            # Playwright's wait_for_function evaluates strings, which the page's CSP forbids;
            # bypassing the CSP also makes the injection test check textContent on its own.
            bypass_csp=True,
        )
    except Exception as exc:
        pw.stop()
        shutil.rmtree(profile, ignore_errors=True)
        pytest.skip(f"chromium cannot start here: {str(exc).splitlines()[0]}")
    yield ctx
    ctx.close()
    pw.stop()
    shutil.rmtree(profile, ignore_errors=True)


@pytest.fixture
def page(browser):
    pg = browser.new_page()
    dialogs: list[str] = []
    pg.on("dialog", lambda d: (dialogs.append(d.message), d.dismiss()))
    pg.dialogs = dialogs
    errors: list[str] = []
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.js_errors = errors
    yield pg
    pg.close()
