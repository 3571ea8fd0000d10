"""Table I measures of a static pose from the seven-ellipsoid body model, and the measuring
helpers the skeleton baseline shares.

All geometry is in the OpenCV camera frame (metres; x right, y down, z forward). `gravity` is
the unit "down" vector in that frame; "horizontal" means perpendicular to it, so a pitched
camera does not bias the trunk angles. What is measured (the classes' thresholds are
schemas.rules'):

- trunk orientation: absolute horizontal angle between the trunk's frontal normal and the line
  of sight from the trunk's centre to the camera (degrees);
- lean: hip centre -> shoulder centre, signed tilts from vertical toward/away from the camera
  and sideways (person's own left/right; degrees);
- arms: mean camera distance of the two forearm centroids minus the upper trunk centroid's
  (metres).

The measuring helpers (`trunk_angle_deg`, `lean_angles_deg`, `arms_offset_m`) are shared with
the skeleton baseline (services.nisa.skeleton), so both methods differ only in where their
planes and points come from. Front/back resolution of the ellipsoid axis: see
`pose_components` and docs/nisa.md. Pure numpy; no bus.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from schemas.rules import classify_arms, classify_lean, classify_trunk
from schemas.vocab import Lean, Orientation

log = logging.getLogger(__name__)

_EPS = 1e-9


@dataclass(frozen=True)
class PoseComponents:
    """Table I classes of one static pose and the measured values behind them.

    Angles in degrees, distances in metres. `lean_toward_deg` > 0: shoulders toward the camera;
    `lean_side_deg` > 0: toward the person's own left; `arms_offset_m` < 0: forearms nearer the
    camera than the upper trunk.
    """

    lower_trunk: Orientation
    upper_trunk: Orientation
    lean: Lean
    arms: Orientation
    lower_trunk_angle_deg: float
    upper_trunk_angle_deg: float
    lean_toward_deg: float
    lean_side_deg: float
    arms_offset_m: float

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    def classes(self) -> tuple[Orientation, Orientation, Lean, Orientation]:
        """(lower trunk, upper trunk, lean, arms): the arguments of schemas.rules.level_of."""
        return self.lower_trunk, self.upper_trunk, self.lean, self.arms


def classify_components(
    *,
    lower_trunk_angle_deg: float,
    upper_trunk_angle_deg: float,
    lean_toward_deg: float,
    lean_side_deg: float,
    arms_offset_m: float,
) -> PoseComponents:
    """PoseComponents from the measured values, classified by schemas.rules (Table I)."""
    return PoseComponents(
        lower_trunk=classify_trunk(lower_trunk_angle_deg),
        upper_trunk=classify_trunk(upper_trunk_angle_deg),
        lean=classify_lean(lean_toward_deg, lean_side_deg),
        arms=classify_arms(arms_offset_m),
        lower_trunk_angle_deg=float(lower_trunk_angle_deg),
        upper_trunk_angle_deg=float(upper_trunk_angle_deg),
        lean_toward_deg=float(lean_toward_deg),
        lean_side_deg=float(lean_side_deg),
        arms_offset_m=float(arms_offset_m),
    )


# --- measuring helpers (shared by both methods) -------------------------------------------


def vec3(name: str, value: Any) -> np.ndarray:
    """`value` as a finite float64 (3,) array, or ValueError naming `name`."""
    v = np.asarray(value, dtype=np.float64)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers, got {value!r}")
    return v


def unit_down(gravity: Any) -> np.ndarray:
    """Normalised "down" vector (3,) from `gravity`, or ValueError."""
    g = vec3("gravity", gravity)
    n = float(np.linalg.norm(g))
    if n < 1e-6:
        raise ValueError("gravity must be a non-zero vector")
    return g / n


def horizontal(v: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Component of `v` perpendicular to the unit vector `down`."""
    return v - float(v @ down) * down


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < _EPS:
        raise ValueError(f"{what} is degenerate (zero length)")
    return v / n


def forward_from_left(left: np.ndarray, down: np.ndarray) -> np.ndarray:
    """Unit horizontal forward of a person whose own-left direction is `left`.

    Body frame (left, up, forward) is right-handed: forward = left x up.
    """
    return _unit(horizontal(np.cross(left, -down), down), "left-right direction")


def trunk_angle_deg(
    normal: np.ndarray, centre: np.ndarray, *, gravity: Any, camera_origin: Any = (0.0, 0.0, 0.0)
) -> float:
    """Horizontal angle (0..180 deg) between a trunk's frontal normal and its line of sight.

    normal : (3,) frontal normal (pointing out of the person's front), camera frame.
    centre : (3,) trunk centre, metres, camera frame.
    """
    down = unit_down(gravity)
    n_h = _unit(horizontal(vec3("normal", normal), down), "trunk normal (vertical)")
    sight = vec3("camera_origin", camera_origin) - vec3("centre", centre)
    s_h = _unit(horizontal(sight, down), "line of sight (camera straight above the trunk)")
    return math.degrees(math.acos(float(np.clip(n_h @ s_h, -1.0, 1.0))))


def lean_angles_deg(
    hip_centre: np.ndarray,
    shoulder_centre: np.ndarray,
    *,
    gravity: Any,
    facing: np.ndarray,
    camera_origin: Any = (0.0, 0.0, 0.0),
) -> tuple[float, float]:
    """Signed tilts (toward_deg, side_deg) of hip centre -> shoulder centre from vertical.

    toward_deg > 0: shoulders tilted toward the camera (horizontal line of sight from the hip
    centre). side_deg > 0: tilted to the person's own left; `facing` (3,), the person's
    frontal direction, tells which side of the line of sight that is.
    """
    down = unit_down(gravity)
    up = -down
    hip = vec3("hip_centre", hip_centre)
    d = vec3("shoulder_centre", shoulder_centre) - hip
    t = _unit(horizontal(vec3("camera_origin", camera_origin) - hip, down), "line of sight")
    side_axis = np.cross(up, t)  # the person's left when facing the camera
    if float(horizontal(vec3("facing", facing), down) @ t) < 0.0:
        side_axis = -side_axis
    height = float(d @ up)
    toward = math.degrees(math.atan2(float(d @ t), height))
    side = math.degrees(math.atan2(float(d @ side_axis), height))
    return toward, side


def arms_offset_m(
    forearm_centres: Sequence[np.ndarray], trunk_centre: np.ndarray, camera_origin: Any = (0, 0, 0)
) -> float:
    """Mean camera distance of the forearm centres minus the trunk centre's, metres."""
    o = vec3("camera_origin", camera_origin)
    if not forearm_centres:
        raise ValueError("forearm_centres must not be empty")
    dists = [float(np.linalg.norm(vec3("forearm centre", c) - o)) for c in forearm_centres]
    return float(np.mean(dists)) - float(np.linalg.norm(vec3("trunk_centre", trunk_centre) - o))


# --- ellipsoid model ------------------------------------------------------------------------


@dataclass(frozen=True)
class _Trunk:
    centre: np.ndarray  # (3,)
    up: np.ndarray  # (3,) unit, the axis most aligned with gravity, pointing up
    half_height: float  # semi-axis along `up`, metres
    frontal: np.ndarray  # (3,) unit horizontal front-back axis, sign not yet resolved
    roundness: float  # front-back / left-right semi-axis ratio (1 = round cross-section)


def _get(obj: Any, name: str) -> Any:
    if isinstance(obj, Mapping):
        return obj[name]
    return getattr(obj, name)


def _ellipsoid(
    ellipsoids: Mapping[str, Any], part: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if part not in ellipsoids or ellipsoids[part] is None:
        raise ValueError(f"ellipsoids has no {part!r} part")
    e = ellipsoids[part]
    centre = vec3(f"{part}.center", _get(e, "center"))
    axes = np.asarray(_get(e, "axes"), dtype=np.float64)
    rot = np.asarray(_get(e, "rotation"), dtype=np.float64)
    # a part seen edge-on (a forearm pointing at the camera) can fit a flat ellipsoid: a zero
    # semi-axis is a valid measurement; only negative or non-finite lengths are malformed
    if axes.shape != (3,) or not np.all(np.isfinite(axes)) or np.any(axes < 0):
        raise ValueError(f"{part}.axes must be 3 non-negative semi-axis lengths, got {axes!r}")
    if rot.shape != (3, 3) or not np.all(np.isfinite(rot)):
        raise ValueError(f"{part}.rotation must be a finite 3x3 matrix")
    norms = np.linalg.norm(rot, axis=0)
    if np.any(norms < 1e-6):
        raise ValueError(f"{part}.rotation has a zero column")
    return centre, axes, rot / norms


def _trunk(ellipsoids: Mapping[str, Any], part: str, down: np.ndarray) -> _Trunk:
    centre, axes, rot = _ellipsoid(ellipsoids, part)
    # The vertical axis is chosen by direction, not length: the lower trunk (waist to hips)
    # can be wider than it is tall.
    i_up = int(np.argmax(np.abs(rot.T @ down)))
    i_fb, i_lr = sorted((i for i in range(3) if i != i_up), key=lambda i: axes[i])
    up = rot[:, i_up] if float(rot[:, i_up] @ down) < 0 else -rot[:, i_up]
    frontal = _unit(horizontal(rot[:, i_fb], down), f"{part} front-back axis (vertical)")
    return _Trunk(centre, up, float(axes[i_up]), frontal, float(axes[i_fb] / axes[i_lr]))


def _forward_hint(
    ellipsoids: Mapping[str, Any], down: np.ndarray, *, min_arm_span_m: float
) -> np.ndarray | None:
    """The person's horizontal forward from the upper arms (hung from the shoulders), or None."""
    try:
        left, _, _ = _ellipsoid(ellipsoids, "left_upper_arm")
        right, _, _ = _ellipsoid(ellipsoids, "right_upper_arm")
    except ValueError:
        return None
    span = horizontal(left - right, down)
    if float(np.linalg.norm(span)) < min_arm_span_m:
        return None
    return forward_from_left(span, down)


def pose_components(
    ellipsoids: Mapping[str, Any],
    *,
    gravity: Any,
    camera_origin: Any = (0.0, 0.0, 0.0),
    round_ratio: float = 0.9,
    min_arm_span_m: float = 0.10,
) -> PoseComponents:
    """Table I components of a static pose from its ellipsoid model.

    Parameters
    ----------
    ellipsoids : mapping part name (schemas.vocab.PARTS) -> object with `.center` (3,) metres,
        `.axes` (3,) semi-axis lengths metres and `.rotation` (3, 3) whose columns are the axis
        directions, all in the camera frame. Needs upper_trunk, lower_trunk and both lower arms;
        the upper arms resolve the front (below).
    gravity : (3,) "down" in the camera frame (normalised here).
    camera_origin : (3,) camera position in the same frame (metres).
    round_ratio : a trunk whose front-back / left-right semi-axis ratio is at least this is
        treated as round; its axes then do not say where its front is.
    min_arm_span_m : least horizontal distance of the upper-arm centres that counts as a
        left-right direction.

    A trunk ellipsoid's vertical axis is the one most aligned with gravity; of the other two,
    the shorter is front-back. An axis has no sign, so it alone gives the angle modulo 180 deg
    (a person turned fully away would look "toward"). The sign comes from the person's own
    left-right: the centres of the upper arms, which hang from the shoulders wherever the
    forearms are, give left, and forward = left x up. The upper trunk's normal takes the sign
    that agrees with that forward; the lower trunk's takes the sign that agrees with the upper
    trunk's (the waist does not twist past 90 deg). Without usable upper arms the upper trunk is
    assumed to face the camera's side (angle 0..90). A round upper trunk takes the arms' forward
    as its normal, a round lower trunk the upper trunk's.
    """
    down = unit_down(gravity)
    origin = vec3("camera_origin", camera_origin)
    upper = _trunk(ellipsoids, "upper_trunk", down)
    lower = _trunk(ellipsoids, "lower_trunk", down)
    left_fore, _, _ = _ellipsoid(ellipsoids, "left_lower_arm")
    right_fore, _, _ = _ellipsoid(ellipsoids, "right_lower_arm")

    hint = _forward_hint(ellipsoids, down, min_arm_span_m=min_arm_span_m)
    if hint is None:
        log.debug("no usable upper arms: assuming the upper trunk faces the camera's side")
        hint = horizontal(origin - upper.centre, down)
    upper_n = hint if upper.roundness >= round_ratio else upper.frontal
    upper_n = upper_n if float(upper_n @ hint) >= 0 else -upper_n
    lower_n = upper_n if lower.roundness >= round_ratio else lower.frontal
    lower_n = lower_n if float(lower_n @ upper_n) >= 0 else -lower_n

    hip_centre = lower.centre - lower.half_height * lower.up
    shoulder_centre = upper.centre + upper.half_height * upper.up
    toward, side = lean_angles_deg(
        hip_centre, shoulder_centre, gravity=down, facing=upper_n, camera_origin=origin
    )
    return classify_components(
        lower_trunk_angle_deg=trunk_angle_deg(
            lower_n, lower.centre, gravity=down, camera_origin=origin
        ),
        upper_trunk_angle_deg=trunk_angle_deg(
            upper_n, upper.centre, gravity=down, camera_origin=origin
        ),
        lean_toward_deg=toward,
        lean_side_deg=side,
        arms_offset_m=arms_offset_m([left_fore, right_fore], upper.centre, origin),
    )
