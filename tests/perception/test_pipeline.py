"""The whole pipeline on a short rendered session, and on bad input.

Accuracy is measured against the renderer's part labels and primitives (truth is read here,
never inside the pipeline) and asserted against loose bounds; the figures are printed (-s).
Development seed only (1000-1999).
"""

from __future__ import annotations

import numpy as np
import pytest

from schemas.vocab import PARTS, SKIN_REGION_CLASSES, TRUTH_LABELS
from services.perception.pipeline import PerceptionPipeline
from services.perception.regions import NOT_SKIN, RegionClassifier
from services.perception.segmenters import make_segmenter

world_mod = pytest.importorskip("services.sensor.world")

SEED = 1234
EVERY = 3  # process at 10 Hz: the detector runs on the stream clock, so this is a real stream
PERSON = [
    i for i, n in enumerate(TRUTH_LABELS) if n not in ("background", "other_person", "furniture")
]


def _box_iou(a, b):
    if a is None or b is None:
        return 0.0
    ix = max(0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0, min(a[3], b[3]) - max(a[1], b[1]))
    u = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - ix * iy
    return ix * iy / u if u else 0.0


def _truth_box(labels, part):
    ys, xs = np.nonzero(labels == TRUTH_LABELS.index(part))
    return None if xs.size < 20 else (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1)


@pytest.fixture(scope="module", params=["learned", "paper"])
def session(request):
    world = world_mod.SyntheticWorld(seed=SEED, fps=30.0, seconds=16.0)
    pipe = PerceptionPipeline(
        world.intrinsics, fps=30.0, gravity=world.gravity, segmenter=make_segmenter(request.param)
    )
    pipe.set_background(world.background_frames(6))
    out = {"iou": [], "box": {p: [] for p in PARTS}, "events": [], "models": [], "states": []}
    for i in range(0, len(world), EVERY):
        fr = world.render(i)
        res = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=i, time_s=fr.time_s)
        out["states"].append(res.state)
        truth = np.isin(fr.labels, PERSON)
        if res.user_mask is not None:
            out["iou"].append((res.user_mask & truth).sum() / (res.user_mask | truth).sum())
        else:
            out["iou"].append(0.0)
        if fr.truth.in_hold and res.state == "ok":
            for p in PARTS:
                out["box"][p].append(_box_iou(res.part_boxes[p], _truth_box(fr.labels, p)))
        out["events"] += res.events
        if res.static_pose is not None:
            pb = world._posed(fr.time_s)[0]
            prims = {p.name: p for p in world._to_cam(pb)[0]}
            out["models"].append((res.static_pose, prims, fr.truth))
    out["rows"] = world.pose_rows()
    return out


@pytest.mark.slow
def test_user_mask_iou(session):
    iou = np.array(session["iou"])
    print(f"\nuser mask IoU median {np.median(iou):.3f} mean {iou.mean():.3f}")
    assert np.median(iou) > 0.85


def test_part_boxes_overlap_truth(session):
    med = {p: float(np.median(v)) for p, v in session["box"].items() if v}
    print("\npart box IoU medians:", {p: round(v, 2) for p, v in med.items()})
    assert med["head"] > 0.6 and med["upper_trunk"] > 0.6 and med["lower_trunk"] > 0.4
    assert np.mean([med[p] for p in PARTS]) > 0.4


def test_static_poses_found_where_labels_say(session):
    rows = session["rows"]
    starts = [e for e in session["events"] if e.kind == "start"]
    hit = set()
    spurious = 0
    for e in starts:
        k = [
            j
            for j, r in enumerate(rows)
            if r["start_frame"] - 15 <= e.start_frame <= r["end_frame"]
        ]
        if k:
            hit.update(k)
        else:
            spurious += 1
    print(f"\nstatic poses: {len(hit)}/{len(rows)} holds found, {spurious} spurious")
    assert len(rows) >= 1
    assert len(hit) / len(rows) >= 0.5
    assert spurious <= 1
    for e in starts:  # declared >= 4 s of stream time after stillness began
        assert e.time_s - e.start_frame / 30.0 >= 4.0 - 1e-6


def test_ellipsoid_centres_near_truth(session):
    assert session["models"], "no static pose declared"
    for model, prims, _ in session["models"]:
        assert set(model.ellipsoids) == set(PARTS)
        for p in ("head", "upper_trunk", "lower_trunk"):
            e = model.ellipsoids[p]
            err = float(np.linalg.norm(e.center - prims[p].centre))
            print(f"\n{p} centre error {err:.3f} m")
            assert err < 0.10
            assert e.axes.shape == (3,) and np.all(e.axes > 0)
            assert np.allclose(e.rotation.T @ e.rotation, np.eye(3), atol=1e-6)


def test_region_model_loads_both_ways():
    a = RegionClassifier()
    b = RegionClassifier(allow_joblib=False)
    assert set(a.classes) <= set(SKIN_REGION_CLASSES) | {NOT_SKIN}
    rng = np.random.default_rng(0)
    f = rng.random((20, a.n_features))
    pa, pb = a.predict(f), b.predict(f)
    assert len(pa) == 20 and all(c in a.classes for c in pa + pb)
    assert b.source.startswith("portable")


def test_region_model_refuses_bad_file(tmp_path):
    p = tmp_path / "bad.json"
    p.write_text("{not json")
    with pytest.raises(ValueError, match="region model"):
        RegionClassifier(p)
    with pytest.raises(ValueError, match="not found"):
        RegionClassifier(tmp_path / "missing.json")


# -- bad input ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_world():
    return world_mod.SyntheticWorld(seed=1235, fps=30.0, seconds=3.0)


def test_bad_inputs_give_states_and_recover(small_world):
    w = small_world
    pipe = PerceptionPipeline(w.intrinsics, fps=30.0, gravity=w.gravity)
    fr = w.render(0)
    assert pipe.process(fr.color_bgr, fr.depth_mm, frame_index=0, time_s=0).state == "no_background"
    pipe.set_background(w.background_frames(4))
    assert pipe.has_background
    zero = np.zeros_like(fr.depth_mm)
    assert pipe.process(fr.color_bgr, zero, frame_index=1, time_s=0.03).state == "empty_depth"
    small = fr.depth_mm[::2, ::2]
    assert (
        pipe.process(fr.color_bgr[::2, ::2], small, frame_index=2, time_s=0.06).state
        == "bad_resolution"
    )
    bg = w.background_frames(1)[0]
    r = pipe.process(fr.color_bgr, bg, frame_index=3, time_s=0.1)
    assert r.state == "no_user" and r.user_mask is None and r.persons == []
    r = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=4, time_s=0.13)
    assert r.state in ("ok", "user_partial") and r.persons[0].is_user
    assert all(k in r.timings_ms for k in ("background", "persons", "segmentation"))
    assert pipe.segmenter.name == "learned" and "skin" not in r.timings_ms
    paper = PerceptionPipeline(
        w.intrinsics, fps=30.0, gravity=w.gravity, segmenter=make_segmenter("paper")
    )
    paper.set_background(w.background_frames(4))
    r = paper.process(fr.color_bgr, fr.depth_mm, frame_index=4, time_s=0.13)
    assert all(k in r.timings_ms for k in ("skin", "regions", "segmentation"))
    assert r.region_classes and r.skin_regions is not None


def test_learns_background_from_stream_start(small_world):
    w = small_world
    pipe = PerceptionPipeline(w.intrinsics, fps=30.0, learn_background_s=0.2)
    bgs = w.background_frames(8)
    fr = w.render(0)
    states = [
        pipe.process(fr.color_bgr, b, frame_index=i, time_s=i / 30).state for i, b in enumerate(bgs)
    ]
    assert states[0] == "learning_background" and pipe.has_background
    r = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=9, time_s=0.3)
    assert r.state in ("ok", "user_partial")


def test_user_half_out_of_frame_is_flagged(small_world):
    w = small_world
    pipe = PerceptionPipeline(w.intrinsics, fps=30.0, gravity=w.gravity)
    bgs = w.background_frames(4)
    pipe.set_background(bgs)
    fr = w.render(0)
    x0, _, x1, _ = pipe.process(fr.color_bgr, fr.depth_mm, frame_index=0, time_s=0).persons[0].bbox
    # Shift the scene so the image's left border cuts the person in half.
    shift = int((x0 + x1) / 2)
    d = np.roll(fr.depth_mm, -shift, axis=1)
    c = np.roll(fr.color_bgr, -shift, axis=1)
    rolled = [np.roll(b, -shift, axis=1) for b in bgs]
    d[:, -shift:] = rolled[0][:, -shift:]
    pipe2 = PerceptionPipeline(w.intrinsics, fps=30.0, gravity=w.gravity)
    pipe2.set_background(rolled)
    r = pipe2.process(c, d, frame_index=0, time_s=0)
    assert r.state in ("user_partial", "no_user")
    if r.state == "user_partial":
        assert r.persons[0].bbox[0] == 0


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="intrinsics"):
        PerceptionPipeline({"width": 640}, fps=30)
    with pytest.raises(ValueError, match="fps"):
        PerceptionPipeline(
            {"width": 640, "height": 480, "fx": 525, "fy": 525, "cx": 320, "cy": 240}, fps=0
        )
