"""Messages of the interaction: the operator's inputs and the robot's outputs."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from .base import Message, WallTime
from .vocab import (
    BehaviourType,
    Face,
    Gesture,
    Level,
    OperatorActionKind,
    Scenario,
    SpeechCategory,
    Valence,
)

Id = str


class SpeechInput(Message):
    """What the participant said, as typed by the operator (or the scripted participant)."""

    kind: Literal["interaction.speech.v1"] = "interaction.speech.v1"
    input_id: Id = Field(min_length=1, max_length=64, description="unique; duplicates are ignored")
    transcript: str = Field("", max_length=2000, description="the participant's words")
    category: SpeechCategory | None = Field(None, description="operator's judgement, overrides")
    operator_id: str = Field("operator", max_length=64)
    sent_time_s: WallTime


class OperatorAction(Message):
    """A command of the operator (wizard -> behaviour); every one is logged by behaviour."""

    kind: Literal["interaction.operator_action.v1"] = "interaction.operator_action.v1"
    action_id: Id = Field(min_length=1, max_length=64)
    action: OperatorActionKind
    text: str | None = Field(None, max_length=2000, description="say: robot text; marker: note")
    participant_id: str | None = Field(
        None, max_length=64, pattern=r"^[A-Za-z0-9_-]+$", description="pseudonym (session_start)"
    )
    participant_name: str | None = Field(None, max_length=100, description="for the greeting")
    behaviour_type: BehaviourType | None = None
    scenario_order: list[Scenario] | None = Field(None, max_length=4)
    target_id: Id | None = Field(None, max_length=64, description="undo: the input to undo")
    operator_id: str = Field("operator", max_length=64)
    sent_time_s: WallTime

    @model_validator(mode="after")
    def _fields_for_action(self) -> "OperatorAction":
        if self.action == "session_start" and not self.participant_id:
            raise ValueError("session_start needs participant_id")
        if self.action == "say" and not (self.text and self.text.strip()):
            raise ValueError("say needs text")
        return self


class RobotAction(Message):
    """What the robot does now. This is the interface a real robot's driver subscribes to."""

    kind: Literal["interaction.robot_action.v1"] = "interaction.robot_action.v1"
    action_id: Id = Field(min_length=1, max_length=64)
    utterance: str = Field("", max_length=4000, description="text to speak; empty = silent")
    valence: Valence
    face: Face
    voice_rate_wpm: int = Field(ge=80, le=260, description="speech rate, words per minute")
    voice_pitch: int = Field(ge=0, le=99, description="espeak-ng pitch 0-99 (50 = neutral)")
    gestures: list[Gesture] = Field(default_factory=list, max_length=8)
    rule: str = Field(max_length=64, description="table row that fired, e.g. 'VII.IV.positive'")
    scenario: Scenario | None = None
    stage: str = Field("", max_length=64)
    in_reply_to: Id | None = Field(None, max_length=64, description="speech/operator input id")
    level: Level | None = Field(None, description="accessibility level the valence came from")
    silence: bool = Field(False, description="stop speaking and moving now (emergency stop)")
    time_s: WallTime


class InteractionState(Message):
    """Latched state of the interaction, for late joiners (wizard console, logger)."""

    kind: Literal["interaction.state.v1"] = "interaction.state.v1"
    status: Literal["idle", "running", "paused", "stopped", "emergency_stopped", "finished"]
    scenario: Scenario | None = None
    stage: str = Field("", max_length=64)
    behaviour_type: BehaviourType | None = None
    participant_id: str | None = Field(None, max_length=64)
    scenario_order: list[Scenario] = Field(default_factory=list, max_length=4)
    last_level: Level | None = None
    last_input_id: Id | None = None
    timeout_deadline_s: WallTime | None = Field(
        None,
        description="when the no-response timeout fires, on the clock of time_s; None "
        "while nothing is awaited (not running, or held)",
    )
    timeout_held: bool = Field(False, description="the operator holds the no-response timeout")
    time_s: WallTime
