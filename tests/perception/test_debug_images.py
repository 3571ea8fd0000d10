"""The Fig. 5-like overlay: ellipsoids projected with the camera's own projection."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from services.geometry.camera import Intrinsics
from services.perception.debug_images import PART_COLOURS, render_debug_image, write_debug_image
from services.perception.ellipsoids import Ellipsoid
from services.perception.pipeline import FrameResult, StaticPoseModel

CAMERA = {"width": 160, "height": 120, "fx": 100.0, "fy": 100.0, "cx": 80.0, "cy": 60.0}


def _result() -> FrameResult:
    head = Ellipsoid("head", np.array([0.0, 0.0, 2.0]), np.array([0.3, 0.2, 0.1]), np.eye(3), 50)
    model = StaticPoseModel(1, 0, 10, None, {"head": head}, np.array([0.0, 1.0, 0.0]))
    return FrameResult(10, 1.0, "ok", static_pose=model)


def test_the_head_ellipsoid_is_drawn_where_the_camera_projects_it(tmp_path):
    black = np.zeros((120, 160, 3), np.uint8)
    img = render_debug_image(black, _result(), CAMERA)
    assert np.array_equal(img, render_debug_image(black, _result(), Intrinsics(**CAMERA)))
    drawn = img[:100].any(axis=2)  # anti-aliased rings; the frame's caption lies below row 100
    ys, xs = np.nonzero(drawn)
    brightest = img[ys, xs].astype(int).sum(axis=1).argmax()
    assert tuple(img[ys[brightest], xs[brightest]]) == PART_COLOURS["head"]
    # Semi-axes 0.3 m (x) and 0.2 m (y) at 2 m: +-15 px and +-10 px about the centre (80, 60).
    assert xs.min() >= 64 and xs.max() <= 96 and abs(xs.min() + xs.max() - 160) <= 2
    assert ys.min() >= 49 and ys.max() <= 71 and abs(ys.min() + ys.max() - 120) <= 2
    assert xs.max() - xs.min() >= 28 and ys.max() - ys.min() >= 18
    out = write_debug_image(tmp_path / "a" / "f.png", black, _result(), CAMERA)
    assert np.array_equal(cv2.imread(str(out)), img)


def test_bad_intrinsics_are_named():
    with pytest.raises(ValueError, match="intrinsics: missing 'fx'"):
        render_debug_image(np.zeros((4, 4, 3), np.uint8), _result(), {"width": 4, "height": 4})
