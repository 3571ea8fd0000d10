"""The hold model's shortcuts on the declaring frame's latency path give numpy's own bits.

`_cov`, `_part_points`, `_norm` and `_cross` replace np.cov, one mask per part, np.linalg.norm
and np.cross where their argument handling cost more than their arithmetic; the published
models must not move by a single bit, so these compare bytes, not tolerances.
"""

from __future__ import annotations

import numpy as np

from schemas.vocab import PARTS
from services.perception.ellipsoids import _cov
from services.perception.hold_model import _cross, _norm, _part_points
from services.perception.segmentation import LABEL


def test_cov_is_numpys_to_the_bit():
    rng = np.random.default_rng(11)
    for n in (2, 3, 31, 1500, 4001):
        q = rng.normal(size=(n, 3)) * [0.1, 0.3, 0.05] + [0.2, -0.4, 2.1]
        assert _cov(q).tobytes() == np.cov(q, rowvar=False).tobytes()
        sub = q[rng.random(n) < 0.7]  # a trimmed subset, as the iteration makes
        if len(sub) >= 2:
            assert _cov(sub).tobytes() == np.cov(sub, rowvar=False).tobytes()


def test_part_points_are_the_masked_rows_in_image_order():
    rng = np.random.default_rng(12)
    labels = rng.choice([0, *[LABEL[p] for p in PARTS], 200], size=(90, 70)).astype(np.uint8)
    points = rng.normal(size=(90, 70, 3)).astype(np.float32)
    points[rng.random((90, 70)) < 0.2] = np.nan  # no depth reading
    got = _part_points(points, labels)
    assert set(got) == set(PARTS)
    for part in PARTS:
        want = points[labels == LABEL[part]]
        want = want[np.isfinite(want[:, 2])]
        assert got[part].dtype == want.dtype and got[part].shape == want.shape
        assert got[part].tobytes() == want.tobytes(), part


def test_norm_and_cross_are_numpys_to_the_bit():
    rng = np.random.default_rng(13)
    for _ in range(200):
        a, b = rng.normal(size=3) * 3, rng.normal(size=3) / 7
        assert _cross(a, b).tobytes() == np.cross(a, b).tobytes()
        assert _norm(a) == float(np.linalg.norm(a))
