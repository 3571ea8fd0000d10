"""Evaluation figures: level confusion matrix and level-over-time per session (Agg).

Each figure is written at 200 dpi as PNG, or SVG / PDF when ``path`` ends so; ``formats`` adds
copies in other formats beside it (``plot_confusion("c.png", m, formats=("svg", "pdf"))``).
Everything drawn stays inside the saved figure (bbox "tight"), legends sit outside the axes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from schemas.vocab import LEVELS  # noqa: E402
from services.nisa.scoring import MISSED, ScoredPose  # noqa: E402

DPI = 200
FORMATS = ("png", "svg", "pdf")


def agreement_and_kappa(confusion: Sequence[Sequence[int]]) -> tuple[float, float]:
    """Level agreement and Cohen's kappa of a (4, 5) confusion (rows coder I..IV, columns
    detected I..IV then missed): a missed pose is a disagreement and the category "missed" in
    kappa, as scoring.py counts them. NaN when there is nothing (or nothing to tell apart)."""
    m = np.asarray(confusion, float)
    if m.shape != (len(LEVELS), len(LEVELS) + 1):
        raise ValueError(f"confusion must be {len(LEVELS)}x{len(LEVELS) + 1}, got {m.shape}")
    n = m.sum()
    if n == 0:
        return math.nan, math.nan
    square = np.vstack([m, np.zeros((1, m.shape[1]))])  # the coder never says "missed"
    p_o = np.trace(square) / n
    p_e = float(square.sum(axis=1) @ square.sum(axis=0)) / (n * n)
    kappa = (p_o - p_e) / (1.0 - p_e) if p_e < 1.0 else math.nan
    return float(p_o), float(kappa)


def _save(fig, path: Path, formats: Sequence[str]) -> Path:
    suffix = path.suffix.lower().lstrip(".")
    if suffix not in FORMATS:
        raise ValueError(f"{path}: figures are written as {', '.join(FORMATS)}")
    for fmt in dict.fromkeys([suffix, *formats]):
        if fmt not in FORMATS:
            raise ValueError(f"format {fmt!r}: one of {', '.join(FORMATS)}")
        fig.savefig(path.with_suffix("." + fmt), dpi=DPI, bbox_inches="tight", format=fmt)
    return path


def plot_confusion(
    path: str | Path,
    confusion: Sequence[Sequence[int]],
    *,
    title: str = "",
    formats: Sequence[str] = (),
) -> Path:
    """Write the (4, 5) level confusion matrix (rows coder I..IV, columns detected + missed),
    with its pose count, level agreement and Cohen's kappa, and a colour scale of the counts."""
    path = Path(path)
    agree, kappa = agreement_and_kappa(confusion)
    n = int(np.asarray(confusion).sum())
    fig, ax = plt.subplots(figsize=(5.6, 4.4))
    try:
        im = ax.imshow(confusion, cmap="Blues", vmin=0)
        bar = fig.colorbar(im, ax=ax, fraction=0.046, pad=0.04)
        bar.set_label("poses")
        top = max((max(row) for row in confusion), default=0)
        for i, row in enumerate(confusion):
            for j, v in enumerate(row):
                ax.text(
                    j,
                    i,
                    str(v),
                    ha="center",
                    va="center",
                    color="white" if v > top / 2 else "black",
                )
        ax.set_xticks(range(len(LEVELS) + 1), [*LEVELS, MISSED])
        ax.set_yticks(range(len(LEVELS)), LEVELS)
        ax.set_xlabel("detected level")
        ax.set_ylabel("coder's level")
        scores = (
            f"{n} poses: agreement {100 * agree:.1f} %, kappa {kappa:.2f}"
            if n and not math.isnan(kappa)
            else f"{n} poses"
        )
        ax.set_title(f"{title or 'accessibility level confusion'}\n{scores}", fontsize=10)
        return _save(fig, path, formats)
    finally:
        plt.close(fig)


def plot_levels(
    path: str | Path,
    *,
    times_s: Sequence[float],
    detected: Sequence[ScoredPose],
    labelled: Sequence[ScoredPose] | None = None,
    title: str = "",
    labelled_name: str = "coder's level",
    formats: Sequence[str] = (),
) -> Path:
    """Write a level-over-time chart: the coder's holds (wide, grey, finer-scale value below)
    and the detected poses (narrow, red, finer-scale value above). ``labelled_name`` names the
    grey series in the legend (e.g. "ground truth" for synthetic labels).

    times_s : frame index -> timestamp (s); poses' frames index into it.
    """
    path = Path(path)
    n = len(times_s)

    def span(p: ScoredPose) -> tuple[float, float]:
        a = times_s[min(max(p.start_frame, 0), n - 1)]
        b = times_s[min(max(p.end_frame, 0), n - 1)]
        return a, b

    fig, ax = plt.subplots(figsize=(9, 3.4))
    try:
        for p in labelled or []:
            a, b = span(p)
            y = LEVELS.index(p.level) + 1
            ax.plot([a, b], [y, y], color="0.6", lw=10, solid_capstyle="butt")
            ax.text(a, y - 0.32, str(p.finer), fontsize=7, color="0.35", va="center")
        for p in detected:
            a, b = span(p)
            y = LEVELS.index(p.level) + 1
            ax.plot([a, b], [y, y], color="tab:red", lw=3, solid_capstyle="butt")
            ax.text(a, y + 0.28, str(p.finer), fontsize=7, color="tab:red", va="center")
        ax.set_yticks(range(1, len(LEVELS) + 1), LEVELS)
        ax.set_ylim(0.4, len(LEVELS) + 0.6)
        if n:
            ax.set_xlim(times_s[0], max(times_s[-1], times_s[0] + 1e-3))
        ax.set_xlabel("time (s)")
        ax.set_ylabel("accessibility level")
        ax.set_title(title)
        ax.grid(axis="x", alpha=0.3)
        handles = [
            Line2D([], [], color="0.6", lw=8, label=f"{labelled_name} (hold)"),
            Line2D([], [], color="tab:red", lw=3, label="detected level"),
            Line2D(
                [],
                [],
                ls="",
                marker="$7$",
                color="0.35",
                ms=7,
                label="finer scale 1-12\n(grey: below, red: above)",
            ),
        ]
        ax.legend(
            handles=handles if labelled else handles[1:],
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize=8,
            frameon=False,
        )
        return _save(fig, path, formats)
    finally:
        plt.close(fig)
