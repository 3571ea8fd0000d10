"""A forearm the camera does not see over a hold, placed from the one it sees.

A person turned toward one side, or with their hands behind their back, often keeps one forearm
hidden behind the trunk for the whole hold. The reverse tree model then hangs a default forearm
from the elbow (`ellipsoids.complete_tree`), and a learned segmentation labels a few stray pixels
at the trunk's rim as that forearm: either way the arms rule of Table I (the forearms' mean
distance to the camera against the upper trunk's) reads what the model assumed, not the arm.
Most held arm postures are about symmetric, and the forearm hidden by a turned trunk is the
far-side one, so the seen forearm's mirror image about the upper trunk's sagittal plane (the
vertical plane through its centre and its frontal normal) is the better estimate. A turned
trunk moves its two arms' distances in opposite directions by about the shoulder width times
the sine of the turn, and the mirror keeps that; copying the seen forearm's distance would not.

Hidden means fewer pixels over the hold than `HIDDEN_PIXEL_RATIO` of the other forearm's (medians
over the kept frames): a forearm pointing straight at the camera still shows its cross-section,
about a quarter of its side view (7 x 7 against 26 x 7 cm), so it is not taken for hidden.

Frames: OpenCV camera frame, metres; `down` the unit vertical. Pure numpy; no bus.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from .ellipsoids import Ellipsoid
from .trunk import frontal_normal

FOREARMS = ("left_lower_arm", "right_lower_arm")

#: A forearm with fewer pixels than this share of the other's is hidden (see the module
#: docstring for why a fifth: an end-on forearm shows about a quarter).
HIDDEN_PIXEL_RATIO = 0.2


def hidden_forearm(pixels: Mapping[str, float], *, ratio: float = HIDDEN_PIXEL_RATIO) -> str | None:
    """The forearm (a name of FOREARMS) whose pixel count is below `ratio` x the other's, or None
    (both seen, or neither). pixels: each forearm's pixel count over the hold (a median)."""
    left, right = (float(pixels.get(p, 0.0)) for p in FOREARMS)
    if left < ratio * right:
        return FOREARMS[0]
    if right < ratio * left:
        return FOREARMS[1]
    return None


def sagittal_mirror(point: np.ndarray, trunk: Ellipsoid, down: np.ndarray) -> np.ndarray:
    """`point` (3,) reflected about the trunk's sagittal plane: the vertical plane through the
    trunk's centre that holds its frontal normal."""
    down = np.asarray(down, float) / np.linalg.norm(down)
    n = frontal_normal(trunk, down)
    n = n - down * float(n @ down)
    norm = float(np.linalg.norm(n))
    if norm < 1e-9:  # a trunk facing straight up or down: no vertical plane to mirror about
        return np.asarray(point, float)
    lateral = np.cross(-down, n / norm)
    p = np.asarray(point, float)
    return p - 2.0 * float((p - trunk.center) @ lateral) * lateral


def place_hidden_forearm(
    parts: Mapping[str, Ellipsoid], pixels: Mapping[str, float], down: np.ndarray
) -> dict[str, Ellipsoid]:
    """`parts` (the seven ellipsoids of a hold model) with a hidden forearm (`hidden_forearm` of
    the hold's pixel counts) moved to the seen forearm's `sagittal_mirror` about the upper trunk,
    flagged estimated; unchanged when neither or both are hidden, or when the seen forearm or the
    upper trunk is itself an estimate."""
    out = dict(parts)
    hidden = hidden_forearm(pixels)
    if hidden is None:
        return out
    seen = parts.get(FOREARMS[1 - FOREARMS.index(hidden)])
    trunk = parts.get("upper_trunk")
    if seen is None or seen.estimated or trunk is None or trunk.estimated or hidden not in parts:
        return out
    out[hidden] = replace(
        parts[hidden], center=sagittal_mirror(seen.center, trunk, down), estimated=True
    )
    return out
