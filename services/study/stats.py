"""The study's statistics: paired Wilcoxon signed-rank tests and Cronbach's alpha.

Every function returns a plain dict ready for JSON. A statistic that cannot be computed is
``None`` with a ``reason`` beside it, never a made-up number.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any, Sequence

import numpy as np
from scipy import stats

#: NISA level -> rank for paired tests (I least .. IV most accessible).
LEVEL_RANK = {"I": 1, "II": 2, "III": 3, "IV": 4}


def unavailable(reason: str, **extra: Any) -> dict:
    return {"value": None, "reason": reason, **extra}


def wilcoxon_paired(
    first: Sequence[float],
    second: Sequence[float],
    *,
    labels: tuple[str, str] = ("first", "second"),
) -> dict:
    """Two-tailed Wilcoxon signed-rank test of ``second - first`` over paired observations.

    Zero differences are dropped (Wilcoxon's original method), n is the number of the rest.
    ``z``: the normal approximation with the tie correction, signed so that z > 0 when
    ``second`` is larger (scipy.stats gives its magnitude); ``p``: scipy.stats' two-tailed p,
    from the exact distribution when n <= 50 and no two |differences| tie, else from the normal
    approximation (``p_method`` says which);
    ``r = z / sqrt(N)`` (Rosenthal's effect size) with N the number of pairs, zero differences
    included. Fewer than 2 non-zero differences: no test (``z`` and ``p`` None, a ``reason``).
    """
    a = np.asarray(first, dtype=float)
    b = np.asarray(second, dtype=float)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"paired samples must be 1-D and the same length, got {a.shape} and {b.shape}"
        )
    d = b - a
    nonzero = d[d != 0]
    base = {
        "n_pairs": int(d.size),
        "n_nonzero": int(nonzero.size),
        "median_difference": float(np.median(d)) if d.size else None,
        "difference": f"{labels[1]} - {labels[0]}",
        "n_higher": int((d > 0).sum()),
        "n_lower": int((d < 0).sum()),
    }
    if nonzero.size < 2:
        return {
            **base,
            "z": None,
            "p": None,
            "r": None,
            "statistic": None,
            "reason": f"{nonzero.size} non-zero paired difference(s) of {d.size} pairs: "
            "the test needs at least 2",
        }
    ranks = stats.rankdata(np.abs(nonzero))
    w_plus = float(ranks[nonzero > 0].sum())
    approx = stats.wilcoxon(b, a, zero_method="wilcox", correction=False, method="approx")
    n = nonzero.size
    exact = n <= 50 and np.unique(np.abs(nonzero)).size == n
    res = stats.wilcoxon(
        b, a, zero_method="wilcox", correction=False, method="exact" if exact else "approx"
    )
    sign = 1.0 if w_plus > n * (n + 1) / 4 else (-1.0 if w_plus < n * (n + 1) / 4 else 0.0)
    z = sign * abs(float(approx.zstatistic))
    return {
        **base,
        "statistic": float(res.statistic),
        "w_plus": w_plus,
        "z": z,
        "p": float(res.pvalue),
        "p_method": "exact" if exact else "normal approximation",
        "r": z / math.sqrt(d.size),
        "reason": None,
    }


def cronbach_alpha(scores: np.ndarray) -> dict:
    """Cronbach's alpha of a (respondents, items) matrix of ratings.

    alpha = k / (k - 1) * (1 - sum_i var(item_i) / var(sum of items)), sample variances
    (ddof 1); respondents with a missing item (NaN) are left out. Needs k >= 2 items, >= 2
    complete respondents and a total score that varies.
    """
    x = np.asarray(scores, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"scores must be (respondents, items), got shape {x.shape}")
    x = x[~np.isnan(x).any(axis=1)]
    n, k = x.shape
    if k < 2:
        return {
            "alpha": None,
            "n_respondents": n,
            "n_items": k,
            "reason": f"{k} item(s): alpha needs at least 2",
        }
    if n < 2:
        return {
            "alpha": None,
            "n_respondents": n,
            "n_items": k,
            "reason": f"{n} complete respondent(s): alpha needs at least 2",
        }
    total_var = x.sum(axis=1).var(ddof=1)
    if total_var == 0:
        return {
            "alpha": None,
            "n_respondents": n,
            "n_items": k,
            "reason": "every respondent has the same total score",
        }
    alpha = k / (k - 1) * (1.0 - x.var(axis=0, ddof=1).sum() / total_var)
    return {"alpha": float(alpha), "n_respondents": n, "n_items": k, "reason": None}


def most_frequent_level(levels: Sequence[str]) -> str | None:
    """The most frequent NISA level; a tie goes to the less accessible level (no overclaim)."""
    if not levels:
        return None
    counts = Counter(levels)
    best = max(counts.values())
    return min((lv for lv, c in counts.items() if c == best), key=LEVEL_RANK.__getitem__)


def mean_sd(values: Sequence[float]) -> dict:
    """Mean and sample SD (ddof 1) of ``values``; SD None below 2 values."""
    v = np.asarray(values, dtype=float)
    if v.size == 0:
        return {"mean": None, "sd": None, "n": 0, "reason": "no values"}
    return {
        "mean": float(v.mean()),
        "sd": float(v.std(ddof=1)) if v.size > 1 else None,
        "n": int(v.size),
        "reason": None if v.size > 1 else "one value: no SD",
    }
