"""The study's statistics against values computed by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.study.stats import cronbach_alpha, mean_sd, most_frequent_level, wilcoxon_paired


def test_wilcoxon_by_hand_no_ties():
    # differences +1 +2 +3 -4 +5: ranks 1..5, W+ = 11, W- = 4, n = 5
    # z = (11 - 7.5) / sqrt(5*6*11/24); exact two-tailed p = 2 * 7/32 (7 subsets sum <= 4)
    first = [10, 10, 10, 10, 10]
    second = [11, 12, 13, 6, 15]
    w = wilcoxon_paired(first, second)
    z = 3.5 / math.sqrt(13.75)
    assert w["w_plus"] == 11 and w["statistic"] == 4
    assert w["z"] == pytest.approx(z, abs=1e-9)
    assert w["p"] == pytest.approx(0.4375, abs=1e-12)
    assert w["r"] == pytest.approx(z / math.sqrt(5), abs=1e-9)
    assert w["n_higher"] == 4 and w["n_lower"] == 1 and w["reason"] is None
    # the other direction: same |z|, negative sign
    assert wilcoxon_paired(second, first)["z"] == pytest.approx(-z, abs=1e-9)


def test_wilcoxon_ties_and_zeros_by_hand():
    # differences 1 1 2 -2 3 and a zero: ranks 1.5 1.5 3.5 3.5 5, W+ = 11.5, n = 5 non-zero
    # var = 5*6*11/24 - ((2^3-2) + (2^3-2))/48 = 13.5
    first = [0, 0, 0, 0, 0, 0]
    second = [1, 1, 2, -2, 3, 0]
    w = wilcoxon_paired(first, second)
    z = 4.0 / math.sqrt(13.5)
    assert w["n_pairs"] == 6 and w["n_nonzero"] == 5
    assert w["z"] == pytest.approx(z, abs=1e-9)
    assert w["p"] == pytest.approx(math.erfc(z / math.sqrt(2)), abs=1e-9)
    assert w["r"] == pytest.approx(z / math.sqrt(6), abs=1e-9)


def test_wilcoxon_not_computable_has_reason():
    w = wilcoxon_paired([1, 2, 3], [1, 2, 4])
    assert w["z"] is None and w["p"] is None and w["r"] is None
    assert "non-zero" in w["reason"]
    with pytest.raises(ValueError, match="same length"):
        wilcoxon_paired([1, 2], [1])


def test_cronbach_alpha_by_hand():
    # item variances 5/3, 2/3, 5/3 (sum 4); totals 10 14 7 13 (variance 10): 3/2 * (1 - 0.4)
    x = np.array([[3, 4, 3], [5, 5, 4], [2, 3, 2], [4, 4, 5]])
    assert cronbach_alpha(x)["alpha"] == pytest.approx(0.9, abs=1e-12)
    with_gap = np.vstack([x, [np.nan, 1, 1]])
    a = cronbach_alpha(with_gap)
    assert a["alpha"] == pytest.approx(0.9) and a["n_respondents"] == 4


def test_cronbach_alpha_not_computable():
    assert cronbach_alpha(np.ones((5, 1)))["alpha"] is None
    assert "item" in cronbach_alpha(np.ones((5, 1)))["reason"]
    assert cronbach_alpha(np.array([[1, 2]]))["alpha"] is None
    same = cronbach_alpha(np.array([[1, 3], [3, 1], [2, 2]]))
    assert same["alpha"] is None and "same total" in same["reason"]


def test_most_frequent_and_mean_sd():
    assert most_frequent_level(["IV", "II", "IV", "II", "I"]) == "II"  # tie: less accessible
    assert most_frequent_level(["IV", "IV", "II"]) == "IV"
    assert most_frequent_level([]) is None
    m = mean_sd([2, 4, 4, 4, 5, 5, 7, 9])
    assert m["mean"] == 5 and m["sd"] == pytest.approx(math.sqrt(32 / 7))
    assert mean_sd([3])["sd"] is None
