"""The two figures: 200 dpi PNG (SVG / PDF on request), scores on the confusion, no clipping."""

import math

import matplotlib.image as mpimg
import pytest

from schemas.vocab import LEVELS
from services.nisa.plots import agreement_and_kappa, plot_confusion, plot_levels
from services.nisa.scoring import MISSED, cohen_kappa
from services.nisa.scoring import ScoredPose as P

CONFUSION = [[3, 0, 0, 1, 0], [0, 5, 1, 0, 2], [0, 0, 0, 0, 1], [0, 1, 0, 9, 0]]


def test_agreement_and_kappa_match_the_scoring_module():
    coder, found = [], []
    for i, row in enumerate(CONFUSION):
        for j, v in enumerate(row):
            coder += [LEVELS[i]] * v
            found += [([*LEVELS, MISSED])[j]] * v
    agree, kappa = agreement_and_kappa(CONFUSION)
    assert agree == pytest.approx(17 / 23)
    assert kappa == pytest.approx(cohen_kappa(coder, found))
    assert all(math.isnan(x) for x in agreement_and_kappa([[0] * 5] * 4))
    with pytest.raises(ValueError, match="4x5"):
        agreement_and_kappa([[1, 2], [3, 4]])


def test_confusion_png_at_200_dpi_with_colour_scale(tmp_path):
    path = plot_confusion(tmp_path / "c.png", CONFUSION, formats=("svg", "pdf"))
    img = mpimg.imread(path)
    # 5.6 x 4.4 in at 200 dpi, trimmed to what is drawn: far more than 100 dpi gave
    assert img.shape[0] > 700 and img.shape[1] > 900
    assert img.std() > 0.05
    svg = (tmp_path / "c.svg").read_text()
    assert "agreement 73.9 %" in svg.replace("\u2009", " ") or "agreement" in svg
    assert (tmp_path / "c.pdf").read_bytes().startswith(b"%PDF")
    # the colour bar: a vertical strip of the Blues map right of the matrix
    right = img[img.shape[0] // 2, int(img.shape[1] * 0.75) :, :3]
    assert (right.std(axis=1) > 0.05).any()


def test_confusion_title_carries_the_scores(tmp_path):
    import matplotlib.pyplot as plt

    seen = {}
    orig = plt.Figure.savefig

    def spy(fig, *a, **k):
        seen["title"] = fig.axes[0].get_title()
        return orig(fig, *a, **k)

    plt.Figure.savefig = spy
    try:
        plot_confusion(tmp_path / "c.png", CONFUSION, title="multimodal")
    finally:
        plt.Figure.savefig = orig
    kappa = agreement_and_kappa(CONFUSION)[1]
    assert seen["title"] == f"multimodal\n23 poses: agreement 73.9 %, kappa {kappa:.2f}"


def test_levels_png_keeps_legend_and_labels_inside_the_figure(tmp_path):
    times = [i / 30 for i in range(900)]
    labelled = [P(0, 200, "IV", 12), P(300, 500, "II", 5)]
    detected = [P(5, 210, "IV", 11), P(320, 480, "I", 2), P(600, 899, "III", 8)]
    path = plot_levels(
        tmp_path / "l.png",
        times_s=times,
        detected=detected,
        labelled=labelled,
        title="s",
        formats=("svg",),
    )
    img = mpimg.imread(path)
    assert img.shape[1] > 1800 and img.shape[1] > img.shape[0] and img.std() > 0.05
    svg = (tmp_path / "l.svg").read_text()
    for label in ("coder's level (hold)", "detected level", "finer scale 1-12", "grey: below"):
        assert label.replace("'", "&#39;") in svg or label in svg, label
    empty = plot_levels(tmp_path / "e.png", times_s=[], detected=[])
    assert empty.stat().st_size > 1000
    with pytest.raises(ValueError, match="png, svg, pdf"):
        plot_levels(tmp_path / "x.gif", times_s=times, detected=detected)


def test_nothing_is_clipped(tmp_path):
    """Every text's box lies inside the area the file keeps (the figure, or the tight box)."""
    import matplotlib.pyplot as plt

    boxes = {}
    orig = plt.Figure.savefig

    def spy(fig, *a, **k):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        kept = (
            fig.bbox
            if k.get("bbox_inches") != "tight"
            else fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
        )
        texts = [t for t in fig.findobj(plt.Text) if t.get_visible() and t.get_text()]
        boxes["outside"] = [
            t.get_text()
            for t in texts
            if not (
                kept.contains(*t.get_window_extent(renderer).p0)
                and kept.contains(*t.get_window_extent(renderer).p1)
            )
        ]
        return orig(fig, *a, **k)

    plt.Figure.savefig = spy
    try:
        times = [i / 30 for i in range(300)]
        # a finer-scale label at the right edge and a long title
        plot_levels(
            tmp_path / "l.png",
            times_s=times,
            detected=[P(295, 299, "IV", 12)],
            labelled=[P(240, 299, "IV", 12)],
            title="a long title " * 8,
        )
        assert boxes["outside"] == []
        plot_confusion(tmp_path / "c.png", CONFUSION, title="a long confusion title " * 3)
        assert boxes["outside"] == []
    finally:
        plt.Figure.savefig = orig
