"""Judging a participant's transcript as a positive, negative or no response (paper V.C).

Positive: a correct answer (robot tutor) or usable information (restaurant finder). Negative: an
incorrect answer or unusable information. No response: nothing within the timeout (the engine's
``tick``); a blank transcript (no letters or digits, or only fillers like "um") is not a response
at all and is ignored, so the timeout still runs. The operator's category, when sent, overrides
the automatic judgement (:func:`judge_with_category`).

Everything here is a pure function of the text: normalisation (case, punctuation, accents,
number words), and parsers for numbers, yes/no and double letters; the restaurant finder's
cuisines, areas and prices are parsed in :mod:`.preferences`.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass
from typing import Any, Callable, Iterable


@dataclass(frozen=True)
class Judgement:
    """``response`` in positive/negative/no_response/repeat; ``value`` is what was understood."""

    response: str
    value: Any = None
    reason: str = ""
    source: str = "auto"


# --- normalisation ------------------------------------------------------------------------

_FILLERS = {"um", "umm", "uh", "uhh", "er", "erm", "hmm", "hm", "mm", "ah", "oh"}


def normalise(text: str) -> str:
    """Lowercase, accents folded, punctuation to spaces (keeps ``:`` and ``.`` inside numbers)."""
    text = unicodedata.normalize("NFKD", text or "")
    text = "".join(c for c in text if not unicodedata.combining(c)).lower()
    text = text.replace("°", " degrees ").replace("’", "'").replace("-", " ")
    text = re.sub(r"(?<!\d)[.:](?!\d)|[.:](?=\D)|[^\w\s'.:]", " ", text)
    text = text.replace("'", "")
    return re.sub(r"\s+", " ", text).strip()


def tokens(text: str) -> list[str]:
    """Normalised whitespace tokens of ``text``."""
    return normalise(text).split()


def is_blank(text: str) -> bool:
    """True for text with no letters or digits, or only fillers ("um", "hmm")."""
    toks = [t for t in tokens(text) if re.search(r"[a-z0-9]", t)]
    return all(t in _FILLERS for t in toks)


def has_phrase(norm: str, phrases: Iterable[str]) -> str | None:
    """The first of ``phrases`` present in ``norm`` as whole words, or None."""
    padded = f" {norm} "
    for p in phrases:
        if f" {p} " in padded:
            return p
    return None


# --- numbers ------------------------------------------------------------------------------

_UNITS = {
    w: i
    for i, w in enumerate(
        "zero one two three four five six seven eight nine ten eleven twelve thirteen fourteen "
        "fifteen sixteen seventeen eighteen nineteen".split()
    )
}
_UNITS.update({"a dozen": 12, "dozen": 12, "none": 0, "nought": 0, "oh": 0})
_TENS = {
    w: 10 * (i + 2)
    for i, w in enumerate("twenty thirty forty fifty sixty seventy eighty ninety".split())
}
_SCALES = {"hundred": 100, "thousand": 1000}


def parse_numbers(text: str) -> list[float]:
    """Numbers in ``text``, digits or English words, in order of appearance.

    "fifteen degrees" -> [15]; "15°" -> [15]; "one hundred and five" -> [105];
    "6:30" -> [6, 30]; "twenty-five" -> [25].
    """
    out: list[float] = []
    cur: int | None = None
    total = 0

    def flush() -> None:
        nonlocal cur, total
        if cur is not None or total:
            out.append(float(total + (cur or 0)))
        cur, total = None, 0

    toks = tokens(text)
    i = 0
    while i < len(toks):
        tok = toks[i]
        if tok == "a" and i + 1 < len(toks) and toks[i + 1] == "dozen":
            tok, i = "a dozen", i + 1
        if re.fullmatch(r"\d+(\.\d+)?", tok):
            flush()
            out.append(float(tok))
        elif re.fullmatch(r"\d+:\d+", tok):
            flush()
            out.extend(float(p) for p in tok.split(":"))
        elif tok in _UNITS and tok != "oh":
            if cur is not None and cur % 10 == 0 and cur >= 20 and _UNITS[tok] < 10:
                cur += _UNITS[tok]
            else:
                if cur is not None:
                    flush()
                cur = _UNITS[tok]
        elif tok in _TENS:
            if cur is not None and cur % 100 != 0:
                flush()
            cur = (cur or 0) + _TENS[tok]
        elif tok in _SCALES and (cur is not None or total):
            scale = _SCALES[tok]
            if scale == 1000:
                total, cur = (total + (cur or 1)) * 1000, None
            else:
                cur = (cur or 1) * 100
        elif tok == "and" and (cur is not None and cur >= 100 or total):
            pass  # "one hundred and five"
        else:
            flush()
        i += 1
    flush()
    return out


def judge_number(text: str, accepted: Iterable[float], *, phrases: Iterable[str] = ()) -> Judgement:
    """Positive when the LAST number stated is accepted ("6:30 gives 15" -> 15), or when one of
    ``phrases`` ("all of them") is said; negative otherwise (value = the number heard or None)."""
    norm = normalise(text)
    hit = has_phrase(norm, phrases)
    if hit:
        return Judgement("positive", hit, "accepted phrase")
    nums = parse_numbers(text)
    if not nums:
        return Judgement("negative", None, "no number heard")
    ok = any(abs(nums[-1] - a) < 1e-9 for a in accepted)
    return Judgement(
        "positive" if ok else "negative",
        nums[-1],
        "correct" if ok else f"{nums[-1]:g} is not the answer",
    )


# --- yes / no and repeat requests ---------------------------------------------------------

_YES = (
    "yes please",
    "of course",
    "sounds good",
    "why not",
    "lets go",
    "lets do it",
    "go ahead",
    "i am ready",
    "im ready",
    "that one",
    "i would",
    "i do",
    "yes",
    "yeah",
    "yep",
    "yup",
    "sure",
    "ok",
    "okay",
    "alright",
    "fine",
    "please",
    "ready",
    "great",
    "absolutely",
    "definitely",
    "perfect",
    "good",
    "certainly",
    "lovely",
    "brilliant",
)
_NO = (
    "no thanks",
    "no thank you",
    "not really",
    "not yet",
    "rather not",
    "dont",
    "do not",
    "something else",
    "another one",
    "another",
    "different",
    "no",
    "nope",
    "nah",
    "never",
    "not",
    "wait",
)
_REPEAT = (
    "say that again",
    "say it again",
    "come again",
    "repeat that",
    "one more time",
    "didnt hear",
    "didnt catch",
    "did not hear",
    "did not catch",
    "repeat",
    "pardon",
    "again please",
    "sorry what",
    "what was that",
)


def parse_yes_no(text: str) -> bool | None:
    """True for yes, False for no, None when neither is said. "No" wins unless the yes phrase
    contains it ("why not")."""
    norm = normalise(text)
    yes = has_phrase(norm, _YES)
    if yes and " not" in f" {yes}":
        return True
    no = has_phrase(norm, _NO)
    if no:
        return False
    return True if yes else None


def is_repeat_request(text: str) -> bool:
    """True when the participant asks the robot to repeat itself."""
    norm = normalise(text)
    return bool(has_phrase(norm, _REPEAT)) or norm in {"what", "sorry", "huh", "eh"}


# --- words --------------------------------------------------------------------------------


def content_words(text: str) -> list[str]:
    """Alphabetic tokens of ``text`` without a few function words ("and", "the", "my")."""
    stop = {
        "and",
        "or",
        "the",
        "a",
        "an",
        "my",
        "i",
        "say",
        "pick",
        "choose",
        "words",
        "word",
        "is",
        "its",
        "it",
        "with",
        "of",
        "how",
        "about",
        "then",
        "um",
        "uh",
        "er",
        "erm",
        "like",
        "maybe",
        "think",
        "guess",
        "would",
        "be",
        "go",
        "lets",
        "ok",
        "okay",
    }
    return [t for t in tokens(text) if t.isalpha() and t not in stop and t not in _FILLERS]


def has_double_letter(word: str) -> bool:
    """True when ``word`` has two identical consecutive letters ("apples" -> True)."""
    w = normalise(word).replace(" ", "")
    return any(a == b and a.isalpha() for a, b in zip(w, w[1:], strict=False))


def judge_double_letter_pair(text: str) -> Judgement:
    """Positive when at least two words are named and one has a double letter. Whether the two
    words are related is the operator's call (their category overrides this judgement)."""
    words = content_words(text)
    doubles = [w for w in words if has_double_letter(w)]
    if len(words) < 2:
        return Judgement("negative", tuple(words), "needs two words")
    if not doubles:
        return Judgement("negative", tuple(words), "no word with a double letter")
    return Judgement("positive", tuple(words), f"double letter in {doubles[0]!r}")


def judge_yes_no(text: str) -> Judgement:
    """Positive with True/False for a clear yes or no, negative when neither was said."""
    value = parse_yes_no(text)
    if value is None:
        return Judgement("negative", None, "neither yes nor no")
    return Judgement("positive", value, "yes" if value else "no")


def judge_with_category(
    text: str, category: str | None, judge: Callable[[str], Judgement]
) -> Judgement:
    """Apply ``judge`` to ``text`` and let the operator's ``category`` override its response.

    The understood value is kept either way, so a forced positive still carries what was said.
    "repeat" (operator's or a spoken "say that again") asks the robot to repeat itself.
    """
    if category == "repeat" or (category is None and is_repeat_request(text)):
        return Judgement("repeat", None, "repeat requested", "operator" if category else "auto")
    if category == "no_response":
        return Judgement("no_response", None, "operator: no response", "operator")
    auto = judge(text)
    if category in ("positive", "negative"):
        return Judgement(
            category, auto.value, f"operator: {category} (auto: {auto.response})", "operator"
        )
    return auto
