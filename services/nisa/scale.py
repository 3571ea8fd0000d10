"""NISA position accessibility scale (paper Table III; spec: "Level and finer scale").

A static pose is the lower and upper trunk orientations (A/N/T), the trunk lean and the arm
orientation (A/N/T). The trunk pair and the lean's group pick the level (I least, IV most
accessible); the arm orientation picks one of the level's three finer-scale points (1..12).

The table and its functions live in schemas.rules; `nisa_level` is its `level_of` under the
name the nisa API has always had.
"""

from __future__ import annotations

from schemas.rules import FINER_RANGE, LEVEL_OF_FINER, check_level, level_of

nisa_level = level_of

__all__ = ["FINER_RANGE", "LEVEL_OF_FINER", "check_level", "level_of", "nisa_level"]
