"""How sure a static pose's level is: the probability of the published level, from the hold.

The error model (Uncertainty, the shipped CALIBRATION, sigmas, level_confidence, margins) lives
in services.geometry.uncertainty and the class and level probabilities of normally distributed
measures in schemas.rules; this module re-exports them, so the nisa API keeps its names.
"""

from __future__ import annotations

from schemas.rules import (
    MEASURES,
    SPREAD_OF,
    arms_class_probabilities,
    lean_open_probability,
    trunk_class_probabilities,
)
from services.geometry.uncertainty import (
    CALIBRATION,
    RAW,
    Uncertainty,
    level_confidence,
    level_probabilities,
    margins,
    sigmas,
)

__all__ = [
    "CALIBRATION",
    "MEASURES",
    "RAW",
    "SPREAD_OF",
    "Uncertainty",
    "arms_class_probabilities",
    "lean_open_probability",
    "level_confidence",
    "level_probabilities",
    "margins",
    "sigmas",
    "trunk_class_probabilities",
]
