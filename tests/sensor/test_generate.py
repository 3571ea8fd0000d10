import hashlib

import pytest

from services.sensor.generate import main
from services.sensor.session_check import check_session
from services.sensor.session_format import SessionReader


def _digest(root):
    h = hashlib.sha256()
    for p in sorted(root.rglob("*")):
        if p.is_file():
            h.update(str(p.relative_to(root)).encode())
            h.update(p.read_bytes())
    return h.hexdigest()


@pytest.mark.slow
def test_generate_is_deterministic(tmp_path):
    args = ["--sessions", "2", "--seed", "7", "--fps", "10", "--seconds", "2", "--background", "2"]
    assert main([str(tmp_path / "a"), *args]) == 0
    assert main([str(tmp_path / "b"), *args]) == 0
    assert _digest(tmp_path / "a") == _digest(tmp_path / "b")
    assert main([str(tmp_path / "c"), "--sessions", "1", "--seed", "8", *args[4:]]) == 0
    assert _digest(tmp_path / "a" / "session_000") != _digest(tmp_path / "c" / "session_000")


def test_generated_sessions_pass_check(tmp_path, capsys):
    assert main([str(tmp_path), "--seed", "3", "--fps", "3", "--seconds", "14", "--check"]) == 0
    assert "1 ok" in capsys.readouterr().out
    s = tmp_path / "session_000"
    rep = check_session(s)
    assert rep.ok and rep.n_frames == 42
    r = SessionReader(s)
    assert r.gravity is not None and len(r.poses()) >= 1 and len(r.background()) == 10
    assert r[0].labels is not None and len(r.joints()[0]) == 20
    assert (s / "truth" / "script.json").exists()


def test_no_gravity_and_bad_args(tmp_path, capsys):
    assert (
        main([str(tmp_path), "--fps", "5", "--seconds", "1", "--no-gravity", "--background", "0"])
        == 0
    )
    assert SessionReader(tmp_path / "session_000").gravity is None
    assert main([str(tmp_path), "--fps", "5", "--seconds", "1"]) == 2  # exists, no --overwrite
    assert main([str(tmp_path), "--sessions", "0"]) == 2
    assert main([str(tmp_path), "--fps", "x"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(e.startswith("accessibot generate: error:") for e in err)


def _hold_frames_agree(session):
    """Per hold frame of poses.csv: (frames, truth rows agreeing with the row's components,
    frames whose lean recomputed from joints.csv agrees with the row's lean)."""
    import numpy as np

    from services.nisa.components import (
        classify_lean,
        forward_from_left,
        lean_angles_deg,
    )

    r = SessionReader(session)
    truth, joints, down = r.truth(), r.joints(), r.gravity / np.linalg.norm(r.gravity)
    n = same_truth = same_lean = 0
    for row in r.poses():
        for f in range(row["start_frame"], row["end_frame"] + 1):
            j = joints[f]
            # the spec's lean, from joints alone: hip centre -> shoulder centre, sides from the
            # hips' own left
            hip = 0.5 * (j["HipLeft"] + j["HipRight"])
            shoulder = 0.5 * (j["ShoulderLeft"] + j["ShoulderRight"])
            facing = forward_from_left(j["HipLeft"] - j["HipRight"], down)
            lean = classify_lean(*lean_angles_deg(hip, shoulder, gravity=down, facing=facing))
            t = truth[f]
            n += 1
            same_lean += lean == row["lean"]
            same_truth += t["in_hold"] and all(
                t[k] == row[k] for k in ("lower_trunk", "upper_trunk", "lean", "arms", "level")
            )
    return n, same_truth, same_lean


def test_label_margin_labels_follow_the_spec_on_every_hold_frame(tmp_path):
    from services.sensor.world.truth import CODER_MARGINS

    assert (
        main(
            [
                str(tmp_path),
                "--seed",
                "5",
                "--fps",
                "4",
                "--seconds",
                "30",
                "--background",
                "1",
                "--label-margin",
            ]
        )
        == 0
    )
    s = tmp_path / "session_000"
    n, same_truth, same_lean = _hold_frames_agree(s)
    assert n > 60 and same_truth == n and same_lean == n
    m = CODER_MARGINS
    for t in SessionReader(s).truth().values():
        if not t["in_hold"]:
            continue
        for a in (abs(t["lower_trunk_angle_deg"]), abs(t["upper_trunk_angle_deg"])):
            # the sway (tenths of a degree) is all that may eat into the margin
            assert abs(a - 3) > m.toward_deg - 0.5 and abs(a - 15) > m.neutral_deg - 0.5
        tw, sw = abs(t["lean_toward_deg"]), abs(t["lean_side_deg"])
        assert min(abs(tw - 10), abs(sw - 10)) > m.lean_deg - 0.5
        assert abs(abs(t["arms_offset_m"]) - 0.08) > m.arms_m - 0.005


def test_default_labels_agree_with_joints_too(tmp_path):
    assert (
        main([str(tmp_path), "--seed", "6", "--fps", "3", "--seconds", "30", "--background", "1"])
        == 0
    )
    n, same_truth, same_lean = _hold_frames_agree(tmp_path / "session_000")
    assert n > 45 and same_truth == n and same_lean == n


def test_label_margin_changes_the_poses_not_the_person(tmp_path):
    import json

    args = ["--seed", "5", "--fps", "1", "--seconds", "30", "--background", "0"]
    assert main([str(tmp_path / "a"), *args]) == 0
    assert main([str(tmp_path / "b"), *args, "--label-margin"]) == 0
    a, b = (
        json.loads((tmp_path / x / "session_000" / "truth" / "script.json").read_text())
        for x in "ab"
    )
    assert a["body"] == b["body"] and a["camera"] == b["camera"] and a["holds"] != b["holds"]


@pytest.mark.parametrize(
    "argv,names",
    [
        (["--fps", "inf"], "--fps"),
        (["--fps", "1e9"], "--fps"),
        (["--fps", "nan"], "--fps"),
        (["--seconds", "inf"], "--seconds"),
        (["--seconds", "1e9"], "--seconds"),
        (["--background", "1e9"], "--background"),
        (["--background", "100000"], "--background"),
        (["--sessions", "1000000"], "--sessions"),
        (["--seed", "-3"], "--seed"),
        (["--script", "{tmp}/list.json"], "list.json"),
        (["--script", "{tmp}/none.json"], "none.json"),
        (["--script", "{tmp}/noholds.json"], "noholds.json"),
        (["--script", "{tmp}/list.json", "--label-margin"], "--label-margin"),
    ],
)
def test_bad_flags_and_scripts_write_nothing(tmp_path, capsys, argv, names):
    (tmp_path / "list.json").write_text("[]")
    (tmp_path / "noholds.json").write_text('{"holds": []}')
    out = tmp_path / "out"
    assert main([str(out), *(a.replace("{tmp}", str(tmp_path)) for a in argv)]) == 2
    err = capsys.readouterr().err.strip()
    assert names in err and "\n" not in err and err.startswith("accessibot generate: error:")
    assert not out.exists()


def test_default_fps_is_15(tmp_path):
    assert main([str(tmp_path), "--seconds", "0.4", "--background", "0"]) == 0
    r = SessionReader(tmp_path / "session_000")
    assert r.meta.fps == 15.0 and len(r) == 6
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no partial folder


def test_variety_sessions_keep_the_label_margins_and_refuse_a_script(tmp_path, capsys):
    import json

    from services.sensor.world.truth import CODER_MARGINS, clears
    from services.sensor.world.world import SyntheticWorld

    args = ["--seed", "5", "--fps", "2", "--seconds", "24", "--background", "1", "--label-margin"]
    assert main([str(tmp_path / "std"), *args]) == 0
    assert main([str(tmp_path / "var"), *args, "--variety"]) == 0
    s = tmp_path / "var" / "session_000"
    assert check_session(s).ok
    n, same_truth, same_lean = _hold_frames_agree(s)
    assert n > 15 and same_truth == n and same_lean == n
    std, var = (
        json.loads((tmp_path / x / "session_000" / "truth" / "script.json").read_text())
        for x in ("std", "var")
    )
    assert std["body"] != var["body"] and std["camera"] != var["camera"]
    # the written script is the world's: re-rendered from it, mid-hold truth clears the margins
    w = SyntheticWorld(0, 2.0, script=s / "truth" / "script.json")
    assert all(
        clears(w.truth(int((a + b) / 2 * 2.0)).pose, CODER_MARGINS)
        for a, b in w.script.hold_spans()
    )
    (tmp_path / "one.json").write_text(
        (tmp_path / "std" / "session_000" / "truth" / "script.json").read_text()
    )
    assert main([str(tmp_path / "x"), "--script", str(tmp_path / "one.json"), "--variety"]) == 2
    err = capsys.readouterr().err.strip()
    assert "--variety" in err and "\n" not in err and not (tmp_path / "x").exists()


@pytest.mark.parametrize("variety", [False, True])
def test_camera_kinect2_renders_the_same_session_through_a_wider_smaller_image(tmp_path, variety):
    args = ["--seed", "5", "--fps", "5", "--seconds", "2", "--background", "1", "--label-margin"]
    args += ["--variety"] if variety else []
    assert main([str(tmp_path / "k1"), *args]) == 0
    assert main([str(tmp_path / "k2"), *args, "--camera", "kinect2"]) == 0
    k1, k2 = (
        SessionReader(tmp_path / "k1" / "session_000"),
        SessionReader(tmp_path / "k2" / "session_000"),
    )
    assert (k2.intrinsics["width"], k2.intrinsics["height"], k2.intrinsics["fx"]) == (512, 424, 365)
    f1, f2 = k1[0], k2[0]
    assert f1.depth_mm.shape == (480, 640) and f2.depth_mm.shape == (424, 512)
    assert f2.color_bgr.shape == (424, 512, 3) and f2.labels.shape == (424, 512)
    if not variety:  # (a varied mount is drawn again until the camera frames the person)
        # The same person and place: the same script, and the user as near in both.
        s1 = (tmp_path / "k1" / "session_000" / "truth" / "script.json").read_text()
        s2 = (tmp_path / "k2" / "session_000" / "truth" / "script.json").read_text()
        assert s1 == s2
        near = [float(r["user_distance_m"]) for r in (k1.truth()[0], k2.truth()[0])]
        assert abs(near[0] - near[1]) < 1e-6
    assert check_session(tmp_path / "k2" / "session_000").ok
