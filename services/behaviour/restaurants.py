"""Restaurant data in the MultiWOZ restaurant schema, constraint search and spoken directions.

A file is a JSON list of objects with keys name, address, area (centre/north/south/east/west),
food, pricerange (cheap/moderate/expensive), postcode, phone (optional), location [lat, lon]
(degrees, WGS84), introduction (optional), id and type "restaurant"; other keys are ignored.
The shipped file (data/restaurants.json) describes the fictional town of Ashbury.
"""

from __future__ import annotations

import json
import math
import random
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Literal, Sequence

from pydantic import BaseModel, ConfigDict, Field, ValidationError

RESTAURANTS_FILE = Path(__file__).resolve().parent / "data" / "restaurants.json"


class RestaurantDataError(ValueError):
    """A restaurants file that cannot be used; the message names the file and the entry."""


class Restaurant(BaseModel):
    """One restaurant (MultiWOZ schema)."""

    model_config = ConfigDict(extra="ignore", frozen=True, coerce_numbers_to_str=True)

    name: str = Field(min_length=1)
    address: str = Field(min_length=1)
    area: Literal["centre", "north", "south", "east", "west"]
    food: str = Field(min_length=1)
    pricerange: Literal["cheap", "moderate", "expensive"]
    postcode: str = ""
    phone: str | None = None
    location: tuple[float, float] = Field(description="(latitude, longitude), degrees")
    introduction: str = ""
    id: str = Field(min_length=1)
    type: Literal["restaurant"] = "restaurant"

    @property
    def title(self) -> str:
        """Name as spoken/printed ("the golden lantern" -> "The Golden Lantern")."""
        return " ".join(w if w.isupper() else w.capitalize() for w in self.name.split())


@lru_cache(maxsize=8)
def load_restaurants(path: Path | str = RESTAURANTS_FILE) -> tuple[Restaurant, ...]:
    """Validated restaurants of ``path``; RestaurantDataError with a one-line message if bad."""
    path = Path(path)
    try:
        raw = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise RestaurantDataError(
            f"restaurants file {path}: cannot read ({exc.strerror})"
        ) from None
    except json.JSONDecodeError as exc:
        raise RestaurantDataError(
            f"restaurants file {path}: not JSON ({exc.msg}, line {exc.lineno})"
        ) from None
    if not isinstance(raw, list) or not raw:
        raise RestaurantDataError(f"restaurants file {path}: expected a non-empty JSON list")
    out = []
    for i, entry in enumerate(raw):
        label = entry.get("name") if isinstance(entry, dict) else None
        try:
            r = Restaurant.model_validate(entry)
        except ValidationError as exc:
            err = exc.errors()[0]
            where = ".".join(str(p) for p in err["loc"]) or "entry"
            raise RestaurantDataError(
                f"restaurants file {path}: entry {i} ({label!r}): {where}: {err['msg']}"
            ) from None
        lat, lon = r.location
        if not (-90 <= lat <= 90 and -180 <= lon <= 180):
            raise RestaurantDataError(
                f"restaurants file {path}: entry {i} ({label!r}): location "
                f"{r.location} is not [lat, lon] in degrees"
            )
        out.append(r)
    ids = [r.id for r in out]
    if len(set(ids)) != len(ids):
        dup = next(x for x in ids if ids.count(x) > 1)
        raise RestaurantDataError(f"restaurants file {path}: duplicate id {dup!r}")
    return tuple(out)


@dataclass(frozen=True)
class Constraints:
    """Preferences; None = no constraint. ``food`` is a set of acceptable cuisines."""

    food: tuple[str, ...] | None = None
    area: str | None = None
    price: str | None = None

    def matches(self, r: Restaurant) -> bool:
        return (
            (self.food is None or r.food in self.food)
            and (self.area is None or r.area == self.area)
            and (self.price is None or r.pricerange == self.price)
        )

    def relaxed(self) -> tuple["Constraints", str] | None:
        """One constraint dropped (price, then area, then food) and its name; None if none."""
        if self.price is not None:
            return Constraints(self.food, self.area, None), "price"
        if self.area is not None:
            return Constraints(self.food, None, self.price), "area"
        if self.food is not None:
            return Constraints(None, self.area, self.price), "food"
        return None

    def describe(self) -> str:
        """Spoken description: "a cheap Italian restaurant in the north"."""
        price = f"{self.price} " if self.price else ""
        food = f"{' or '.join(f.title() for f in self.food)} " if self.food else ""
        area = f" in the {self.area}" if self.area else ""
        art = "an" if (price or food or "restaurant")[0] in "aeiouAEIOU" else "a"
        return f"{art} {price}{food}restaurant{area}"


class RestaurantFinder:
    """Suggests restaurants that fit the constraints, in a seeded order, never twice.

    When nothing (left) fits, constraints are relaxed one at a time (price, area, food) and the
    relaxation is reported so that the robot can say so.
    """

    def __init__(self, restaurants: Sequence[Restaurant], *, rng: random.Random) -> None:
        if not restaurants:
            raise ValueError("restaurants must not be empty")
        self.restaurants = tuple(sorted(restaurants, key=lambda r: r.id))
        self.rng = rng
        self.declined: set[str] = set()

    @property
    def foods(self) -> tuple[str, ...]:
        return tuple(sorted({r.food for r in self.restaurants}))

    def candidates(self, c: Constraints) -> list[Restaurant]:
        """Matching restaurants not declined yet, shuffled with ``rng``."""
        found = [r for r in self.restaurants if c.matches(r) and r.id not in self.declined]
        self.rng.shuffle(found)
        return found

    def suggest(self, c: Constraints) -> tuple[Restaurant | None, Constraints, list[str]]:
        """Best suggestion for ``c``: (restaurant or None, constraints used, names dropped)."""
        dropped: list[str] = []
        while True:
            found = self.candidates(c)
            if found:
                return found[0], c, dropped
            step = c.relaxed()
            if step is None:
                return None, c, dropped
            c, what = step
            dropped.append(what)

    def decline(self, r: Restaurant) -> None:
        self.declined.add(r.id)


def centre_of(restaurants: Iterable[Restaurant]) -> tuple[float, float]:
    """Mean location of the centre-area restaurants (all if none): where the robot stands."""
    rs = list(restaurants)
    pts = [r.location for r in rs if r.area == "centre"] or [r.location for r in rs]
    return (sum(p[0] for p in pts) / len(pts), sum(p[1] for p in pts) / len(pts))


_COMPASS = (
    "north",
    "north-east",
    "east",
    "south-east",
    "south",
    "south-west",
    "west",
    "north-west",
)


def distance_bearing(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float]:
    """Great-circle distance (m) and initial bearing (deg clockwise from north) from a to b."""
    lat1, lon1, lat2, lon2 = map(math.radians, (*a, *b))
    dlat, dlon = lat2 - lat1, lon2 - lon1
    h = math.sin(dlat / 2) ** 2 + math.cos(lat1) * math.cos(lat2) * math.sin(dlon / 2) ** 2
    dist = 2 * 6_371_000.0 * math.asin(math.sqrt(min(1.0, h)))
    y = math.sin(dlon) * math.cos(lat2)
    x = math.cos(lat1) * math.sin(lat2) - math.sin(lat1) * math.cos(lat2) * math.cos(dlon)
    return dist, (math.degrees(math.atan2(y, x)) + 360.0) % 360.0


def directions(r: Restaurant, here: tuple[float, float], *, walk_m_per_min: float = 80.0) -> str:
    """Simple spoken directions from ``here`` (lat, lon) to ``r``."""
    dist, bearing = distance_bearing(here, r.location)
    where = f"{r.title} is at {r.address}, in the {r.area} of town"
    post = f", postcode {r.postcode.upper()}" if r.postcode else ""
    if dist < 150:
        return f"{where}{post}. It is just around the corner from here."
    heading = _COMPASS[int((bearing + 22.5) // 45) % 8]
    if dist < 1000:
        far = f"about {int(round(dist, -1))} metres"
    else:
        far = f"about {dist / 1000:.1f} kilometres"
    minutes = max(1, round(dist / walk_m_per_min))
    return (
        f"{where}{post}. From here, head {heading} for {far}. On foot that takes about "
        f"{minutes} minutes."
    )
