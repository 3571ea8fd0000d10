"""Hold-wide model fit helpers and the lean-following trunk midline."""

import numpy as np

from services.perception.hold_model import HoldBuffer, spine_axis
from services.perception.segmentation import _skin_coloured_shirt, _trunk_midline


def test_hold_buffer_decimates_and_resets_on_a_new_run():
    buf = HoldBuffer(keep_hz=5.0)
    pts = np.zeros((4, 4, 3), np.float32)
    lab = np.zeros((4, 4), np.uint8)
    for i in range(30):  # 30 fps for 1 s: about 5 kept
        buf.add(0, i, i / 30.0, pts, lab)
    assert 5 <= len(buf.frames) <= 6
    assert len(buf.since(10)) < len(buf.frames)
    buf.add(31, 31, 31 / 30.0, pts, lab)
    assert [f.frame_index for f in buf.frames] == [31]
    buf.add(None, 32, 32 / 30.0, pts, lab)
    assert buf.frames == []


def test_spine_axis_rejects_short_or_horizontal():
    down = np.array([0.0, 1.0, 0.0])
    assert spine_axis(np.array([0, -0.3, 2.0]), np.array([0, 0.0, 2.0]), down) is not None
    assert spine_axis(np.array([0.3, 0.0, 2.0]), np.array([0, 0.0, 2.0]), down) is None
    assert spine_axis(np.array([0, -0.05, 2.0]), np.array([0, 0.0, 2.0]), down) is None


def test_midline_follows_a_tilted_trunk():
    # A 0.3 m wide band leaning 20 deg sideways: side centre = 0.36 * drop.
    drop = np.repeat(np.linspace(0.3, 0.9, 60)[:, None], 80, axis=1)
    side = np.repeat(np.linspace(-0.4, 0.4, 80)[None, :], 60, axis=0)
    slope = np.tan(np.radians(20))
    cloth = np.abs(side - slope * (drop - 0.6)) < 0.15
    a, b = _trunk_midline(cloth, side, drop, 0.35, 0.85, 0.0, 0.16)
    assert abs(b - slope) < 0.05
    assert abs(a + slope * 0.6) < 0.02


def test_skin_coloured_shirt_needs_most_of_the_chest():
    # A 0.3 m wide trunk between drops 0.35 and 0.85 m; "skin" = a bare forearm across the chest
    # (a 0.1 m band of rows) or, for a skin-coloured shirt, the whole chest.
    drop = np.repeat(np.linspace(0.2, 1.0, 60)[:, None], 80, axis=1)
    side = np.repeat(np.linspace(-0.4, 0.4, 80)[None, :], 60, axis=0)
    body = (np.abs(side) < 0.15) & (drop > 0.3)
    forearm = body & (np.abs(drop - 0.45) < 0.05)
    assert not _skin_coloured_shirt(body, forearm, side, drop, 0.35, 0.85, 0.18, 0)
    assert _skin_coloured_shirt(body, body.copy(), side, drop, 0.35, 0.85, 0.18, 0)
    # Too few pixels (the person far or mostly hidden): no decision.
    few = body & (side > 0.14) & (drop < 0.5)
    assert not _skin_coloured_shirt(few, body, side, drop, 0.35, 0.85, 0.18, 0)
