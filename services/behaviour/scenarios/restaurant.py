"""Robot restaurant finder (paper V.B.2): greeting, food, area, price, suggestion, directions.

Gathering asks for food type, area and price range; "I don't mind" is usable information (no
constraint). A decline of a suggestion is a negative response answered with an alternative;
after ``max_suggestions`` suggestions, or when every restaurant was declined, the robot gives up
politely and says goodbye. When nothing fits the constraints the robot relaxes them (price, then
area, then food) and says so. Directions are spoken from the robot's position (the town centre).
"""

from __future__ import annotations

import random
from pathlib import Path

from ..preferences import ANY, judge_preference, parse_area, parse_food, parse_price
from ..responses import Judgement, judge_yes_no, parse_yes_no
from ..restaurants import (
    Constraints,
    Restaurant,
    RestaurantFinder,
    centre_of,
    directions,
    load_restaurants,
)
from .base import Scenario, StageSpec
from .registry import ScenarioContext, ScenarioSpec

_GATHER = ("food", "area", "price")


class RestaurantScenario(Scenario):
    """The restaurant finder over ``restaurants`` (MultiWOZ schema)."""

    name = "restaurant_finder"

    def __init__(
        self,
        *,
        rng: random.Random,
        restaurants: tuple[Restaurant, ...],
        rounds: int = 3,
        max_tries: int = 3,
        max_suggestions: int = 6,
        here: tuple[float, float] | None = None,
    ) -> None:
        if max_suggestions < 1:
            raise ValueError(f"max_suggestions must be >= 1, got {max_suggestions}")
        self.finder = RestaurantFinder(restaurants, rng=rng)
        self.here = here or centre_of(restaurants)
        self.max_suggestions = max_suggestions
        self.prefs: dict[str, object] = {}  # food/area/price -> value or ANY
        self.offered: object | None = None  # the robot's own offer after a negative
        self.current: Restaurant | None = None  # restaurant being suggested / chosen
        self.chosen: Restaurant | None = None
        self._dropped: list[str] = []  # constraints relaxed so far (said once each)
        self._fresh = False  # the last help was a new suggestion
        super().__init__(rng=rng, rounds=rounds, max_tries=max_tries)

    def stages(self) -> tuple[StageSpec, ...]:
        t = self.max_tries_param
        return (
            StageSpec("greeting", 1, t),
            StageSpec("food", 1, t),
            StageSpec("area", 1, t),
            StageSpec("price", 1, t),
            StageSpec("suggest", 1, max(self.max_suggestions, t), give_up_to="goodbye"),
            StageSpec("directions", 1, t),
            StageSpec("goodbye", 0),
        )

    # --- framing --------------------------------------------------------------------------

    def intro(self, name: str) -> str:
        return (
            "I am Brian. I will help you find a restaurant for dinner tonight. I will ask "
            "you about the food you like, the area and the price, and then suggest a place."
        )

    def joke(self) -> str:
        return "But first, a joke. Why did the tomato blush? Because it saw the salad dressing!"

    def closing(self) -> str:
        if self.chosen is not None:
            return f"Enjoy your dinner at {self.chosen.title}!"
        return "I am sorry we could not find a restaurant for you today."

    def subject(self) -> str:
        return {
            "greeting": "what I said",
            "suggest": "my suggestion",
            "directions": "the question",
        }.get(self.state, "the question")

    # --- stages ---------------------------------------------------------------------------

    def enter(self) -> str:
        self.offered = None
        if self.state == "suggest":
            return self._new_suggestion(first=True)
        return ""

    def prompt(self) -> str:
        s = self.state
        if s == "greeting":
            return "Shall we start?"
        if s == "food":
            return "What type of food would you like to eat?"
        if s == "area":
            return "Which area of town would you like: the centre, north, south, east or west?"
        if s == "price":
            return "And what price range would you like: cheap, moderate or expensive?"
        if s == "suggest":
            return "Would you like to go there?" if self.current else ""
        if s == "directions":
            return f"Would you like directions to {self.chosen.title}?"
        return ""

    def judge(self, transcript: str) -> Judgement:
        s = self.state
        if s in _GATHER and self.offered is not None and parse_yes_no(transcript) is True:
            return Judgement("positive", self.offered, "accepted the robot's offer")
        if s == "greeting":
            no = parse_yes_no(transcript) is False
            return Judgement("negative" if no else "positive", not no)
        if s == "food":
            return judge_preference(transcript, lambda t: parse_food(t, self.finder.foods))
        if s == "area":
            return judge_preference(transcript, parse_area)
        if s == "price":
            return judge_preference(transcript, parse_price)
        if s == "suggest":  # a decline is a negative response, answered with an alternative
            yes = parse_yes_no(transcript)
            return Judgement(
                "positive" if yes else "negative",
                yes,
                {True: "accepted", False: "declined", None: "unclear"}[yes],
            )
        if s == "directions":  # yes and no are both usable answers
            return judge_yes_no(transcript)
        raise ValueError(f"no judgement in stage {self.state!r}")

    def on_positive(self, j: Judgement) -> str:
        s = self.state
        if s == "greeting":
            return "Let's begin."
        if s in _GATHER:
            value = j.value if j.value is not None else ANY
            self.prefs[s] = value
            return _confirm(s, value)
        if s == "suggest":
            self.chosen = self.current
            return f"{self.chosen.title} it is!"
        if s == "directions":
            if j.value is False:
                return "Okay, no directions then."
            return f"{directions(self.chosen, self.here)}"
        raise ValueError(f"no positive in stage {self.state!r}")

    def on_negative(self, j: Judgement) -> str:
        s = self.state
        self._fresh = False
        if s == "greeting":
            return "No problem, take your time. Tell me when you are ready."
        if s == "food":
            self.offered = (self.rng.choice(self.finder.foods),)
            return (
                f"I am not familiar with that type of food. How about "
                f"{self.offered[0].title()} food?"
            )
        if s == "area":
            self.offered = "centre"
            return "I am not familiar with that location. How about a place downtown?"
        if s == "price":
            self.offered = "moderate"
            return "I did not catch a price range. Would a moderate price be all right?"
        if s == "suggest":
            if j.value is False and self.current is not None:  # a decline: an alternative
                self.finder.decline(self.current)
                return self._new_suggestion(first=False)
            return (
                f"Please tell me yes or no: would you like to go to "
                f"{self.current.title if self.current else 'that restaurant'}?"
            )
        if s == "directions":
            return "Please tell me yes or no. Do you need directions to the restaurant?"
        raise ValueError(f"no negative in stage {self.state!r}")

    def retry_prompt(self) -> str:
        if self.state == "suggest" and self.current is not None and self._fresh:
            return "Would you like to go there?"
        return ""

    def on_give_up(self, j: Judgement) -> str:
        s = self.state
        if s in _GATHER:
            self.prefs[s] = ANY
            return {
                "food": "Let's not worry about the type of food for now.",
                "area": "Let's not worry about the area; I will look everywhere.",
                "price": "Let's not worry about the price.",
            }[s]
        if s == "greeting":
            return "Let's just begin."
        if s == "suggest":
            self.chosen = None
            return "I will stop suggesting restaurants for now."
        if s == "directions":
            way = directions(self.chosen, self.here)
            return f"Here are the directions in case you need them. {way}"
        raise ValueError(f"no give up in stage {self.state!r}")

    # --- suggestions ----------------------------------------------------------------------

    def constraints(self) -> Constraints:
        """The gathered preferences as search constraints (ANY = none)."""
        food = self.prefs.get("food", ANY)
        area = self.prefs.get("area", ANY)
        price = self.prefs.get("price", ANY)
        return Constraints(
            None if food == ANY else tuple(food),
            None if area == ANY else str(area),
            None if price == ANY else str(price),
        )

    def _new_suggestion(self, *, first: bool) -> str:
        asked = self.constraints()
        r, used, dropped = self.finder.suggest(asked)
        self.current = r
        if r is None:
            self.exhausted = True
            return "I am sorry, I have no other restaurants to suggest."
        self._fresh = True
        note = ""
        if dropped != self._dropped:
            self._dropped = list(dropped)
            what = {
                "price": "other price ranges",
                "area": "other areas",
                "food": "other types of food",
            }
            looked = " and ".join(what[d] for d in dropped)
            lead = "I could not find" if first else "I have no more suggestions for"
            note = f"{lead} {asked.describe()}, so I also looked at {looked}. "
        intro = f" {r.introduction}" if r.introduction else ""
        return (
            f"{note}How about {r.title}? It serves {r.food.title()} food in the {r.area}, at "
            f"{r.pricerange} prices.{intro}"
        )


def _confirm(stage: str, value: object) -> str:
    """The robot's confirmation of a preference (repeats what it understood)."""
    if value == ANY:
        return {
            "food": "Any type of food is fine.",
            "area": "Any area is fine.",
            "price": "Any price is fine.",
        }[stage]
    if stage == "food":
        return f"You would like {' or '.join(f.title() for f in value)} food."
    if stage == "area":
        return (
            "You would like a place downtown."
            if value == "centre"
            else f"You would like a place in the {value}."
        )
    return f"You would like {'an' if str(value)[0] in 'aeiou' else 'a'} {value} place."


# --- the registry's entry -------------------------------------------------------------------

#: A scripted participant's usable answer in each stage.
GOOD_ANSWERS = {
    "greeting": "yes",
    "food": "italian food please",
    "area": "downtown",
    "price": "cheap",
    "suggest": "yes",
    "directions": "yes please",
}


def good_answer(scenario: RestaurantScenario) -> str:
    """Usable information for the finder's current question (a scripted participant's)."""
    return GOOD_ANSWERS.get(scenario.stage, "yes")


def _make(ctx: ScenarioContext) -> RestaurantScenario:
    return RestaurantScenario(
        rng=ctx.rng,
        restaurants=ctx.data.get("restaurants") or load_restaurants(),
        rounds=ctx.rounds,
        max_tries=ctx.max_tries,
        max_suggestions=ctx.max_suggestions,
    )


SCENARIO = ScenarioSpec(
    name="restaurant_finder",
    title="Restaurant Finder",
    make=_make,
    aliases=("rrf", "restaurant"),
    categories={
        "positive": "usable information (a preference, a clear yes or no)",
        "negative": "unusable information, or declining the suggestion",
    },
    script=Path(__file__).resolve().parents[2] / "wizard" / "scripts" / "restaurant_finder.json",
    study_position=2,
    answer=good_answer,
)
