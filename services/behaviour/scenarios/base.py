"""A scenario as a declarative state machine over stages (``transitions`` library).

Each stage is asked as a question with rounds and tries: a positive response completes a round,
a negative response or no response costs a try and gets help or an offer to repeat, and after
``max_tries`` the robot gives the answer itself (``give_up``) and the round counts as done, so no
machine can get stuck. When a stage's rounds are done the machine moves to the next stage; a
final stage ends the scenario. The table of transitions is data (:meth:`Scenario.transition_table`)
and is drawn by ``python -m services.behaviour.diagrams``.

Subclasses provide the content through hooks (``prompt``, ``judge``, ``on_positive``,
``on_negative``, ``on_give_up``, ``subject``) and never touch the machine; all randomness comes
from the ``rng`` passed in, so a scenario is a deterministic function of its judged inputs.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from typing import Any, ClassVar

from transitions import Machine

from ..responses import Judgement


@dataclass(frozen=True)
class StageSpec:
    """A stage: ``rounds`` to complete (0 for the final stage), ``max_tries`` per round,
    ``give_up_to`` the stage after a give-up that ends the stage (default: the next stage)."""

    name: str
    rounds: int = 1
    max_tries: int = 3
    give_up_to: str | None = None

    @property
    def final(self) -> bool:
        return self.rounds == 0


@dataclass(frozen=True)
class Turn:
    """The scenario's part of the robot's answer to one judged input.

    ``response``: the table column (positive/negative/no_response). ``ack``/``help``/``subject``
    fill the row's template; ``follow`` comes after it (next prompt or the question again).
    ``finished``: the scenario reached its final stage; ``closing`` is its last remark.
    """

    response: str
    ack: str = ""
    help: str = ""
    subject: str = "the question"
    follow: str = ""
    finished: bool = False
    closing: str = ""
    gave_up: bool = False


class Scenario:
    """Base of the robot tutor and restaurant finder scenarios (the ``transitions`` model).

    Parameters
    ----------
    rng : random.Random
        Source of every random choice (word, restaurant, phrase).
    rounds : int
        Rounds of each multi-round stage (games, questions), keyword-only, >= 1.
    max_tries : int
        Negative responses or no responses per round before the robot moves on, >= 1.
    """

    name: ClassVar[str] = ""
    TRIGGERS: ClassVar[tuple[str, ...]] = ("positive", "negative", "no_response", "give_up")

    def __init__(self, *, rng: random.Random, rounds: int = 3, max_tries: int = 3) -> None:
        if rounds < 1:
            raise ValueError(f"rounds must be >= 1, got {rounds}")
        if max_tries < 1:
            raise ValueError(f"max_tries must be >= 1, got {max_tries}")
        self.rng = rng
        self.rounds_param = rounds
        self.max_tries_param = max_tries
        self.specs = {s.name: s for s in self.stages()}
        self.round = 0
        self.tries = 0
        self.exhausted = False
        self.state: str = ""
        self.machine = Machine(
            model=self,
            states=list(self.specs),
            transitions=self.transition_table(),
            initial=self.stages()[0].name,
            auto_transitions=False,
            ignore_invalid_triggers=False,
        )

    # --- the declarative part -------------------------------------------------------------

    def stages(self) -> tuple[StageSpec, ...]:
        """Stages in order; the last one is final (rounds 0)."""
        raise NotImplementedError

    def transition_table(self) -> list[dict[str, Any]]:
        """Transitions of every stage, in the order ``transitions`` tries them."""
        specs = self.stages()
        rows: list[dict[str, Any]] = []
        for i, st in enumerate(specs):
            if st.final:
                continue
            nxt = specs[i + 1].name
            more = st.rounds > 1  # a one-round stage never loops on a completed round
            rows += (
                [
                    {
                        "trigger": "positive",
                        "source": st.name,
                        "dest": st.name,
                        "conditions": "rounds_left",
                    }
                ]
                if more
                else []
            )
            rows += [
                {"trigger": "positive", "source": st.name, "dest": nxt},
                # help or an offer to repeat; the try is counted before the trigger is chosen
                {"trigger": "negative", "source": st.name, "dest": st.name},
                {"trigger": "no_response", "source": st.name, "dest": st.name},
            ]
            rows += (
                [
                    {
                        "trigger": "give_up",
                        "source": st.name,
                        "dest": st.name,
                        "conditions": "rounds_left",
                    }
                ]
                if more
                else []
            )
            rows += [{"trigger": "give_up", "source": st.name, "dest": st.give_up_to or nxt}]
        return rows

    def rounds_left(self) -> bool:
        """Condition: the current stage has rounds to go (``round`` already counts this one)."""
        return self.round < self.specs[self.state].rounds

    # --- hooks for subclasses -------------------------------------------------------------

    def intro(self, name: str) -> str:
        """What the robot says about itself and the scenario after the greeting."""
        raise NotImplementedError

    def joke(self) -> str:
        """The aware robot's joke (punchline last)."""
        raise NotImplementedError

    def prompt(self) -> str:
        """The question of the current stage and round."""
        raise NotImplementedError

    def enter(self) -> str:
        """Said when a stage starts (rules), before its first prompt."""
        return ""

    def judge(self, transcript: str) -> Judgement:
        """Automatic judgement of ``transcript`` in the current stage."""
        raise NotImplementedError

    def on_positive(self, j: Judgement) -> str:
        """Use the positive response; return the acknowledgement."""
        raise NotImplementedError

    def on_negative(self, j: Judgement) -> str:
        """Return the help after a negative response (may set ``exhausted``)."""
        raise NotImplementedError

    def on_give_up(self, j: Judgement) -> str:
        """Return what the robot says when it moves on after ``max_tries``."""
        raise NotImplementedError

    def subject(self) -> str:
        """What the robot offers to repeat ("the question", "the rules")."""
        return "the question"

    def closing(self) -> str:
        """Last remark of the scenario (before goodbye)."""
        return ""

    # --- the flow -------------------------------------------------------------------------

    @property
    def finished(self) -> bool:
        return self.specs[self.state].final

    @property
    def stage(self) -> str:
        return self.state

    def opening(self) -> str:
        """The first stage's rules and prompt."""
        return f"{self.enter()} {self.prompt()}".strip()

    def respond(self, j: Judgement) -> Turn:
        """Advance the machine with judged input ``j`` (positive/negative/no_response)."""
        if self.finished:
            raise ValueError("scenario already finished")
        if j.response not in ("positive", "negative", "no_response"):
            raise ValueError(f"response {j.response!r} is not positive/negative/no_response")
        spec = self.specs[self.state]
        before = self.state
        ack = help_ = ""
        gave_up = False
        if j.response == "positive":
            ack = self.on_positive(j)
            self.round += 1
            self.tries = 0
            trigger = "positive"
        else:
            self.tries += 1
            if j.response == "negative":
                help_ = self.on_negative(j)
            if self.tries >= spec.max_tries or self.exhausted:
                gave_up = True
                give = self.on_give_up(j)
                help_ = f"{help_} {give}".strip() if j.response == "negative" else give
                self.round += 1
                self.tries = 0
                self.exhausted = False
                trigger = "give_up"
            else:
                trigger = j.response
        subject = self.subject()
        self.trigger(trigger)
        if self.state != before:
            self.round = 0
            self.tries = 0
            self.exhausted = False
            if self.finished:
                return Turn(j.response, ack, help_, subject, "", True, self.closing(), gave_up)
            follow = f"{self.enter()} {self.prompt()}"
        elif trigger in ("positive", "give_up"):
            follow = self.prompt()
        elif j.response == "negative":
            follow = self.retry_prompt()
        else:
            follow = self.prompt()
        if gave_up and j.response == "no_response":
            follow = f"{help_} {follow}"
            help_ = ""
        return Turn(j.response, ack, help_, subject, follow.strip(), False, "", gave_up)

    def retry_prompt(self) -> str:
        """Said after help, before the next try (default: nothing; the help asks again)."""
        return ""
