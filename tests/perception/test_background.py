"""Depth mixture-of-Gaussians background model on synthetic depth."""

from __future__ import annotations

import numpy as np
import pytest

from services.perception.background import DepthBackgroundModel


def _frames(rng, n=20, h=60, w=80):
    bg = np.full((h, w), 3000.0)
    bg[:, :30] = 2500.0
    out = []
    for i in range(n):
        f = bg + rng.normal(0, 6, (h, w))
        f[:, 60:] = 3500 if i % 2 else 1800  # a flickering two-mode region (e.g. a screen edge)
        f = f.astype(np.uint16)
        f[rng.random((h, w)) < 0.03] = 0  # random dropouts
        f[:5, :5] = 0  # never a reading: unknown
        out.append(f)
    return out


def test_foreground_found_background_kept():
    rng = np.random.default_rng(0)
    m = DepthBackgroundModel().fit(_frames(rng))
    f = _frames(np.random.default_rng(5), n=1)[0]
    f[20:40, 35:50] = 1500  # a person in front
    fg = m.foreground(f)
    assert fg[20:40, 35:50].mean() > 0.97
    fg[20:40, 35:50] = False
    assert fg.mean() < 0.005  # both modes of the bimodal region are background


def test_zero_is_never_foreground_and_unknown_model_reads_as_candidate():
    rng = np.random.default_rng(1)
    m = DepthBackgroundModel().fit(_frames(rng))
    f = np.zeros((60, 80), np.uint16)
    assert not m.foreground(f).any()
    f[:5, :5] = 2000
    assert m.foreground(f)[:5, :5].all()


def test_online_update_absorbs_a_moved_object():
    rng = np.random.default_rng(2)
    m = DepthBackgroundModel(learning_rate=0.05).fit(_frames(rng))
    f = _frames(np.random.default_rng(3), n=1)[0]
    f[30:50, 10:20] = 2000  # a chair moved in
    assert m.foreground(f)[30:50, 10:20].all()
    for _ in range(120):
        m.update(f, np.ones(f.shape, bool))
    assert m.foreground(f)[30:50, 10:20].mean() < 0.1


def test_bad_input():
    with pytest.raises(ValueError, match="frames"):
        DepthBackgroundModel().fit([])
    m = DepthBackgroundModel().fit(_frames(np.random.default_rng(0), n=3))
    with pytest.raises(ValueError, match="depth_mm"):
        m.foreground(np.zeros((10, 10), np.uint16))
    with pytest.raises(ValueError, match="p_fg"):
        DepthBackgroundModel(p_fg=2)


def _bounds(m: DepthBackgroundModel) -> tuple[np.ndarray, np.ndarray]:
    """The accept intervals by the module docstring's formula, over every component and pixel:
    [mu - h, mu + h], h = sigma sqrt(2) erfcinv(p_fg / (K w)), empty where w is 0."""
    from scipy.special import erfcinv

    w = np.clip(m.w_, 1e-12, 1.0)
    half = np.sqrt(m.var_) * np.sqrt(2.0) * erfcinv(np.clip(m.p_fg / (m.k * w), 1e-300, 2.0))
    live = m.w_ > 0
    lo = np.where(live, np.clip(m.mu_ - half, 1, 65535), 65535).astype(np.uint16)
    hi = np.where(live, np.clip(m.mu_ + half, 0, 65535), 0).astype(np.uint16)
    return lo, hi


def test_accept_intervals_follow_the_formula_after_fit_and_row_updates():
    rng = np.random.default_rng(3)
    m = DepthBackgroundModel().fit(_frames(rng))
    assert (m.w_ == 0).any() and (m.w_ > 0).any()  # dead components and live ones
    for lo, hi in zip(_bounds(m), (m.lo_, m.hi_), strict=True):
        np.testing.assert_array_equal(lo, hi)
    frame = _frames(rng, n=1)[0]
    frame[10:20] = 2000  # something new in these rows: a component is seeded there
    m.update(frame, np.ones(frame.shape, bool), rows=slice(10, 20))
    for lo, hi in zip(_bounds(m), (m.lo_, m.hi_), strict=True):
        np.testing.assert_array_equal(lo, hi)
