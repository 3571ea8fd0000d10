"""`accessibot eval`'s stage-by-stage figures on a tiny generated session (real files, the real
pipeline): part IoU, the oracle segmentation, the coder's hold timing, component scores."""

import csv
import json
import shutil

import numpy as np
import pytest

from schemas.vocab import PARTS
from services.nisa.eval_components import (
    component_agreement,
    component_errors,
    signed_error,
)
from services.nisa.eval_multimodal import run_multimodal_protocols
from services.nisa.eval_parts import PartIoU
from services.nisa.evaluate import main
from services.nisa.scoring import ScoredPose
from services.nisa.session_io import load_session
from services.sensor.generate import main as generate

VALUES = {
    "lower_trunk_angle_deg",
    "upper_trunk_angle_deg",
    "lean_toward_deg",
    "lean_side_deg",
    "arms_offset_m",
}
COMPONENTS = {"lower_trunk", "upper_trunk", "lean", "arms"}


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    root = tmp_path_factory.mktemp("gen")
    assert (
        generate(
            [
                str(root),
                "--seed",
                "11",
                "--fps",
                "5",
                "--seconds",
                "16",
                "--background",
                "3",
                "--label-margin",
            ]
        )
        == 0
    )
    return root / "session_000"


def _eval(tmp_path, *args):
    out = tmp_path / f"r{len(list(tmp_path.glob('r*.json')))}.json"
    assert main([*map(str, args), "--json", str(out)]) == 0
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def learned(session, tmp_path_factory):
    """The default report (learned segmentation, detect protocol), run once for the module."""
    return _eval(tmp_path_factory.mktemp("learned"), session)


@pytest.mark.slow
def test_part_iou_and_components_in_the_default_report(learned):
    r = learned
    assert (r["holds"], r["segmentation"]) == ("detect", "learned")
    assert set(r["part_iou"]) == {*PARTS, "mean"}
    assert all(0.0 <= v <= 1.0 for v in r["part_iou"].values())
    assert set(r["component_agreement"]) == COMPONENTS
    assert set(r["component_errors"]) <= VALUES
    assert all({"median", "p95_abs", "n"} == set(e) for e in r["component_errors"].values())
    # the existing keys keep their meaning: the default protocol's figures
    d = r["protocols"]["detect"]
    assert (r["level_agreement"], r["matched"], r["labelled"]) == (
        d["level_agreement"],
        d["matched"],
        d["labelled"],
    )
    assert set(r["protocols"]) == {"detect", "labels"}


def test_the_paper_segmenter_on_request(session, learned, tmp_path):
    paper = _eval(tmp_path, session, "--segmenter", "paper")
    assert paper["segmentation"] == "paper"
    # the two segmenters really ran: their part IoU against the same labels differs
    assert paper["part_iou"] != learned["part_iou"]
    assert main([str(session), "--segmenter", "skin"]) == 2


def test_oracle_segmentation_beats_the_pipeline_and_uses_no_other_truth(session, learned, tmp_path):
    oracle = _eval(tmp_path, session, "--segmentation", "truth")
    assert oracle["segmentation"] == "oracle"
    assert oracle["part_iou"]["mean"] > max(0.85, learned["part_iou"]["mean"])
    # Without poses.csv, truth/frames.csv and the script, only truth/labels is left: the
    # oracle's poses are the same.
    bare = tmp_path / "bare"
    shutil.copytree(
        session, bare, ignore=shutil.ignore_patterns("poses.csv", "frames.csv", "script.json")
    )
    shutil.copy(session / "frames.csv", bare / "frames.csv")
    assert not (bare / "truth" / "frames.csv").exists() and (bare / "truth" / "labels").is_dir()
    full = oracle["per_session"][0]["detected"]  # the oracle's poses with every truth file
    alone, none = run_multimodal_protocols(load_session(bare), segmentation="truth")
    assert none is None and full
    assert [(p.start_frame, p.end_frame, p.level, p.finer) for p in alone.detected] == [
        (p["start_frame"], p["end_frame"], p["level"], p["finer"]) for p in full
    ]
    # and without labels there is no oracle
    shutil.rmtree(bare / "truth" / "labels")
    assert main([str(bare), "--segmentation", "truth"]) == 2


def test_the_oracle_reads_the_upper_trunk_from_the_chest_alone(session):
    from services.nisa.eval_multimodal import CurrentLabels, _pipeline
    from services.perception.truth_segmenter import SHOULDER_WEIGHT

    s = load_session(session)
    oracle = _pipeline(s, "truth", CurrentLabels(), "learned")
    default = _pipeline(s, "pipeline", CurrentLabels(), "learned")
    assert oracle.config.hold.shoulder_weight == SHOULDER_WEIGHT == 0.0
    assert default.config.hold.shoulder_weight == 0.5


def test_coder_hold_timing_scores_every_labelled_pose_at_its_frames(session, tmp_path):
    r = _eval(tmp_path, session, "--holds", "labels", "--segmentation", "truth")
    labels = r["per_session"][0]["labelled"]
    got = r["per_session"][0]["detected"]
    assert r["holds"] == "labels" and r["matched"] == r["labelled"] == len(labels) >= 2
    assert [(d["start_frame"], d["end_frame"]) for d in got] == [
        (lab["start_frame"], lab["end_frame"]) for lab in labels
    ]
    assert (
        r["spurious"] == 0 and r["level_agreement"] == r["protocols"]["labels"]["level_agreement"]
    )
    # One run gives both protocols pose by pose, each beside the generator's values it is
    # scored against.
    assert r["protocols"]["labels"]["per_session"] == r["per_session"]
    detect = r["protocols"]["detect"]["per_session"][0]
    assert detect["labelled"] == labels and len(detect["assigned"]) == len(labels)
    truth = r["per_session"][0]["truth"]
    assert len(truth) == len(labels) == len(detect["truth"])
    with open(session / "truth" / "frames.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    start, end = labels[0]["start_frame"], labels[0]["end_frame"]
    first = [float(x["lower_trunk_angle_deg"]) for x in rows if start <= int(x["index"]) <= end]
    assert truth[0]["lower_trunk_angle_deg"] == pytest.approx(float(np.median(first)))


def test_exact_skeleton_at_coder_timing_measures_the_truth(session, tmp_path):
    """The exact joints are the truth's own body: every component agrees and the signed errors
    are near zero (the error's sign conventions match the generator's)."""
    r = _eval(tmp_path, session, "--method", "skeleton", "--holds", "labels")
    assert r["segmentation"] is None and "part_iou" not in r
    assert r["component_agreement"] == {c: 1.0 for c in COMPONENTS}
    e = r["component_errors"]
    assert set(e) == VALUES
    assert abs(e["lean_toward_deg"]["median"]) < 0.3 and abs(e["lean_side_deg"]["median"]) < 0.3
    assert e["upper_trunk_angle_deg"]["p95_abs"] < 1.0
    assert e["arms_offset_m"]["p95_abs"] < 0.03


def test_part_iou_is_absent_without_truth_labels(session, tmp_path):
    bare = tmp_path / "nolabels"
    shutil.copytree(session, bare)
    shutil.rmtree(bare / "truth" / "labels")
    r = _eval(tmp_path, bare, "--method", "skeleton")
    assert "part_iou" not in r


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--method", "skeleton", "--segmentation", "truth"], "--segmentation applies"),
        (["--segmentation", "oracle"], "invalid choice"),
        (["--holds", "both"], "invalid choice"),
    ],
)
def test_bad_stage_flags_are_one_line_errors(session, capsys, argv, message):
    assert main([str(session), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


# --- pure parts ---------------------------------------------------------------------------


def test_part_iou_pools_pixels_over_frames():
    iou = PartIoU()
    truth = np.zeros((4, 6), np.uint8)
    truth[:, :3] = 1  # head: 12 pixels
    truth[:, 3:] = 9  # a non-part label (hands) counts as none
    pred = np.zeros((4, 6), np.uint8)
    pred[:, :2] = 1  # 8 of the 12
    pred[0, 5] = 2  # one upper-trunk pixel where the truth has none
    iou.add(pred, truth)
    iou.add(None, truth)  # a frame where no user was found: all union
    r = iou.result()
    assert r["head"] == pytest.approx(8 / 24)
    assert r["upper_trunk"] == 0.0 and set(r) == {"head", "upper_trunk", "mean"}
    assert r["mean"] == pytest.approx((8 / 24) / 2)
    assert PartIoU().result() is None


def test_component_errors_use_absolute_trunk_angles_and_signed_leans():
    lab = ScoredPose(
        0, 9, "IV", 12, {"lower_trunk": "T", "upper_trunk": "N", "lean": "upright", "arms": "T"}
    )
    det = ScoredPose(
        0,
        9,
        "IV",
        11,
        {
            "lower_trunk": "T",
            "upper_trunk": "T",
            "lean": "upright",
            "arms": "N",
            "lower_trunk_angle_deg": 2.0,
            "upper_trunk_angle_deg": 1.0,
            "lean_toward_deg": -3.0,
            "lean_side_deg": 1.0,
            "arms_offset_m": -0.05,
        },
    )
    truth = {
        "lower_trunk_angle_deg": -1.5,
        "upper_trunk_angle_deg": -5.0,
        "lean_toward_deg": -1.0,
        "lean_side_deg": 2.0,
        "arms_offset_m": -0.12,
    }
    pairs = [(lab, det, truth), (lab, None, truth)]
    assert component_agreement(pairs) == {
        "lower_trunk": 0.5,
        "upper_trunk": 0.0,
        "lean": 0.5,
        "arms": 0.0,
    }
    e = component_errors(pairs)
    assert e["lower_trunk_angle_deg"]["median"] == pytest.approx(0.5)
    assert e["upper_trunk_angle_deg"]["median"] == pytest.approx(-4.0)
    assert e["lean_toward_deg"]["median"] == pytest.approx(-2.0)
    assert e["arms_offset_m"]["median"] == pytest.approx(0.07) and e["arms_offset_m"]["n"] == 1
    assert signed_error("lean_side_deg", -1.0, 1.0) == -2.0


def test_truth_segmenter_keeps_the_users_parts_on_the_views_grid():
    from services.perception.part_segmenter import PartSegmenter, UserView
    from services.perception.truth_segmenter import TruthSegmenter

    rng = np.random.default_rng(3)
    truth = rng.integers(0, 15, (40, 50)).astype(np.uint8)  # parts, hair, hands, furniture...
    box = (10, 5, 35, 30)  # x0, y0, x1, y1: 25 x 25 pixels
    user = np.zeros((25, 25), bool)
    user[:, 3:20] = True
    seen = []

    def labels_of(i):
        seen.append(i)
        return truth if i == 7 else None

    seg = TruthSegmenter(labels_of)
    assert isinstance(seg, PartSegmenter) and seg.name == "oracle"
    view = UserView(
        7,
        0.7,
        np.zeros((40, 50, 3), np.uint8),
        np.ones((40, 50), np.uint16),
        box,
        user,
        np.zeros((25, 25, 3), np.float32),
        None,
        None,
        1.5,
        525.0,
        525.0,
        2,
    )
    timings = {}
    out = seg.segment(view, timings).segmentation
    assert out.labels.shape == (13, 13) and out.scale == 2 and out.box == box
    crop = truth[5:30, 10:35][::2, ::2]
    keep = user[::2, ::2] & (crop >= 1) & (crop <= 7)
    assert np.array_equal(out.labels, np.where(keep, crop, 0))
    assert "segmentation" in timings and seen == [7]
    # a frame without labels: an empty segmentation, counted
    from dataclasses import replace

    empty = seg.segment(replace(view, frame_index=8), {}).segmentation
    assert empty.labels.shape == (13, 13) and not empty.labels.any() and seg.missing == 1


@pytest.mark.parametrize(
    "argv,message",
    [
        (["--seed", "-1"], "--seed must be >= 0"),
        (["--json", "{tmp}"], "--json"),
        (["--plots", "{tmp}/file"], "--plots"),
    ],
)
def test_output_flags_fail_before_the_run(session, tmp_path, capsys, argv, message):
    (tmp_path / "file").write_text("x")
    assert (
        main(
            [
                str(session),
                "--method",
                "skeleton",
                *(a.replace("{tmp}", str(tmp_path)) for a in argv),
            ]
        )
        == 2
    )
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_a_session_without_background_frames_is_read_above_the_floor(
    session, learned, tmp_path, caplog
):
    # background/ is optional in the session format: without it the poses are still read
    bare = tmp_path / "no_background"
    shutil.copytree(session, bare)
    shutil.rmtree(bare / "background")
    with caplog.at_level("WARNING", logger="services.nisa.eval_multimodal"):
        r = _eval(tmp_path, bare)
    assert any("no background/ frames" in m for m in caplog.messages)
    assert r["labelled"] == learned["labelled"] > 0
    assert r["matched"] == learned["matched"] > 0
    assert abs(r["part_iou"]["mean"] - learned["part_iou"]["mean"]) < 0.05
