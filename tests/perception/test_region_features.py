"""Table II features against hand-computed values."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.region_features import eccentricity, perimeter_pixels, region_features


def test_features_of_two_rectangles():
    lab = np.zeros((100, 200), np.int32)
    lab[10:20, 20:60] = 1  # 10 x 40 = 400 px
    lab[50:90, 100:110] = 2  # 40 x 10 = 400 px
    f = region_features(lab, [1, 2])
    assert f.shape == (2, 9)
    assert f[:, 0] == pytest.approx([0.5, 0.5])
    assert f[0, 1] == pytest.approx(39.5 / 200) and f[0, 2] == pytest.approx(14.5 / 100)
    # perimeter of a 10x40 block: 2*40 + 2*8 = 96 px, same for both -> shares 0.5
    assert perimeter_pixels(lab[10:20, 20:60] == 1) == 96
    assert f[:, 3] == pytest.approx([0.5, 0.5])
    # moment ellipse of a w x h rectangle: axes ratio w/h -> e = sqrt(1 - (10/40)^2)
    assert f[0, 4] == pytest.approx(np.sqrt(1 - (10 / 40) ** 2), abs=0.01)
    assert list(f[0, 5:]) == pytest.approx([20 / 200, 10 / 100, 59 / 200, 19 / 100])


def test_reference_box_normalisation():
    lab = np.zeros((100, 200), np.int32)
    lab[10:20, 20:60] = 1
    f = region_features(lab, [1], ref_box=(20, 10, 60, 20))
    assert list(f[0, 5:]) == pytest.approx([0.0, 0.0, 39 / 40, 9 / 10])


def test_disc_eccentricity_near_zero():
    yy, xx = np.mgrid[:61, :61]
    disc = (xx - 30) ** 2 + (yy - 30) ** 2 <= 25**2
    assert eccentricity(disc) < 0.05
