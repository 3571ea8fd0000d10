"""Pose initialisation from anthropometry (paper III.C.1, "using the same technique as [25]").

Segment heights as fractions of stature H, from Drillis & Contini (1966), "Body segment
parameters", Tech. Rep. 1166-03, New York University (as tabulated in D. A. Winter, *Biomechanics
and Motor Control of Human Movement*, Fig. 4.1): top of head 1.000 H, chin 0.870 H, shoulder
(acromion) 0.818 H, chest 0.720 H, elbow 0.630 H, hip (greater trochanter) 0.530 H, shoulder
width 0.259 H, hip width 0.191 H, upper arm 0.186 H, forearm 0.146 H. The waist is placed at
elbow height (0.630 H, arms hanging), the usual anthropometric rule; the bottom of the pelvis
(crotch) at 0.480 H (inseam ~ 0.45-0.48 H).

All heights are measured along the person's vertical: `gravity` (unit "down" vector, camera
frame) when the sensor gives one, else the image's +y axis (camera assumed level).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from services.geometry.vertical import vertical

DRILLIS_CONTINI = {
    "head_top": 1.000,
    "chin": 0.870,
    "shoulder": 0.818,
    "chest": 0.720,
    "waist": 0.630,
    "hip": 0.530,
    "crotch": 0.480,
}
#: Levels re-measured on development renders (seeds 1400-1407, against the renderer's part labels,
#: stature from the floor): the visible upper/lower trunk boundary sits at 0.670 H (the elbow
#: rule's 0.630 H is 7 cm low for it) and the bottom of the lower trunk at 0.495 H. Used by
#: default; pass `levels=DRILLIS_CONTINI` for the pure anthropometric model.
TUNED_LEVELS = {**DRILLIS_CONTINI, "waist": 0.670, "crotch": 0.495}
SHOULDER_WIDTH = 0.259
HIP_WIDTH = 0.191
UPPER_ARM = 0.186
FOREARM = 0.146


@dataclass(frozen=True)
class BodyModel:
    """Initial pose of one person: stature and the heights (metres below the head top, along the
    vertical) of the body levels, plus the vertical `down` (3,) unit vector, camera frame."""

    stature_m: float
    head_top: np.ndarray  # (3,) camera frame, m
    down: np.ndarray  # (3,)
    drop_m: dict[str, float]

    def level_point(self, level: str) -> np.ndarray:
        """(3,) point on the vertical through the head top at `level` (e.g. "waist")."""
        return self.head_top + self.down * self.drop_m[level]


def stature_from_shoulder_drop(drop_m: float) -> float:
    """Stature from the head-top to shoulder distance (0.182 H)."""
    return drop_m / (1.0 - DRILLIS_CONTINI["shoulder"])


def stature_from_shoulder_width(width_m: float) -> float:
    return width_m / SHOULDER_WIDTH


def init_body_model(
    head_top: np.ndarray,
    *,
    gravity: np.ndarray | None = None,
    stature_m: float | None = None,
    floor_m: float | None = None,
    shoulder_drop_m: float | None = None,
    shoulder_width_m: float | None = None,
    levels: dict[str, float] | None = None,
) -> BodyModel:
    """Body model from the head top (3,) m and whatever measures are at hand.

    stature_m when known; else the head top's height above the floor (`floor_m`: camera to floor
    along the vertical, from the background; a standing person) when plausible; else the mean of
    the estimates from the shoulder drop and the shoulder width; else 1.70 m. Clipped to
    1.40-2.10 m.
    """
    down = vertical(gravity)
    if stature_m is None and floor_m is not None:
        tall = floor_m - float(np.asarray(head_top, float) @ down)
        if 1.35 <= tall <= 2.15:
            stature_m = tall
    if stature_m is None:
        est = []
        if shoulder_drop_m is not None and shoulder_drop_m > 0:
            est.append(stature_from_shoulder_drop(shoulder_drop_m))
        if shoulder_width_m is not None and shoulder_width_m > 0:
            est.append(stature_from_shoulder_width(shoulder_width_m))
        stature_m = float(np.mean(est)) if est else 1.70
    stature_m = float(np.clip(stature_m, 1.40, 2.10))
    drops = {k: (1.0 - v) * stature_m for k, v in (levels or TUNED_LEVELS).items()}
    return BodyModel(stature_m, np.asarray(head_top, float), down, drops)
