"""Shared helpers of the behaviour tests: a controller on tmp_path and a scripted participant."""

from __future__ import annotations

from pathlib import Path

from services.behaviour.controller import BehaviourController
from services.behaviour.engine import EngineConfig
from services.behaviour.events import FakeClock, LevelEvent, OperatorEvent, SpeechEvent
from services.behaviour.scenarios.tutor import LOGIC_QUESTIONS

#: Words the scripted participant may say in the linking game (a list of its own, not ours).
PARTICIPANT_WORDS = (
    "apple banana cherry dinosaur eagle feather guitar helmet igloo jacket "
    "kangaroo lemon mountain nest orange pencil queen rabbit snake tiger "
    "umbrella violin window xray yellow zebra ant bear cat dog egg fish goat "
    "hat ink jam kite lamp moon nut owl pig quilt rat sun toy urn van wolf yak "
    "zoo arrow bottle candle drum engine flag gate house iron juice key leaf "
    "map needle oven piano quiz river stone table unicorn vase wheel yarn "
    "zipper axe boat coin door ear fork glove horn island jelly knife lion "
    "milk nose onion pear ring sock train uncle voice water yoyo"
).split()


def make_controller(
    tmp_path: Path, *, clock: FakeClock | None = None, **config
) -> BehaviourController:
    """A controller logging into ``tmp_path / 'logs'`` with an injected fake clock."""
    return BehaviourController(
        tmp_path / "logs", clock=clock or FakeClock(), config=EngineConfig(**config)
    )


class Driver:
    """Sends events to a controller with increasing times and unique input ids."""

    def __init__(self, controller: BehaviourController) -> None:
        self.c = controller
        self.n = 0
        self.actions: list = []

    @property
    def clock(self) -> FakeClock:
        return self.c.clock

    def _id(self, prefix: str) -> str:
        self.n += 1
        return f"{prefix}{self.n}"

    def start(
        self,
        pid: str = "P01",
        *,
        behaviour_type: str = "aware",
        order: tuple[str, ...] = ("robot_tutor", "restaurant_finder"),
        name: str = "Anna",
        input_id: str | None = None,
    ) -> list:
        return self._out(
            self.c.handle(
                OperatorEvent(
                    self.clock.advance(1.0),
                    input_id or self._id("op"),
                    "session_start",
                    participant_id=pid,
                    participant_name=name,
                    behaviour_type=behaviour_type,
                    scenario_order=order,
                )
            )
        )

    def op(self, action: str, **kw) -> list:
        iid = kw.pop("input_id", None) or self._id("op")
        return self._out(self.c.handle(OperatorEvent(self.clock.advance(1.0), iid, action, **kw)))

    def say(
        self, transcript: str, category: str | None = None, input_id: str | None = None
    ) -> list:
        return self._out(
            self.c.handle(
                SpeechEvent(
                    self.clock.advance(1.0), input_id or self._id("s"), transcript, category
                )
            )
        )

    def level(self, level: str, method: str = "multimodal") -> list:
        return self._out(self.c.handle(LevelEvent(self.clock.advance(0.5), level, method)))

    def silence(self) -> list:
        """Let the no-response timeout fire (advance the fake clock past the deadline)."""
        deadline = self.c.engine.deadline
        assert deadline is not None, "no response awaited"
        self.clock.t = deadline + 0.01
        return self._out(self.c.tick())

    def _out(self, actions: list) -> list:
        self.actions.extend(actions)
        return actions

    @property
    def scenario(self):
        s = self.c.engine.s
        return s.scenario if s else None


def correct_answer(scenario) -> str:
    """What a participant who always answers well says in the scenario's current stage."""
    stage = scenario.stage
    if scenario.name == "robot_tutor":
        if stage == "greeting":
            return "yes, I am ready"
        if stage == "double_letter":
            return "apples and oranges"
        if stage == "logic":
            q = LOGIC_QUESTIONS[scenario.round]
            return f"{q.answers[0]:g}"
        if stage == "word_link":
            need = scenario.required
            for w in PARTICIPANT_WORDS:
                if (need is None or w[0] == need) and w not in scenario.used_words:
                    return w
            return (need or "a") + "zzword"
    else:
        return {
            "greeting": "yes",
            "food": "italian food please",
            "area": "downtown",
            "price": "cheap",
            "suggest": "yes",
            "directions": "yes please",
        }[stage]
    raise AssertionError(f"no answer for {scenario.name}/{stage}")


def run_to_end(d: Driver, *, limit: int = 200) -> None:
    """Answer correctly until the session is finished."""
    for _ in range(limit):
        if d.c.engine.s is None or d.c.engine.s.status != "running":
            return
        d.say(correct_answer(d.scenario))
    raise AssertionError("session did not finish")
