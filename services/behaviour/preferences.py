"""The restaurant finder's preferences in a transcript: cuisines, areas, price ranges.

Pure functions of the text over :func:`.responses.normalise`; a phrase like "I don't mind" is a
usable answer (:data:`ANY`, no constraint), nothing usable is None.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

from .responses import Judgement, has_phrase, normalise

#: Value of a preference the participant left open ("anywhere", "I don't mind").
ANY = "any"
PRICES: tuple[str, ...] = ("cheap", "moderate", "expensive")
AREAS: tuple[str, ...] = ("centre", "north", "south", "east", "west")

_ANY_PHRASES = (
    "dont mind",
    "do not mind",
    "dont care",
    "do not care",
    "no preference",
    "doesnt matter",
    "does not matter",
    "anything",
    "anywhere",
    "any",
    "whatever",
    "surprise me",
    "either",
    "you choose",
    "up to you",
)

#: Spoken phrase -> cuisines it stands for (intersected with the cuisines the data has).
FOOD_SYNONYMS: dict[str, tuple[str, ...]] = {
    "pizza": ("italian",),
    "pasta": ("italian",),
    "risotto": ("italian",),
    "noodles": ("chinese", "japanese", "thai", "vietnamese", "asian oriental"),
    "dim sum": ("chinese",),
    "cantonese": ("chinese",),
    "sushi": ("japanese",),
    "ramen": ("japanese",),
    "curry": ("indian", "thai"),
    "tandoori": ("indian",),
    "tacos": ("mexican",),
    "burritos": ("mexican",),
    "tapas": ("spanish",),
    "paella": ("spanish",),
    "kebab": ("turkish",),
    "kebabs": ("turkish",),
    "mezze": ("lebanese",),
    "falafel": ("lebanese",),
    "pho": ("vietnamese",),
    "barbecue": ("korean",),
    "bibimbap": ("korean",),
    "fish": ("seafood",),
    "fish and chips": ("british", "seafood"),
    "pub": ("british", "gastropub"),
    "english": ("british",),
    "burgers": ("north american", "american"),
    "burger": ("north american", "american"),
    "american": ("north american", "american"),
    "asian": ("chinese", "japanese", "thai", "vietnamese", "korean", "asian oriental"),
    "oriental": ("asian oriental", "chinese"),
    "european": ("european", "modern european"),
    "mediterranean": ("mediterranean", "greek", "spanish", "italian"),
}

_AREA_SYNONYMS: dict[str, str] = {
    "city centre": "centre",
    "city center": "centre",
    "town centre": "centre",
    "town center": "centre",
    "downtown": "centre",
    "centre": "centre",
    "center": "centre",
    "central": "centre",
    "middle": "centre",
    "north": "north",
    "northern": "north",
    "uptown": "north",
    "south": "south",
    "southern": "south",
    "east": "east",
    "eastern": "east",
    "west": "west",
    "western": "west",
}

_PRICE_SYNONYMS: dict[str, str] = {
    "not too expensive": "moderate",
    "not expensive": "cheap",
    "low cost": "cheap",
    "inexpensive": "cheap",
    "cheap": "cheap",
    "cheaper": "cheap",
    "budget": "cheap",
    "affordable": "cheap",
    "low price": "cheap",
    "bargain": "cheap",
    "mid range": "moderate",
    "midrange": "moderate",
    "moderate": "moderate",
    "moderately": "moderate",
    "medium": "moderate",
    "average": "moderate",
    "reasonable": "moderate",
    "reasonably": "moderate",
    "middle": "moderate",
    "expensive": "expensive",
    "pricey": "expensive",
    "fancy": "expensive",
    "upscale": "expensive",
    "high end": "expensive",
    "posh": "expensive",
    "fine dining": "expensive",
    "luxury": "expensive",
    "splurge": "expensive",
}


def _longest_first(d: Iterable[str]) -> list[str]:
    return sorted(d, key=lambda p: (-len(p), p))


def parse_food(text: str, known: Iterable[str]) -> tuple[str, ...] | str | None:
    """Cuisines the participant asked for, among ``known`` (the data's cuisines).

    Returns a tuple of known cuisines ("chinese food" -> ("chinese",); "asian" -> the Asian
    cuisines the data has), :data:`ANY` for no preference, or None when nothing usable was said.
    """
    norm = normalise(text)
    known = sorted(set(known))
    hit = has_phrase(norm, _longest_first(known))
    if hit:
        return (hit,)
    for phrase in _longest_first(FOOD_SYNONYMS):
        if has_phrase(norm, [phrase]):
            foods = tuple(f for f in FOOD_SYNONYMS[phrase] if f in known)
            if foods:
                return foods
    # plurals or adjectives the data spells differently ("thai's", "italians")
    for k in known:
        if has_phrase(norm, [k + "s", k + "n"]):
            return (k,)
    if has_phrase(norm, _ANY_PHRASES):
        return ANY
    return None


def parse_area(text: str) -> str | None:
    """One of :data:`AREAS` ("downtown" -> "centre"), :data:`ANY`, or None."""
    norm = normalise(text)
    hit = has_phrase(norm, _longest_first(_AREA_SYNONYMS))
    if hit:
        return _AREA_SYNONYMS[hit]
    return ANY if has_phrase(norm, _ANY_PHRASES) else None


def parse_price(text: str) -> str | None:
    """One of :data:`PRICES` ("budget" -> "cheap"), :data:`ANY`, or None."""
    norm = normalise(text)
    hit = has_phrase(norm, _longest_first(_PRICE_SYNONYMS))
    if hit:
        return _PRICE_SYNONYMS[hit]
    return ANY if has_phrase(norm, _ANY_PHRASES) else None


def judge_preference(text: str, parse: Callable[[str], Any]) -> Judgement:
    """Positive with the parsed preference, negative (value None) when nothing usable was said."""
    value = parse(text)
    if value is None:
        return Judgement("negative", None, "no usable preference")
    return Judgement("positive", value, "preference understood")
