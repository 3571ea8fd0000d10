"""Robot tutor (paper V.B.1): greeting, double-letter word game, logic questions, word linking.

Rounds: the double-letter game and the word-linking game have ``rounds`` participant turns each
(the robot answers every turn with its own pair or word); there are ``min(rounds, 3)`` logic
questions. Each round allows ``max_tries`` negative or missing responses; then the robot gives an
answer itself and goes on.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path

from ..responses import (
    Judgement,
    content_words,
    has_double_letter,
    judge_double_letter_pair,
    judge_number,
    parse_yes_no,
)
from ..words import WordLinker, load_words
from .base import Scenario, StageSpec
from .registry import ScenarioContext, ScenarioSpec


@dataclass(frozen=True)
class LogicQuestion:
    """A question with accepted numeric answers and/or phrases, a hint and the explanation."""

    text: str
    answers: tuple[float, ...]
    phrases: tuple[str, ...]
    hint: str
    explanation: str


LOGIC_QUESTIONS: tuple[LogicQuestion, ...] = (
    LogicQuestion(
        "What is the number of degrees between the hands of an analog clock pointing at 6:30?",
        (15.0,),
        (),
        "Please try to find how many degrees are between two numbers on a clock, and remember "
        "that at half past six the hour hand is halfway between six and seven.",
        "The answer is 15 degrees: two numbers on a clock are 30 degrees apart, and the hour "
        "hand is halfway between six and seven.",
    ),
    LogicQuestion(
        "How many months of the year have twenty-eight days?",
        (12.0,),
        ("all", "all of them", "every month", "every one", "each month", "all twelve"),
        "Think carefully: does any month have fewer than twenty-eight days?",
        "The answer is all twelve: every month has at least twenty-eight days.",
    ),
    LogicQuestion(
        "A farmer has seventeen sheep. All but nine of them run away. How many sheep are left?",
        (9.0,),
        (),
        "Listen to the words all but nine: how many sheep did not run away?",
        "The answer is nine: all but nine ran away, so nine are left.",
    ),
)

#: The robot's own turns in the double-letter game (one word of each has a double letter).
ROBOT_PAIRS: tuple[tuple[str, str], ...] = (
    ("coffee", "tea"),
    ("moon", "stars"),
    ("bee", "honey"),
    ("kitten", "puppy"),
    ("spoon", "fork"),
    ("summer", "winter"),
    ("letter", "stamp"),
    ("balloon", "party"),
    ("tree", "leaf"),
    ("sheep", "wool"),
    ("book", "library"),
    ("cheese", "crackers"),
    ("pillow", "blanket"),
    ("door", "key"),
    ("football", "goal"),
)


class RobotTutor(Scenario):
    """The robot tutor scenario; ``linker`` chooses the robot's words in the linking game."""

    name = "robot_tutor"

    def __init__(
        self, *, rng: random.Random, linker: WordLinker, rounds: int = 3, max_tries: int = 3
    ) -> None:
        self.linker = linker
        self.used_words: set[str] = set()  # word linking: said by anyone this session
        self.used_pairs: set[str] = set()  # double letter: words named by anyone
        self.required: str | None = None  # word linking: letter the next word starts with
        self.robot_word: str | None = None
        super().__init__(rng=rng, rounds=rounds, max_tries=max_tries)

    def stages(self) -> tuple[StageSpec, ...]:
        r, t = self.rounds_param, self.max_tries_param
        return (
            StageSpec("greeting", 1, t),
            StageSpec("double_letter", r, t),
            StageSpec("logic", min(r, len(LOGIC_QUESTIONS)), t),
            StageSpec("word_link", r, t),
            StageSpec("finished", 0),
        )

    # --- framing --------------------------------------------------------------------------

    def intro(self, name: str) -> str:
        return (
            "I am Brian, and today I will be your tutor. We will play some memory and logic "
            "games together: a double letter word game, some logic questions and a word "
            "linking game. I am here to motivate you, so let's have fun."
        )

    def joke(self) -> str:
        return (
            "Here is a joke before we start. Why was the math book sad? "
            "Because it had too many problems!"
        )

    def closing(self) -> str:
        return "All the games are finished."

    def subject(self) -> str:
        return {
            "greeting": "what I said",
            "double_letter": "the rules",
            "logic": "the question",
            "word_link": "the rules",
        }.get(self.state, "that")

    # --- stages ---------------------------------------------------------------------------

    def enter(self) -> str:
        if self.state == "double_letter":
            return (
                "The first game is the double letter word game. Think of two related words, "
                "where one of them has two identical letters in a row. For example: apples "
                "and oranges. Apples has a double p. We will take turns."
            )
        if self.state == "logic":
            return "Great. Now I will ask you some logic questions."
        if self.state == "word_link":
            self.required, self.robot_word = None, None
            return (
                "The last game is the word linking game. You say a word, and I answer with a "
                "word that starts with the last letter of your word. Then it is your turn "
                "again, with the last letter of my word."
            )
        return ""

    def prompt(self) -> str:
        if self.state == "greeting":
            return "Are you ready to start?"
        if self.state == "double_letter":
            return "Please tell me two related words, one of them with a double letter."
        if self.state == "logic":
            return f"Question {self.round + 1}: {LOGIC_QUESTIONS[self.round].text}"
        if self.state == "word_link":
            if self.required is None:
                return "Please say any word to start."
            return f"Your turn: please say a word that starts with the letter {self.required}."
        return ""

    def judge(self, transcript: str) -> Judgement:
        if self.state == "greeting":
            no = parse_yes_no(transcript) is False
            return Judgement("negative" if no else "positive", not no, "not ready" if no else "")
        if self.state == "double_letter":
            return judge_double_letter_pair(transcript)
        if self.state == "logic":
            q = LOGIC_QUESTIONS[self.round]
            return judge_number(transcript, q.answers, phrases=q.phrases)
        if self.state == "word_link":
            return self._judge_link(transcript)
        raise ValueError(f"no judgement in stage {self.state!r}")

    def _judge_link(self, transcript: str) -> Judgement:
        words = content_words(transcript)
        if not words:
            return Judgement("negative", None, "no word")
        word = words[-1]
        if len(word) < 2:
            return Judgement("negative", word, "too short")
        if self.required and word[0] != self.required:
            return Judgement("negative", word, "wrong letter")
        if word in self.used_words:
            return Judgement("negative", word, "already used")
        return Judgement("positive", word, "links")

    def on_positive(self, j: Judgement) -> str:
        if self.state == "greeting":
            return "Let's begin."
        if self.state == "double_letter":
            words = [w for w in (j.value or ()) if isinstance(w, str)]
            self.used_pairs.update(words)
            doubled = next((w for w in words if has_double_letter(w)), None)
            said = f" {doubled.capitalize()} has a double letter." if doubled else ""
            return f"Yes, that answer is correct.{said} {self._robot_pair()}"
        if self.state == "logic":
            return "Yes, that answer is correct."
        if self.state == "word_link":
            word = j.value if isinstance(j.value, str) and j.value else None
            if word:
                self.used_words.add(word)
            letter = word[-1] if word else (self.required or "a")
            return f"{(word or 'Your word').capitalize()}, good one. {self._robot_link(letter)}"
        raise ValueError(f"no positive in stage {self.state!r}")

    def on_negative(self, j: Judgement) -> str:
        if self.state == "greeting":
            return "No problem, take your time. Tell me when you are ready."
        if self.state == "double_letter":
            if j.reason == "needs two words":
                return "I need two related words, like apples and oranges. Please try again."
            return (
                "That answer is not correct: one word needs two identical letters in a row. "
                "Another example is apples but not oranges. Please try again."
            )
        if self.state == "logic":
            return f"That is incorrect. {LOGIC_QUESTIONS[self.round].hint}"
        if self.state == "word_link":
            need = self.required
            example = self.linker.example(need, self.used_words) if need else None
            like = f", like {example}" if example else ""
            if j.reason == "already used":
                return (
                    f"{j.value.capitalize()} was already used in this game. Please say "
                    f"another word starting with {need or 'any letter'}{like}."
                )
            if need:
                return f"Your word needs to start with the letter {need}{like}. Please try again."
            return "Please say just one word, for example apple."
        raise ValueError(f"no negative in stage {self.state!r}")

    def on_give_up(self, j: Judgement) -> str:
        if self.state == "greeting":
            return "Let's just begin, and you can join in whenever you like."
        if self.state == "double_letter":
            return f"Let's move on. {self._robot_pair()}"
        if self.state == "logic":
            return f"Let's move on. {LOGIC_QUESTIONS[self.round].explanation}"
        if self.state == "word_link":
            return f"Let's keep going. {self._robot_link(self.required or 'a')}"
        raise ValueError(f"no give up in stage {self.state!r}")

    # --- the robot's turns ----------------------------------------------------------------

    def _robot_pair(self) -> str:
        free = [p for p in ROBOT_PAIRS if not self.used_pairs & set(p)]
        a, b = self.rng.choice(free or list(ROBOT_PAIRS))
        self.used_pairs.update((a, b))
        return f"My turn: {a} and {b}."

    def _robot_link(self, letter: str) -> str:
        word = self.linker.choose(letter, self.used_words)
        if word is None:  # every word of that letter used: any unused word, said so
            for other in "aeiostrnlcmpbdfghw":
                word = self.linker.choose(other, self.used_words)
                if word:
                    break
            if word is None:
                self.required = "a"
                return "I have run out of words!"
            self.used_words.add(word)
            self.required = word[-1]
            return f"I cannot think of a new word starting with {letter}, so I will say {word}."
        self.used_words.add(word)
        self.robot_word = word
        self.required = word[-1]
        return f"My word is {word}."


# --- the registry's entry -------------------------------------------------------------------

#: Good answers of a scripted participant: pairs with a double letter, words to link.
ANSWER_PAIRS: tuple[tuple[str, str], ...] = (
    ("apples", "oranges"),
    ("carrots", "potatoes"),
    ("hammer", "nails"),
    ("happy", "sad"),
    ("glass", "water"),
    ("dinner", "lunch"),
    ("green", "blue"),
    ("pepper", "salt"),
    ("sunny", "rain"),
    ("coat", "boots"),
)
ANSWER_WORDS: tuple[str, ...] = tuple(
    (
        "apple anchor banana bridge candle castle dragon desert eagle engine forest feather "
        "garden guitar honey harbour island iron jungle jacket kettle kitten lemon ladder "
        "mountain mirror needle night orange ocean pencil planet queen quilt river rocket "
        "sugar silver tiger tomato umbrella uncle violin valley window whale xylophone xray "
        "yellow yacht zebra zipper arrow basket cloud dolphin echo fountain glove helmet igloo "
        "jewel kingdom lantern melon napkin owl pumpkin question ribbon spider tunnel unicorn "
        "velvet winter yogurt zero"
    ).split()
)


def good_answer(scenario: RobotTutor) -> str:
    """A right answer to the tutor's current question (a scripted participant's)."""
    stage = scenario.stage
    if stage == "greeting":
        return "yes, I am ready"
    if stage == "double_letter":
        for a, b in ANSWER_PAIRS:
            if a not in scenario.used_pairs and b not in scenario.used_pairs:
                return f"{a} and {b}"
        return "apples and oranges"
    if stage == "logic":
        return f"{LOGIC_QUESTIONS[scenario.round].answers[0]:g}"
    if stage == "word_link":
        need, used = scenario.required, scenario.used_words
        for w in ANSWER_WORDS:
            if (need is None or w[0] == need) and w not in used:
                return w
    return "yes"


def _make(ctx: ScenarioContext) -> RobotTutor:
    words = ctx.data.get("words") or load_words()
    return RobotTutor(
        rng=ctx.rng,
        linker=WordLinker(words, rng=ctx.rng),
        rounds=ctx.rounds,
        max_tries=ctx.max_tries,
    )


SCENARIO = ScenarioSpec(
    name="robot_tutor",
    title="Robot Tutor",
    make=_make,
    aliases=("rt", "tutor"),
    categories={
        "positive": "a correct answer",
        "negative": "an incorrect answer",
    },
    extra_gestures={"VII.IV.positive": ("clap",)},
    script=Path(__file__).resolve().parents[2] / "wizard" / "scripts" / "robot_tutor.json",
    study_position=1,
    answer=good_answer,
)
