"""How sure a static pose's level is: an error model of the Table I measures, recalibrated.

Each measure (schemas.rules.MEASURES) is taken as normally distributed about its measured
value, x ~ N(value, sigma^2) with sigma^2 = (spread_scale * spread)^2 + floor^2, where the
spread is the standard deviation of that measure over the hold's frames
(services.perception.hold_spread) and the floor the error the frames share (a segmentation
bias that every frame repeats; the upper trunk has its own). The measures are independent;
schemas.rules turns them into class and level probabilities (the normal CDF at the Table I
thresholds, Table III's sum). `level_confidence` recalibrates the published level's
probability p with a small logistic model: its clipped logit and whether the level read is II
(`confidence_features`), weighted by the constants of `Uncertainty`.

The floors, the scale and the weights are fitted on development seeds only
(bench/calibrate_confidence.py; see CALIBRATION) and ship as constants. Units: degrees for the
trunk angles and the lean tilts, metres for the arms. Pure Python over plain values; no bus.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from schemas.rules import (
    ARMS_MARGIN_M,
    LEAN_MIN_DEG,
    MARGINS,
    MEASURES,
    NEUTRAL_MAX_DEG,
    SPREAD_OF,
    TOWARD_MAX_DEG,
    normal_level_probabilities,
)
from schemas.vocab import LEVELS

#: What the recalibration weighs besides the error model's logit: whether the level read is
#: II. Table III sends five of the nine trunk pairs to II, so a trunk read in the wrong class
#: (the upper trunk's misreads of 15-20 deg, docs/nisa.md "Confidence") lands there most often.
FEATURES: tuple[str, ...] = ("reads_ii",)

#: The error model's logit is clipped to +-LOGIT_CLIP before it is weighed: a probability of
#: 1 - 1e-9 says no more about a wrong segmentation than one of 0.998.
LOGIT_CLIP = 6.0


@dataclass(frozen=True)
class Uncertainty:
    """Error model and recalibration of the level's probability.

    Error model: floors (deg for the trunks and the lean, m for the arms; the upper trunk has
    its own when upper_trunk_floor_deg is set, else the trunks') and the factor on the hold's
    spreads give each measure's sigma; the normal model gives the level's probability p.
    Recalibration (Platt scaling with one more input): confidence = sigmoid(logit_shift +
    logit_scale * clip(logit(p), +-LOGIT_CLIP) + level_ii_coef * reads_ii), reads_ii 1 when
    the level read is II, else 0. logit_scale 1 and level_ii_coef 0 leave p as the
    propagation gives it."""

    trunk_floor_deg: float
    lean_floor_deg: float
    arms_floor_m: float
    spread_scale: float
    logit_scale: float = 1.0
    logit_shift: float = 0.0
    level_ii_coef: float = 0.0
    upper_trunk_floor_deg: float | None = None

    def __post_init__(self) -> None:
        if self.upper_trunk_floor_deg is not None and not (
            math.isfinite(self.upper_trunk_floor_deg) and self.upper_trunk_floor_deg > 0
        ):
            raise ValueError(
                f"upper_trunk_floor_deg must be finite and > 0, got {self.upper_trunk_floor_deg!r}"
            )
        for name in ("logit_shift", "level_ii_coef"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {v!r}")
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
        if measure == "upper_trunk_angle_deg" and self.upper_trunk_floor_deg is not None:
            return self.upper_trunk_floor_deg
        if measure.endswith("trunk_angle_deg"):
            return self.trunk_floor_deg
        if measure.startswith("lean"):
            return self.lean_floor_deg
        return self.arms_floor_m

    def weights(self) -> dict[str, float]:
        """Feature name ("logit_p", then FEATURES) -> its weight in the recalibration."""
        return {"logit_p": self.logit_scale, "reads_ii": self.level_ii_coef}


#: Fitted by `python bench/calibrate_confidence.py` on development seeds of both worlds: 1500,
#: 1700 and 1900 of the standard one (`accessibot generate --sessions 12 --seed 1500`,
#: `--sessions 8 --seed 1700`, `--sessions 12 --seed 1900`) and 1100 and 1300 of the varied one
#: (`--sessions 12 --seed 1100 --variety`, `--seed 1300`); 40 s, `--label-margin`, 15 fps;
#: `accessibot eval --json`, the learned segmenter parts-forest-v3, detect protocol; 252 matched
#: poses, 212 right. The grid point of least leave-one-session-out log loss (0.276; a constant
#: 0.841 scores 0.438 on these poses) and its weights refitted on every pose. The varied seeds
#: are in the fit because a fit on the standard world alone was over-confident on the varied
#: world (mean 0.89 against 68.5-72.0 % right): recordings of other bodies and rooms are likelier
#: to read like the varied world than like our standard renders. Judged on fresh seeds of both:
#: docs/nisa.md "Confidence".
#: Kept for parts-forest-v4: refitted on v4's readings of the same seeds it scored the standard
#: fresh sets worse (log loss 0.208 against 0.193) and the varied ones better (0.460 against
#: 0.489), calibrated in every decile on neither.
CALIBRATION = Uncertainty(
    trunk_floor_deg=2.0,
    upper_trunk_floor_deg=2.0,
    lean_floor_deg=0.5,
    arms_floor_m=0.03,
    spread_scale=0.5,
    logit_scale=0.673,
    logit_shift=1.950,
    level_ii_coef=-2.972,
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


def level_probabilities(
    values: Any, spread: Mapping[str, float] | None = None, model: Uncertainty = CALIBRATION
) -> dict[str, float]:
    """Level ("I".."IV") -> probability, from the measured values (a mapping or an object with
    the MEASURES names: measures.PoseComponents) and the hold's spreads (SPREADS names)."""
    v = {m: _value(values, m) for m in MEASURES}
    return normal_level_probabilities(v, sigmas(spread, model))


def confidence_features(
    values: Any,
    level: str,
    spread: Mapping[str, float] | None = None,
    model: Uncertainty = CALIBRATION,
) -> dict[str, float]:
    """What the recalibration weighs for `level`: "logit_p", the clipped logit of the error
    model's probability of that level, and FEATURES ("reads_ii": 1.0 when `level` is II, else
    0.0)."""
    probs = level_probabilities(values, spread, model)
    if level not in probs:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    p = min(1.0 - 1e-12, max(1e-12, probs[level]))
    logit_p = max(-LOGIT_CLIP, min(LOGIT_CLIP, math.log(p / (1.0 - p))))
    return {"logit_p": logit_p, "reads_ii": float(level == "II")}


def level_confidence(
    values: Any,
    level: str,
    spread: Mapping[str, float] | None = None,
    model: Uncertainty = CALIBRATION,
) -> float:
    """The probability (0..1) that `level` is right, given the measured values and the hold's
    spreads: the recalibrated error model (Uncertainty)."""
    f = confidence_features(values, level, spread, model)
    z = model.logit_shift + sum(w * f[k] for k, w in model.weights().items())
    return float(1.0 / (1.0 + math.exp(-z)))


def margins(values: Any) -> dict[str, float]:
    """schemas.rules.MARGINS name -> distance of that component's measures to its nearest class
    boundary (deg, deg, deg, m): trunks to 3 or 15 deg; lean to the 10 deg tilt or, for a lean,
    to the toward = sideways diagonal (perpendicular distance in the tilt plane); arms to
    +-0.08 m."""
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
    distances = (
        min(abs(a_lo - TOWARD_MAX_DEG), abs(a_lo - NEUTRAL_MAX_DEG)),
        min(abs(a_up - TOWARD_MAX_DEG), abs(a_up - NEUTRAL_MAX_DEG)),
        float(lean),
        min(abs(arms - ARMS_MARGIN_M), abs(arms + ARMS_MARGIN_M)),
    )
    return dict(zip(MARGINS, distances, strict=True))
