"""`accessibot wizard --script FILE`: a scripted participant, so a whole interaction runs alone.

A script is JSON: a list of steps (or ``{"steps": [...], "step_timeout_s": ...}``)::

    [{"session_start": {"participant_id": "S01", "participant_name": "Alex",
                        "behaviour_type": "aware", "scenario_order": ["robot_tutor"]}},
     {"say": "hello robot", "after_s": 1.0},
     {"say": "fifteen degrees", "category": "positive"},
     {"silence": true},
     {"mark": "end of the logic questions"},
     {"stop": true}]

``{"link_word": true}`` answers the word-linking game with a word starting with the letter the
robot asked for ("... the letter g"). ``say`` answers ``after_s`` seconds after the robot's
previous utterance (the robot must have
spoken since the previous step, and been quiet for ``after_s``); ``silence`` says nothing and
waits for the robot's next action (the behaviour's 10 s no-response timeout fires). Every wait
is bounded by the step's ``timeout_s`` (default ``step_timeout_s``), so a script never hangs:
a step that times out is counted and the script goes on. Each line is also spoken with espeak-ng
onto ``sensor/audio`` when a ``speak`` function is given.

Parsing is pure; :class:`ScriptRunner` drives an :class:`~.hub.OperatorHub`.
"""

from __future__ import annotations

import json
import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from schemas.vocab import BehaviourType, Scenario, SpeechCategory
from services.behaviour.scenarios import registry

from .hub import OperatorHub
from .inputs import InputError
from .link_words import link_word

log = logging.getLogger(__name__)


class ScriptError(ValueError):
    """A script file that cannot be used (one line naming the file and the problem)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class SessionStart(_Strict):
    participant_id: str = Field(pattern=r"^[A-Za-z0-9_-]{1,64}$")
    participant_name: str = Field("", max_length=100)
    behaviour_type: BehaviourType
    scenario_order: list[Scenario] = Field(min_length=1, max_length=4)

    @field_validator("scenario_order")
    @classmethod
    def _registered(cls, v: list[str]) -> list[str]:
        return list(registry.check_order(v))


class Step(_Strict):
    """One step; exactly one of session_start, say, silence, mark, robot_say, stop."""

    session_start: SessionStart | None = None
    say: str | None = Field(None, max_length=2000)
    category: SpeechCategory | None = None
    link_word: bool = Field(
        False,
        description="word linking: answer with a word starting with the letter the robot asked for",
    )
    silence: bool = False
    mark: str | None = Field(None, max_length=2000)
    robot_say: str | None = Field(None, max_length=2000, description="operator's 'robot, say'")
    stop: bool = False
    after_s: float = Field(1.0, ge=0, le=120, description="pause after the robot's utterance")
    timeout_s: float | None = Field(None, gt=0, le=600)
    wait: bool = Field(True, description="wait for the robot to answer this step")
    note: str = ""

    @model_validator(mode="after")
    def _one_kind(self) -> "Step":
        says = self.say is not None or self.category is not None or self.link_word
        kinds = [
            self.session_start is not None,
            says,
            self.silence,
            self.mark is not None,
            self.robot_say is not None,
            self.stop,
        ]
        if sum(kinds) != 1:
            raise ValueError(
                "a step needs exactly one of session_start, say (or category, "
                "link_word), silence, mark, robot_say, stop"
            )
        return self

    @property
    def kind(self) -> str:
        if self.session_start is not None:
            return "session_start"
        if self.say is not None or self.category is not None or self.link_word:
            return "say"
        for name in ("silence", "stop"):
            if getattr(self, name):
                return name
        return "mark" if self.mark is not None else "robot_say"


class Script(_Strict):
    steps: list[Step] = Field(min_length=1)
    step_timeout_s: float = Field(20.0, gt=0, le=600)
    silence_timeout_s: float = Field(25.0, gt=0, le=600, description="wait after a silence")
    description: str = ""

    @model_validator(mode="after")
    def _framed(self) -> "Script":
        if self.steps[0].kind != "session_start":
            raise ValueError("the first step must be a session_start")
        if self.steps[-1].kind != "stop":
            raise ValueError("the last step must be a stop")
        return self


def parse_script(data: object, *, source: str = "script") -> Script:
    """Validate loaded JSON as a :class:`Script`; ScriptError names the bad step."""
    if isinstance(data, list):
        data = {"steps": data}
    try:
        return Script.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        loc = err.get("loc", ())
        where = (
            f"step {loc[1]}"
            if len(loc) > 1 and loc[0] == "steps"
            else ".".join(map(str, loc)) or "script"
        )
        detail = ".".join(map(str, loc[2:])) if len(loc) > 2 and loc[0] == "steps" else ""
        msg = str(err.get("msg", "")).replace("Value error, ", "")
        text = f"{source}: {where}{' ' + detail if detail else ''}: {msg}"
        # a key of the file may hold a line break: the message stays one line
        raise ScriptError(text.replace("\r", "\\r").replace("\n", "\\n")) from None


def load_script(path: str | Path) -> Script:
    """Read and validate a script file; ScriptError (one line) if missing or invalid."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ScriptError(f"script {path}: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ScriptError(f"script {path}: not UTF-8 text (byte {exc.start})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ScriptError(f"script {path}: not JSON: {exc.msg} at line {exc.lineno}") from None
    except RecursionError:
        raise ScriptError(f"script {path}: nested too deeply") from None
    return parse_script(data, source=f"script {path}")


@dataclass
class StepResult:
    index: int
    kind: str
    input_id: str | None = None
    status: str = "ok"  # ok | timeout | not_delivered | error
    detail: str = ""


@dataclass
class ScriptResult:
    steps: list[StepResult] = field(default_factory=list)
    stopped: bool = False

    @property
    def ok(self) -> bool:
        return not self.stopped and all(s.status == "ok" for s in self.steps)

    @property
    def timeouts(self) -> int:
        return sum(s.status == "timeout" for s in self.steps)


class ScriptRunner:
    """Plays a :class:`Script` through ``hub``, pacing itself on the robot's actions.

    speak: optional ``speak(text)`` (espeak-ng onto sensor/audio). sleep/monotonic: injected for
    tests. stop: an Event that ends the run early.
    """

    def __init__(
        self,
        hub: OperatorHub,
        script: Script,
        *,
        speak: Callable[[str], None] | None = None,
        stop: threading.Event | None = None,
        on_step: Callable[[StepResult], None] | None = None,
        wait_alive_s: float = 10.0,
    ) -> None:
        self.hub, self.script = hub, script
        self._speak = speak
        self._stop = stop or threading.Event()
        self._on_step = on_step
        self._wait_alive_s = wait_alive_s
        self._last_action_t = time.monotonic()
        self._used_words: set[str] = set()

    def _robot_spoke_since(self, count: int, timeout_s: float) -> bool:
        """Wait for a robot action numbered > count; True if one came."""
        action = self.hub.wait_for_action(count, timeout_s, self._stop)
        if action is not None:
            self._last_action_t = time.monotonic()
            return True
        return False

    def _settle(self, after_s: float, timeout_s: float) -> None:
        """Wait until the robot has been quiet for ``after_s`` (bounded by ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        while not self._stop.is_set():
            count = self.hub.action_count
            quiet_until = self._last_action_t + after_s
            now = time.monotonic()
            if now >= quiet_until or now >= deadline:
                return
            if self._robot_spoke_since(count, min(quiet_until, deadline) - now):
                continue  # the robot said more: wait again after its latest utterance

    def _wait_behaviour(self) -> bool:
        deadline = time.monotonic() + self._wait_alive_s
        while not self.hub.behaviour_alive():
            if time.monotonic() > deadline or self._stop.is_set():
                return False
            time.sleep(0.05)
        return True

    def run(self) -> ScriptResult:
        result = ScriptResult()
        if not self._wait_behaviour():
            log.warning("behaviour service not alive; script inputs will show as not delivered")
        awaiting = False  # the previous step expects an answer of the robot
        count_before = self.hub.action_count
        for i, step in enumerate(self.script.steps):
            if self._stop.is_set():
                result.stopped = True
                break
            kind = step.kind
            timeout = step.timeout_s or (
                self.script.silence_timeout_s if kind == "silence" else self.script.step_timeout_s
            )
            res = StepResult(i, kind)
            if awaiting and kind != "mark":
                # reply after the robot speaks: it must have answered the previous step
                if not self._robot_spoke_since(count_before, timeout):
                    res.status, res.detail = "timeout", "the robot did not answer the previous step"
                self._settle(step.after_s, timeout)
            if kind != "mark":
                count_before = self.hub.action_count
            if kind == "stop":
                # Speech and operator actions reach the behaviour on two keys, in no defined
                # order: the answers typed before must be handled (acknowledged) before the stop.
                self._wait_acks()
            try:
                res.input_id = self._execute(step)
            except InputError as exc:
                res.status, res.detail = "error", str(exc)
            rec = self.hub.tracker.get(res.input_id) if res.input_id else None
            if rec is not None and rec.status == "not_delivered":
                res.status, res.detail = "not_delivered", rec.reason
            if kind == "silence":
                # nothing is sent: the behaviour's no-response timeout must fire by itself
                if self._robot_spoke_since(count_before, timeout):
                    count_before = self.hub.action_count - 1  # the next step answers this prompt
                else:
                    res.status, res.detail = "timeout", f"no robot action within {timeout:g} s"
            if kind != "mark":
                awaiting = step.wait and kind in ("session_start", "say", "silence", "robot_say")
            if res.status != "ok":
                log.warning("script step %d (%s): %s: %s", i, kind, res.status, res.detail)
            else:
                log.info("script step %d (%s) done", i, kind)
            result.steps.append(res)
            if self._on_step:
                self._on_step(res)
        self._wait_acks()
        return result

    def _wait_acks(self) -> None:
        """Give the last inputs time to be acknowledged (or to time out) before leaving."""
        deadline = time.monotonic() + self.hub.tracker.timeout_s + 0.5
        while time.monotonic() < deadline and not self._stop.is_set():
            self.hub.tick()
            if not any(r.status == "pending" for r in self.hub.tracker.records()):
                return
            time.sleep(0.05)

    def _execute(self, step: Step) -> str | None:
        hub = self.hub
        kind = step.kind
        if kind == "session_start":
            s = step.session_start
            return hub.operator(
                "session_start",
                participant_id=s.participant_id,
                participant_name=s.participant_name,
                behaviour_type=s.behaviour_type,
                scenario_order=list(s.scenario_order),
            ).input_id
        if kind == "say":
            text = step.say or ""
            if step.link_word:
                said = [a.utterance for a in hub.actions if a.utterance]
                text = link_word(said, self._used_words)
                self._used_words.add(text)
            if self._speak and text:
                try:
                    self._speak(text)
                except Exception as exc:  # audio is a nicety; the input matters
                    log.warning("could not speak the line: %s", exc)
            return hub.speech(text, step.category).input_id
        if kind == "silence":
            return None
        if kind == "mark":
            return hub.operator("marker", text=step.mark).input_id
        if kind == "robot_say":
            return hub.operator("say", text=step.robot_say).input_id
        return hub.operator("stop").input_id
