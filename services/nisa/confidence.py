"""How sure a static pose's level is: the probability of the published level, from the hold.

Each Table I measurement is taken as normally distributed about its measured value,
x ~ N(value, sigma^2) with sigma^2 = (SPREAD_SCALE * spread)^2 + floor^2, where the spread is the
standard deviation of that measurement over the hold's frames
(services.perception.hold_spread) and the floor the error the frames share (a segmentation
bias that every frame repeats). The measurements are independent; the probability of each
class follows from the normal CDF at the thresholds (trunks |x| < 3 / <= 15 deg, arms +-0.08 m;
the lean's two tilts by one quadrature), and the level's probability is the sum over the trunk
classes and the lean's open (forward, upright) or closed group that Table III maps to it.

The floors and the scale are calibrated on development seeds only (see CALIBRATION); they ship
as constants. Pure numpy/scipy; no bus.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.special import ndtr

from .components import ARMS_MARGIN_M, LEAN_MIN_DEG, NEUTRAL_MAX_DEG, TOWARD_MAX_DEG
from .scale import nisa_level

MEASURES = (
    "lower_trunk_angle_deg",
    "upper_trunk_angle_deg",
    "lean_toward_deg",
    "lean_side_deg",
    "arms_offset_m",
)
#: measured value -> its spread's name (services.perception.hold_spread.HoldSpread)
SPREAD_OF = {
    "lower_trunk_angle_deg": "lower_trunk_deg",
    "upper_trunk_angle_deg": "upper_trunk_deg",
    "lean_toward_deg": "lean_toward_deg",
    "lean_side_deg": "lean_side_deg",
    "arms_offset_m": "arms_m",
}


@dataclass(frozen=True)
class Uncertainty:
    """Error model: floors (deg, deg, m), the factor on the hold's spreads, and the recalibration
    of the level's probability p: sigmoid(logit_scale * logit(p) + logit_shift) (Platt scaling;
    1 and 0 leave p as the propagation gives it)."""

    trunk_floor_deg: float
    lean_floor_deg: float
    arms_floor_m: float
    spread_scale: float
    logit_scale: float = 1.0
    logit_shift: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.logit_shift):
            raise ValueError(f"logit_shift must be finite, got {self.logit_shift!r}")
        for name in (
            "trunk_floor_deg",
            "lean_floor_deg",
            "arms_floor_m",
            "spread_scale",
            "logit_scale",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if min(self.trunk_floor_deg, self.lean_floor_deg, self.arms_floor_m) <= 0:
            raise ValueError("every floor must be > 0")

    def floor(self, measure: str) -> float:
        if measure.endswith("trunk_angle_deg"):
            return self.trunk_floor_deg
        if measure.startswith("lean"):
            return self.lean_floor_deg
        return self.arms_floor_m


#: Fitted by bench/calibrate_confidence.py on the learned segmenter's poses of development seed
#: 500 (four 40 s sessions of `accessibot generate --label-margin`, 15 fps; `accessibot eval`,
#: the pipeline's own detections; 19 matched poses, 16 right): the grid point of least log loss
#: of "level right", then the Platt scale (at most 1: it may soften, never sharpen) and shift of
#: least log loss (0.376; a constant 0.84 scores 0.436). Checked on development seed 700 (18
#: matched poses, 16 right): log loss 0.378 (the constants fitted before on the paper
#: segmenter's poses: 0.506), Brier 0.118 (0.169). The arms' floor moves only the finer point
#: and is not fitted.
CALIBRATION = Uncertainty(
    trunk_floor_deg=1.0,
    lean_floor_deg=0.5,
    arms_floor_m=0.03,
    spread_scale=1.0,
    logit_scale=0.25,
    logit_shift=0.9,
)

#: The propagation alone (no recalibration, small floors): what the tests' properties are of.
RAW = Uncertainty(trunk_floor_deg=1.0, lean_floor_deg=1.0, arms_floor_m=0.01, spread_scale=1.0)


def _value(values: Any, name: str) -> float:
    v = values[name] if isinstance(values, Mapping) else getattr(values, name)
    v = float(v)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v!r}")
    return v


def sigmas(
    spread: Mapping[str, float] | None, model: Uncertainty = CALIBRATION
) -> dict[str, float]:
    """Measured value -> sigma (its unit). A missing spread (None, or a key left out) counts
    as 0: the floor alone."""
    out = {}
    for m in MEASURES:
        s = 0.0 if spread is None else float(spread.get(SPREAD_OF[m], 0.0) or 0.0)
        if not math.isfinite(s) or s < 0:
            raise ValueError(f"spread {SPREAD_OF[m]} must be finite and >= 0, got {s!r}")
        out[m] = math.hypot(model.spread_scale * s, model.floor(m))
    return out


def _inside(limit: float, mu: float, sigma: float) -> float:
    """P(|x| < limit) for x ~ N(mu, sigma^2)."""
    return float(ndtr((limit - mu) / sigma) - ndtr((-limit - mu) / sigma))


def trunk_class_probabilities(angle_deg: float, sigma_deg: float) -> dict[str, float]:
    """P of T (|x| < 3), N (3..15) and A (> 15 deg) for an angle measured as `angle_deg`."""
    a = abs(float(angle_deg))
    p_t = _inside(TOWARD_MAX_DEG, a, sigma_deg)
    p_tn = _inside(NEUTRAL_MAX_DEG, a, sigma_deg)
    return {"T": p_t, "N": max(0.0, p_tn - p_t), "A": max(0.0, 1.0 - p_tn)}


def arms_class_probabilities(offset_m: float, sigma_m: float) -> dict[str, float]:
    """P of T (< -0.08 m), N and A (> +0.08 m) for an offset measured as `offset_m`."""
    p_t = float(ndtr((-ARMS_MARGIN_M - offset_m) / sigma_m))
    p_a = float(1.0 - ndtr((ARMS_MARGIN_M - offset_m) / sigma_m))
    return {"T": p_t, "N": max(0.0, 1.0 - p_t - p_a), "A": p_a}


def lean_open_probability(
    toward_deg: float, side_deg: float, sigma_toward: float, sigma_side: float, *, n: int = 400
) -> float:
    """P(lean is upright or forward): both tilts within 10 deg, or the toward tilt above 10 and
    at least the sideways one (a tie goes to forward/back, as classify_lean)."""
    p_upright = _inside(LEAN_MIN_DEG, toward_deg, sigma_toward) * _inside(
        LEAN_MIN_DEG, side_deg, sigma_side
    )
    hi = toward_deg + 9.0 * sigma_toward
    if hi <= LEAN_MIN_DEG:
        return p_upright
    t = np.linspace(LEAN_MIN_DEG, hi, n)
    dens = np.exp(-0.5 * ((t - toward_deg) / sigma_toward) ** 2) / (
        sigma_toward * math.sqrt(2 * math.pi)
    )
    side_within = ndtr((t - side_deg) / sigma_side) - ndtr((-t - side_deg) / sigma_side)
    y = dens * side_within
    p_forward = float(np.sum((y[1:] + y[:-1]) * np.diff(t)) / 2.0)
    return float(min(1.0, p_upright + p_forward))


def level_probabilities(
    values: Any, spread: Mapping[str, float] | None = None, model: Uncertainty = CALIBRATION
) -> dict[str, float]:
    """Level ("I".."IV") -> probability, from the measured values (a mapping or an object with
    the MEASURES names: components.PoseComponents) and the hold's spreads."""
    sig = sigmas(spread, model)
    v = {m: _value(values, m) for m in MEASURES}
    lower = trunk_class_probabilities(v["lower_trunk_angle_deg"], sig["lower_trunk_angle_deg"])
    upper = trunk_class_probabilities(v["upper_trunk_angle_deg"], sig["upper_trunk_angle_deg"])
    p_open = lean_open_probability(
        v["lean_toward_deg"], v["lean_side_deg"], sig["lean_toward_deg"], sig["lean_side_deg"]
    )
    out = {"I": 0.0, "II": 0.0, "III": 0.0, "IV": 0.0}
    for lo, p_lo in lower.items():
        for up, p_up in upper.items():
            for lean, p_lean in (("upright", p_open), ("back", 1.0 - p_open)):
                out[nisa_level(lo, up, lean, "N")[0]] += p_lo * p_up * p_lean
    total = sum(out.values())
    return {k: p / total for k, p in out.items()}


def level_confidence(
    values: Any,
    level: str,
    spread: Mapping[str, float] | None = None,
    model: Uncertainty = CALIBRATION,
) -> float:
    """The probability (0..1) of `level` given the measured values and the hold's spreads."""
    probs = level_probabilities(values, spread, model)
    if level not in probs:
        raise ValueError(f"level must be one of I, II, III, IV, got {level!r}")
    p = min(1.0 - 1e-9, max(1e-9, probs[level]))
    z = model.logit_scale * math.log(p / (1.0 - p)) + model.logit_shift
    return float(1.0 / (1.0 + math.exp(-z)))


def margins(values: Any) -> dict[str, float]:
    """Distance of each measurement to its nearest class boundary (deg, deg, deg, m): trunks to
    3 or 15 deg; lean to the 10 deg tilt or, for a lean, to the toward = sideways diagonal
    (perpendicular distance in the tilt plane); arms to +-0.08 m."""
    a_lo = abs(_value(values, "lower_trunk_angle_deg"))
    a_up = abs(_value(values, "upper_trunk_angle_deg"))
    t = abs(_value(values, "lean_toward_deg"))
    s = abs(_value(values, "lean_side_deg"))
    arms = _value(values, "arms_offset_m")
    big = max(t, s)
    lean = (
        LEAN_MIN_DEG - big
        if big <= LEAN_MIN_DEG
        else min(big - LEAN_MIN_DEG, abs(t - s) / math.sqrt(2.0))
    )
    return {
        "lower_trunk_deg": min(abs(a_lo - TOWARD_MAX_DEG), abs(a_lo - NEUTRAL_MAX_DEG)),
        "upper_trunk_deg": min(abs(a_up - TOWARD_MAX_DEG), abs(a_up - NEUTRAL_MAX_DEG)),
        "lean_deg": float(lean),
        "arms_m": min(abs(arms - ARMS_MARGIN_M), abs(arms + ARMS_MARGIN_M)),
    }
