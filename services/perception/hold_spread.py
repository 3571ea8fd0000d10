"""How far a hold's per-frame fits scatter, in the units of the Table I measurements.

The hold model (hold_model.combine_fits) takes medians over the kept frames; each frame on its
own gives its own trunk yaws, spine tilt and forearm-to-trunk distance. Their standard
deviations over the frames are the spreads that services.geometry.uncertainty turns into the
probability of the published level. Per frame:

- trunks: the signed yaw (deg) of that frame's refined trunk (the candidates combine_fits
  chose from), the upper trunk blended with that frame's upper arms' left-right line at the
  model's weight, without the model's bound on the pull (hold_model.shoulder_blend): a line
  far off the surface is a disagreement between the two cues, which the spread should show;
- lean: the toward / sideways tilts (deg) of that frame's lower -> upper trunk centre line;
- arms: the mean of that frame's two forearm distances (pixel medians, else the ellipsoid
  centre's) minus that frame's upper trunk centre distance (m).

Frames: OpenCV camera frame, metres; `down` the unit vertical. Pure numpy; no bus.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from services.geometry.measures import lean_angles_deg

from .ellipsoids import Ellipsoid, ReverseTreeModel
from .hold_model import (
    FOREARMS,
    SHOULDER_MAX_PULL_DEG,
    FrameFits,
    _yaw,
    combine_fits,
    shoulder_yaw,
)


@dataclass(frozen=True)
class HoldSpread:
    """Standard deviations over a hold's kept frames (degrees, metres) and how many frames.

    The fields are schemas.rules.SPREADS, then `n_frames`."""

    lower_trunk_deg: float
    upper_trunk_deg: float
    lean_toward_deg: float
    lean_side_deg: float
    arms_m: float
    n_frames: int

    def as_dict(self) -> dict[str, float | int]:
        return asdict(self)


def _std(values: list[float]) -> float:
    """Sample standard deviation, 0 for fewer than two values."""
    return float(np.std(values, ddof=1)) if len(values) >= 2 else 0.0


def _forearm_distance(f: FrameFits, part: str) -> float | None:
    d = f.forearm_distance_m.get(part)
    if d is None and f.fits.get(part) is not None:
        d = float(np.linalg.norm(f.fits[part].center))
    return d


def hold_spread(
    per: list[FrameFits],
    trunk_candidates: dict[str, list[Ellipsoid]],
    down: np.ndarray,
    *,
    shoulder_weight: float = 0.5,
    trunk_yaws: dict[str, list[float]] | None = None,
) -> HoldSpread:
    """Spreads of a hold from its kept frames' fits and the refined trunks combine_fits made of
    them (`trunk_candidates`, in the order of the frames that have the part); trunk_yaws, when
    given, their yaws (rad) as combine_fits measured them (not measured again)."""
    down = np.asarray(down, float) / np.linalg.norm(down)
    yaws = {
        part: (
            trunk_yaws[part]
            if trunk_yaws is not None and part in trunk_yaws
            else [_yaw(e, down) for e in trunk_candidates.get(part, [])]
        )
        for part in ("lower_trunk", "upper_trunk")
    }
    lower = [math.degrees(y) for y in yaws["lower_trunk"]]
    upper = []
    with_upper = [f for f in per if f.fits.get("upper_trunk") is not None]
    for f, e, y in zip(
        with_upper, trunk_candidates.get("upper_trunk", []), yaws["upper_trunk"], strict=False
    ):
        la, ra = f.fits.get("left_upper_arm"), f.fits.get("right_upper_arm")
        if shoulder_weight > 0 and la is not None and ra is not None:
            ys = shoulder_yaw(la.center, ra.center, e.center, down)
            if ys is not None:
                y = (1.0 - shoulder_weight) * y + shoulder_weight * ys
        upper.append(math.degrees(y))
    toward, side, arms = [], [], []
    for f in with_upper:
        up_c = np.asarray(f.fits["upper_trunk"].center, float)
        lo = f.fits.get("lower_trunk")
        if lo is not None:
            # One facing for every frame (the line of sight): the sideways sign stays consistent.
            try:
                t, s = lean_angles_deg(
                    np.asarray(lo.center, float), up_c, gravity=down, facing=-up_c
                )
            except ValueError:  # a degenerate frame (camera straight above): no tilt
                t = s = math.nan
            if math.isfinite(t) and math.isfinite(s):
                toward.append(t)
                side.append(s)
        d = [_forearm_distance(f, part) for part in FOREARMS]
        if all(v is not None for v in d):
            arms.append(float(np.mean(d)) - float(np.linalg.norm(up_c)))
    return HoldSpread(
        lower_trunk_deg=_std(lower),
        upper_trunk_deg=_std(upper),
        lean_toward_deg=_std(toward),
        lean_side_deg=_std(side),
        arms_m=_std(arms),
        n_frames=len(per),
    )


def fit_hold_with_spread(
    frames: list[FrameFits],
    down: np.ndarray,
    tree: ReverseTreeModel,
    *,
    shoulder_weight: float = 0.5,
    shoulder_max_pull_deg: float = SHOULDER_MAX_PULL_DEG,
) -> tuple[dict[str, Ellipsoid], HoldSpread]:
    """hold_model.combine_fits of kept frames' fits, and their spread (both with the upper
    arms' line at `shoulder_weight`; the model's pull bounded by `shoulder_max_pull_deg`)."""
    cands: dict[str, list[Ellipsoid]] = {}
    yaws: dict[str, list[float]] = {}
    parts = combine_fits(
        frames,
        down,
        tree,
        shoulder_weight=shoulder_weight,
        shoulder_max_pull_deg=shoulder_max_pull_deg,
        trunk_candidates=cands,
        trunk_yaws=yaws,
    )
    spread = hold_spread(frames, cands, down, shoulder_weight=shoulder_weight, trunk_yaws=yaws)
    return parts, spread
