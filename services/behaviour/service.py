"""The behaviour service: speech, operator actions and levels in; robot actions and state out.

Reads  wizard/speech (SpeechInput), wizard/operator (OperatorAction),
       nisa/level (AccessibilityLevel, latched)
Writes behaviour/action (RobotAction), behaviour/state (InteractionState, latched; published
       after every input, its ``last_input_id`` acknowledges the input to the wizard)
Files  <log_dir>/<participant_id>.jsonl session logs (this service is their only writer) and
       <log_dir>/_service.jsonl for inputs outside a session.

Settings (``--flag``, ``ACCESSIBOT_BEHAVIOUR_<FIELD>``, or ``[behaviour]`` in a config file):
log_dir (default <state_dir>/behaviour, services/runtime/state.py), behaviour_type (default
when session_start names none), scenario_order, restaurants (MultiWOZ-schema file; default the
shipped Ashbury data), timeout_s (no-response timeout),
rounds, max_tries, max_suggestions, level_methods, tick_period_s, tts (espeak-ng on/off),
console (print each action), resume (rebuild an unfinished session from its log at start), seed.

Health counters: actions, inputs, utterances_spoken, tts_failures, disk_free_bytes (log_dir).
All logic lives in controller.py / engine.py; this module only wires the bus to it.
"""

from __future__ import annotations

import shutil
import threading
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from schemas import topics
from schemas.interaction import OperatorAction, RobotAction, SpeechInput
from schemas.nisa import AccessibilityLevel
from schemas.vocab import Method, Scenario
from services.runtime import Service, ServiceSettings, run_service
from services.runtime.state import state_dir

from .controller import BehaviourController
from .engine import EngineConfig
from .restaurants import RESTAURANTS_FILE, load_restaurants
from .robot import Robot
from .scenarios import registry


class BehaviourSettings(ServiceSettings):
    """Settings of the behaviour service."""

    log_dir: Path | None = Field(
        None, description="session log directory (default <state_dir>/behaviour)"
    )
    behaviour_type: Literal["non_aware", "aware"] = Field(
        "aware", description="behaviour type when session_start names none"
    )
    scenario_order: list[Scenario] = Field(
        default_factory=lambda: list(registry.study_scenarios()),
        description="scenario order when session_start names none (registered scenarios)",
    )
    restaurants: Path | None = Field(None, description="restaurants JSON (MultiWOZ schema)")
    timeout_s: float = Field(10.0, gt=0, le=600, description="no-response timeout, s")
    rounds: int = Field(3, ge=1, le=20, description="rounds per game / number of questions")
    max_tries: int = Field(3, ge=1, le=10, description="tries per round before moving on")
    max_suggestions: int = Field(6, ge=1, le=50, description="restaurant suggestions at most")
    level_methods: list[Method] = Field(
        default_factory=lambda: ["multimodal"],
        description="accessibility methods whose levels count",
    )
    tick_period_s: float = Field(0.2, gt=0, le=5, description="timeout check period, s")
    tts: bool = Field(True, description="speak with espeak-ng (text-only when absent)")
    console: bool = Field(True, description="print one line per robot action")
    resume: bool = Field(True, description="resume an unfinished session from its log")
    seed: int = Field(0, description="seed of every random choice (with the participant id)")

    @field_validator("scenario_order")
    @classmethod
    def _scenario_order(cls, v: list[str]) -> list[str]:
        return list(registry.check_order(v))

    @field_validator("restaurants")
    @classmethod
    def _restaurants(cls, v: Path | None) -> Path | None:
        load_restaurants(v or RESTAURANTS_FILE)  # a bad file fails here, with its entry named
        return v


class BehaviourService(Service):
    name = "behaviour"
    Settings = BehaviourSettings

    def setup(self) -> None:
        s: BehaviourSettings = self.settings
        self._lock = threading.Lock()
        config = EngineConfig(
            timeout_s=s.timeout_s,
            rounds=s.rounds,
            max_tries=s.max_tries,
            max_suggestions=s.max_suggestions,
            level_methods=tuple(s.level_methods),
            behaviour_type=s.behaviour_type,
            scenario_order=tuple(s.scenario_order),
            seed=s.seed,
        )
        log_dir = s.log_dir or state_dir(s.state_dir) / "behaviour"
        self.core = BehaviourController(
            log_dir, config=config, restaurants_file=s.restaurants or RESTAURANTS_FILE
        )
        self.robot = Robot(tts=s.tts, console=s.console) if (s.tts or s.console) else None
        self.action_pub = self.bus.publisher(topics.ROBOT_ACTION)
        self.state_pub = self.bus.publisher(topics.INTERACTION_STATE)
        # resume from the log before any input can reach the fresh engine
        self._publish(self.core.resume_latest() if s.resume else [])
        self.bus.subscribe(topics.SPEECH, self.on_speech)
        self.bus.subscribe(topics.OPERATOR, self.on_operator)
        self.bus.subscribe(topics.LEVEL, self.on_level, latest=False)
        self.every(s.tick_period_s, self.on_tick, name="tick")

    # Callbacks run on one thread per subscription (plus the tick timer): the lock keeps
    # handling and publishing of one input together, so actions go out in the logged order.
    def on_speech(self, msg: SpeechInput) -> None:
        self.health.increment("inputs")
        with self._lock:
            self._publish(self.core.on_speech(msg))

    def on_operator(self, msg: OperatorAction) -> None:
        self.health.increment("inputs")
        with self._lock:
            self._publish(self.core.on_operator(msg))

    def on_level(self, msg: AccessibilityLevel) -> None:
        with self._lock:
            self._publish(self.core.on_level(msg))

    def on_tick(self) -> None:
        with self._lock:
            actions = self.core.tick()
            if actions:
                self._publish(actions)
        voice = self.robot.voice if self.robot is not None else None
        if voice is not None:
            self.health.set_counter("utterances_spoken", voice.spoken)
            self.health.set_counter("tts_failures", voice.failed)
        try:
            self.health.set_counter("disk_free_bytes", shutil.disk_usage(self.core.log_dir).free)
        except OSError:
            pass

    def _publish(self, actions: list[RobotAction]) -> None:
        for a in actions:
            self.action_pub.put(a)
            self.health.increment("actions")
            if self.robot is not None:
                self.robot(a)
        self.state_pub.put(self.core.state())

    def teardown(self) -> None:
        if getattr(self, "robot", None) is not None:
            self.robot.close()
        if getattr(self, "core", None) is not None:
            self.core.close()


def main(argv: list[str] | None = None) -> int:
    return run_service(BehaviourService, argv)
