"""The world's `variety` option: off by default (sessions render as before), seeded, and wider
than the sampled scripts where asked (body, camera, distance, light, a second person)."""

from __future__ import annotations

import numpy as np
import pytest

from services.sensor.world import SyntheticWorld
from services.sensor.world.body import widen_body
from services.sensor.world.world import vary_script


def test_default_world_is_unchanged_by_the_option():
    a = SyntheticWorld(seed=1301, seconds=6.0)
    b = SyntheticWorld(seed=1301, seconds=6.0, variety=False)
    fa, fb = a.render(40), b.render(40)
    assert a.script.to_dict() == b.script.to_dict()
    assert np.array_equal(fa.depth_mm, fb.depth_mm) and np.array_equal(fa.labels, fb.labels)


def test_variety_is_seeded_and_changes_the_world():
    a = SyntheticWorld(seed=1302, seconds=6.0, variety=True)
    b = SyntheticWorld(seed=1302, seconds=6.0, variety=True)
    base = SyntheticWorld(seed=1302, seconds=6.0)
    assert np.array_equal(a.render(30).color_bgr, b.render(30).color_bgr)
    assert a.script.body != base.script.body and a.script.camera != base.script.camera
    assert len(a.script.holds) == len(base.script.holds)


def test_variety_ranges_cover_the_wide_draw():
    rng = np.random.default_rng(5)
    base = SyntheticWorld(seed=1303, seconds=6.0).script
    draws = [vary_script(base, rng) for _ in range(60)]
    z = np.array([s.z for s, _ in draws])
    h = np.array([s.camera.height for s, _ in draws])
    assert z.min() >= 1.0 and z.max() <= 3.0 and z.max() - z.min() > 1.2
    assert h.min() >= 0.75 and h.max() <= 1.55
    assert sum(s.walker is not None and s.walker.z - s.z < 1.3 for s, _ in draws) >= 15
    light = np.array([li for _, li in draws])
    assert np.all(light[:, 1] < 0)  # world +y is down: always from above
    statures = [widen_body(rng).hip_height / 0.92 * 1.75 for _ in range(200)]
    # Leg proportions vary on their own too, so the hip-derived stature spans > 1.40-2.05.
    assert min(statures) < 1.45 and max(statures) > 2.0


@pytest.mark.parametrize("seed", [1304, 1305])
def test_varied_world_renders_a_person(seed):
    w = SyntheticWorld(seed=seed, seconds=6.0, variety=True)
    fr = w.render(len(w) // 2)
    assert fr.depth_mm.shape == (480, 640) and np.isin(fr.labels, range(1, 8)).any()


def test_margins_make_a_varied_world_an_evaluation_session():
    from services.sensor.world.sampling import sample_script
    from services.sensor.world.truth import CODER_MARGINS, clears
    from services.sensor.world.variety import frames_person

    framed_by_chance = 0
    for seed in range(1310, 1314):
        base = sample_script(seed, 30.0, margins=CODER_MARGINS)
        training = SyntheticWorld(seed, 15.0, script=base, variety=True)
        w = SyntheticWorld(seed, 15.0, script=base, variety=True, margins=CODER_MARGINS)
        framed_by_chance += frames_person(training.script, training.intr)
        assert frames_person(w.script, w.intr)
        # the varied person, not the standard world's; the holds' timing kept
        assert w.script.body != base.body and w.script.camera != base.camera
        assert [(h.hold_s, h.transition_s) for h in w.script.holds] == [
            (h.hold_s, h.transition_s) for h in base.holds
        ]
        for start, end in w.script.hold_spans():
            # mid-hold, where the sway is centred; every hold clears the margins on this body
            assert clears(w.truth(int((start + end) / 2 * w.fps)).pose, CODER_MARGINS)
    # framing is what the margins added: the training worlds' mounts often miss the person
    assert framed_by_chance < 4


def test_frames_person_sees_a_person_in_front_but_not_one_beside_the_camera():
    from dataclasses import replace

    from services.sensor.world.variety import frames_person

    w = SyntheticWorld(seed=1320, seconds=6.0)
    assert frames_person(w.script, w.intr)
    assert not frames_person(replace(w.script, x=3.0 * w.script.z), w.intr)
    assert not frames_person(replace(w.script, z=0.4), w.intr)  # head and hips never both in view
