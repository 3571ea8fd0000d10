"""What a static pose's model reads: its Table I measures, the (level, finer) the nisa service
applies to them, and that level's probability from the hold's spread. Pure; no bus."""

from __future__ import annotations

import numpy as np

from schemas.rules import level_of
from services.geometry.measures import pose_components
from services.geometry.uncertainty import level_confidence

from .ellipsoids import Ellipsoid
from .hold_spread import HoldSpread


def model_components(parts: dict[str, Ellipsoid], down: np.ndarray):
    """The Table I measures of a model (geometry.measures.pose_components), or None when its
    ellipsoids give none."""
    try:
        return pose_components(parts, gravity=down)
    except ValueError:
        return None


def level_confidence_of(
    components, level: tuple[str, int] | None, spread: HoldSpread
) -> float | None:
    """Probability of the level a model reads, or None when it reads none."""
    if components is None or level is None:
        return None
    return level_confidence(components.as_dict(), level[0], spread.as_dict())


def model_reading(
    parts: dict[str, Ellipsoid], down: np.ndarray, spread: HoldSpread
) -> tuple[tuple[str, int] | None, float | None]:
    """(level, finer) of a model by the rules the nisa service applies and its probability
    (None, None when its ellipsoids give no Table I measures); the measures are taken once."""
    components = model_components(parts, down)
    level = None if components is None else level_of(*components.classes())
    return level, level_confidence_of(components, level, spread)
