"""The NISA rules: Table I thresholds and classes, Table III levels and the finer scale.

One home for every rule the system applies to a static pose (paper Tables I and III; spec
"Pose definitions" and "Level and finer scale"): the multimodal and skeleton methods, the
synthetic generator's truth, the wire schemas and the docs' tables all read them from here.

Table I, on measured values (degrees, metres; how they are measured: services.geometry.measures):

- trunk orientation: absolute horizontal angle between the trunk's frontal normal and its line
  of sight to the camera: T < 3 deg, N 3..15 deg, A > 15 deg;
- lean: the hip -> shoulder tilts toward the camera and sideways (person's own left); a tilt
  must exceed 10 deg, the larger wins, a tie goes to forward/back;
- arms: mean forearm camera distance minus the upper trunk's: T below -0.08 m, A above +0.08 m.

Table III: the trunk pair and the lean's group pick the level (I least, IV most accessible);
the arm orientation picks one of the level's three finer-scale points (1..12).

Also the class and level probabilities of measures that are normally distributed about their
measured values (services.geometry.uncertainty gives the sigmas). Pure Python, no numpy.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType

from .vocab import LEANS, LEVELS, ORIENTATIONS, Lean, Level, Orientation

# --- Table I thresholds -------------------------------------------------------------------

#: A trunk is toward (T) below this horizontal angle to its line of sight, degrees.
TOWARD_MAX_DEG = 3.0
#: ... neutral (N) up to this one, away (A) above, degrees.
NEUTRAL_MAX_DEG = 15.0
#: A lean tilt must exceed this, degrees.
LEAN_MIN_DEG = 10.0
#: Arms toward below -this, away above +this forearm-minus-trunk distance, metres.
ARMS_MARGIN_M = 0.08

# --- names of the components and their measures -------------------------------------------

#: The four Table I components of a static pose, in the order of `level_of`'s arguments.
COMPONENTS: tuple[str, ...] = ("lower_trunk", "upper_trunk", "lean", "arms")
#: The measured values the components are classified from (degrees, degrees, degrees,
#: degrees, metres).
MEASURES: tuple[str, ...] = (
    "lower_trunk_angle_deg",
    "upper_trunk_angle_deg",
    "lean_toward_deg",
    "lean_side_deg",
    "arms_offset_m",
)
#: The spread over a hold of each measure (schemas.HoldSpread's fields), in MEASURES order.
SPREADS: tuple[str, ...] = (
    "lower_trunk_deg",
    "upper_trunk_deg",
    "lean_toward_deg",
    "lean_side_deg",
    "arms_m",
)
#: Measure -> the name of its spread.
SPREAD_OF: Mapping[str, str] = MappingProxyType(dict(zip(MEASURES, SPREADS, strict=True)))
#: The distances to the nearest class boundary (services.geometry.uncertainty.margins), one
#: per component; schemas.PoseComponents carries them as `<component>_margin_<unit>`.
MARGINS: tuple[str, ...] = ("lower_trunk_deg", "upper_trunk_deg", "lean_deg", "arms_m")

# --- Table I classification ---------------------------------------------------------------


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return value


def classify_trunk(
    angle_deg: float,
    *,
    toward_max_deg: float = TOWARD_MAX_DEG,
    neutral_max_deg: float = NEUTRAL_MAX_DEG,
) -> Orientation:
    """A/N/T of a trunk from its horizontal angle to the line of sight (degrees, sign ignored)."""
    a = abs(_finite("angle_deg", angle_deg))
    if a < toward_max_deg:
        return "T"
    if a <= neutral_max_deg:
        return "N"
    return "A"


def classify_lean(
    toward_deg: float, side_deg: float, *, min_tilt_deg: float = LEAN_MIN_DEG
) -> Lean:
    """Lean from the two signed tilts (degrees). A tie between them goes to forward/back."""
    toward = _finite("toward_deg", toward_deg)
    side = _finite("side_deg", side_deg)
    if max(abs(toward), abs(side)) <= min_tilt_deg:
        return "upright"
    if abs(toward) >= abs(side):
        return "forward" if toward > 0 else "back"
    return "left" if side > 0 else "right"


def classify_arms(offset_m: float, *, margin_m: float = ARMS_MARGIN_M) -> Orientation:
    """A/N/T of the arms from (mean forearm distance - upper trunk distance), metres."""
    offset = _finite("offset_m", offset_m)
    if offset < -margin_m:
        return "T"
    if offset > margin_m:
        return "A"
    return "N"


# --- Table III ------------------------------------------------------------------------------

#: Leans that keep N/T and T/N at level IV; every other lean drops them to III.
OPEN_LEANS: frozenset[str] = frozenset({"forward", "upright"})

#: (lower trunk, upper trunk) -> (level with a forward/upright lean, level with back/left/right).
LEVEL_BY_TRUNKS: Mapping[tuple[str, str], tuple[str, str]] = MappingProxyType(
    {
        ("T", "T"): ("IV", "IV"),
        ("N", "T"): ("IV", "III"),
        ("T", "N"): ("IV", "III"),
        ("N", "N"): ("II", "II"),
        ("N", "A"): ("II", "II"),
        ("A", "N"): ("II", "II"),
        ("A", "T"): ("II", "II"),
        ("T", "A"): ("II", "II"),
        ("A", "A"): ("I", "I"),
    }
)

#: (level, arms) -> finer-scale point.
FINER: Mapping[tuple[str, str], int] = MappingProxyType(
    {
        ("IV", "T"): 12, ("IV", "N"): 11, ("IV", "A"): 10,
        ("III", "T"): 9, ("III", "N"): 8, ("III", "A"): 7,
        ("II", "T"): 6, ("II", "N"): 5, ("II", "A"): 4,
        ("I", "T"): 3, ("I", "N"): 2, ("I", "A"): 1,
    }
)  # fmt: skip

#: finer-scale point -> level (for reading labels back).
LEVEL_OF_FINER: Mapping[int, str] = MappingProxyType({f: lv for (lv, _), f in FINER.items()})

#: level -> its finer-scale points, least accessible first (I: 1..3 ... IV: 10..12).
FINER_RANGE: Mapping[str, range] = MappingProxyType(
    {lv: range(FINER[(lv, "A")], FINER[(lv, "T")] + 1) for lv in LEVELS}
)


def level_of(
    lower: Orientation, upper: Orientation, lean: Lean, arms: Orientation
) -> tuple[Level, int]:
    """Accessibility level and finer-scale point of one static pose.

    Parameters
    ----------
    lower, upper : "A" | "N" | "T"
        Lower and upper trunk orientation toward the robot.
    lean : "upright" | "forward" | "back" | "left" | "right"
        Trunk lean (left/right are the person's own).
    arms : "A" | "N" | "T"
        Arm orientation toward the robot.

    Returns
    -------
    (level, finer) : level in "I".."IV", finer in 1..12.

    Raises
    ------
    ValueError naming the bad argument.
    """
    for name, value, allowed in (
        ("lower", lower, ORIENTATIONS),
        ("upper", upper, ORIENTATIONS),
        ("lean", lean, LEANS),
        ("arms", arms, ORIENTATIONS),
    ):
        if value not in allowed:
            raise ValueError(f"{name} must be one of {', '.join(allowed)}, got {value!r}")
    open_level, closed_level = LEVEL_BY_TRUNKS[(lower, upper)]
    level = open_level if lean in OPEN_LEANS else closed_level
    return level, FINER[(level, arms)]


def check_level(level: str, finer: int) -> None:
    """Raise ValueError unless `finer` (1..12) lies within `level` ("I".."IV")."""
    if level not in LEVELS:
        raise ValueError(f"level must be one of {', '.join(LEVELS)}, got {level!r}")
    if LEVEL_OF_FINER.get(finer) != level:
        raise ValueError(f"finer {finer!r} does not belong to level {level}")


# --- probabilities of normally distributed measures -----------------------------------------


def normal_cdf(z: float) -> float:
    """P(Z < z) of a standard normal Z."""
    # erfc keeps the lower tail's precision that 1 + erf(z) would lose to cancellation.
    return 0.5 * math.erfc(-z / math.sqrt(2.0))


def _inside(limit: float, mu: float, sigma: float) -> float:
    """P(|x| < limit) for x ~ N(mu, sigma^2)."""
    return normal_cdf((limit - mu) / sigma) - normal_cdf((-limit - mu) / sigma)


def trunk_class_probabilities(angle_deg: float, sigma_deg: float) -> dict[str, float]:
    """P of T (|x| < 3), N (3..15) and A (> 15 deg) for an angle measured as `angle_deg` with
    standard deviation `sigma_deg` (> 0)."""
    a = abs(float(angle_deg))
    p_t = _inside(TOWARD_MAX_DEG, a, sigma_deg)
    p_tn = _inside(NEUTRAL_MAX_DEG, a, sigma_deg)
    return {"T": p_t, "N": max(0.0, p_tn - p_t), "A": max(0.0, 1.0 - p_tn)}


def arms_class_probabilities(offset_m: float, sigma_m: float) -> dict[str, float]:
    """P of T (< -0.08 m), N and A (> +0.08 m) for an offset measured as `offset_m` with
    standard deviation `sigma_m` (> 0)."""
    p_t = normal_cdf((-ARMS_MARGIN_M - offset_m) / sigma_m)
    p_a = 1.0 - normal_cdf((ARMS_MARGIN_M - offset_m) / sigma_m)
    return {"T": p_t, "N": max(0.0, 1.0 - p_t - p_a), "A": p_a}


def lean_open_probability(
    toward_deg: float, side_deg: float, sigma_toward: float, sigma_side: float, *, n: int = 400
) -> float:
    """P(lean is upright or forward): both tilts within 10 deg, or the toward tilt above 10 and
    at least the sideways one (a tie goes to forward/back, as classify_lean). The tilts are
    independent normals (degrees); the forward part is a trapezoid quadrature over the toward
    tilt from 10 deg to 9 sigma above its mean on `n` points."""
    p_upright = _inside(LEAN_MIN_DEG, toward_deg, sigma_toward) * _inside(
        LEAN_MIN_DEG, side_deg, sigma_side
    )
    hi = toward_deg + 9.0 * sigma_toward
    if hi <= LEAN_MIN_DEG:
        return p_upright
    step = (hi - LEAN_MIN_DEG) / (n - 1)
    norm = sigma_toward * math.sqrt(2 * math.pi)
    total = 0.0
    prev = None
    for i in range(n):
        t = hi if i == n - 1 else LEAN_MIN_DEG + i * step
        dens = math.exp(-0.5 * ((t - toward_deg) / sigma_toward) ** 2) / norm
        y = dens * _inside(t, side_deg, sigma_side)
        if prev is not None:
            total += (y + prev[1]) * (t - prev[0])
        prev = (t, y)
    return min(1.0, p_upright + total / 2.0)


def normal_level_probabilities(
    means: Mapping[str, float], sigmas: Mapping[str, float]
) -> dict[str, float]:
    """Level ("I".."IV") -> probability when each of MEASURES is an independent normal with
    mean `means[m]` and standard deviation `sigmas[m]` (> 0; degrees or metres). The sum over
    the trunk classes and the lean's open (forward, upright) or closed group that Table III
    maps to each level; the arms choose only the finer point and do not enter."""
    lower = trunk_class_probabilities(
        means["lower_trunk_angle_deg"], sigmas["lower_trunk_angle_deg"]
    )
    upper = trunk_class_probabilities(
        means["upper_trunk_angle_deg"], sigmas["upper_trunk_angle_deg"]
    )
    p_open = lean_open_probability(
        means["lean_toward_deg"],
        means["lean_side_deg"],
        sigmas["lean_toward_deg"],
        sigmas["lean_side_deg"],
    )
    out = dict.fromkeys(LEVELS, 0.0)
    for lo, p_lo in lower.items():
        for up, p_up in upper.items():
            open_level, closed_level = LEVEL_BY_TRUNKS[(lo, up)]
            out[open_level] += p_lo * p_up * p_open
            out[closed_level] += p_lo * p_up * (1.0 - p_open)
    total = sum(out.values())
    return {k: p / total for k, p in out.items()}
