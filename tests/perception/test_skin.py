"""Skin colour rule: defaults, thresholds, adaptive variant, UCI figures."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.perception.skin import (
    adaptive_skin_mask,
    remove_small_regions,
    scores,
    skin_mask,
)


def _bgr_of(y: int, cb: int, cr: int) -> np.ndarray:
    ycrcb = np.array([[[y, cr, cb]]], np.uint8)
    return cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2BGR)


def test_defaults_are_chai_ngan_box():
    inside = _bgr_of(150, 100, 150)
    assert skin_mask(inside)[0, 0]
    for cb, cr in ((70, 150), (135, 150), (100, 125), (100, 180)):
        assert not skin_mask(_bgr_of(150, cb, cr))[0, 0], (cb, cr)


def test_thresholds_are_inclusive_and_configurable():
    px = _bgr_of(128, 90, 140)
    ycc = cv2.cvtColor(px, cv2.COLOR_BGR2YCrCb)[0, 0]
    cr, cb = int(ycc[1]), int(ycc[2])
    assert skin_mask(px, cb_min=cb, cb_max=cb, cr_min=cr, cr_max=cr)[0, 0]
    assert not skin_mask(px, cb_min=cb + 1, cb_max=cb + 5, cr_min=cr, cr_max=cr)[0, 0]


def test_bad_parameters_name_themselves():
    img = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(ValueError, match="cb_min"):
        skin_mask(img, cb_min=130)
    with pytest.raises(ValueError, match="bgr"):
        skin_mask(np.zeros((4, 4), np.float32))


def test_adaptive_follows_face_and_rejects_near_colour():
    rng = np.random.default_rng(1)
    face = _bgr_of(120, 112, 150)[0, 0].astype(float)
    near = _bgr_of(120, 96, 165)[0, 0].astype(float)  # inside the fixed box, another chroma
    img = np.zeros((40, 80, 3), float)
    img[:, :40] = face
    img[:, 40:] = near
    img = np.clip(img + rng.normal(0, 1.0, img.shape), 0, 255).astype(np.uint8)
    fixed = skin_mask(img)
    assert fixed[:, :40].mean() > 0.95 and fixed[:, 40:].mean() > 0.95
    seed = np.zeros((40, 80), bool)
    seed[5:35, 5:35] = True
    ad = adaptive_skin_mask(img, seed)
    assert ad[:, :40].mean() > 0.95
    assert ad[:, 40:].mean() < 0.05


def test_remove_small_regions():
    m = np.zeros((30, 30), bool)
    m[2:4, 2:4] = True
    m[10:20, 10:20] = True
    out = remove_small_regions(m, 10)
    assert not out[2:4, 2:4].any() and out[10:20, 10:20].all()


def test_uci_published_figures(shared_dir):
    path = shared_dir / "data" / "skin" / "uci" / "Skin_NonSkin.txt"
    if not path.is_file():
        pytest.skip("UCI skin data not present")
    d = np.loadtxt(path, dtype=np.uint8)
    s = scores(skin_mask(d[:, :3]), d[:, 3] == 1)
    assert s["tpr"] > 0.99
    assert s["fpr"] < 0.02
    assert s["f1"] > 0.96
