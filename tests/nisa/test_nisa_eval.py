"""`accessibot eval` on tiny hand-made session folders (real files in tmp_path)."""

import json

import cv2
import numpy as np
import pytest
from nisa_person import Scene, skeleton_person

from schemas.vocab import KINECT_JOINTS
from services.nisa.evaluate import main
from services.nisa.skeleton_stream import SkeletonLevels, SkeletonLevelTracker

FPS = 10.0
SCENE = Scene(pitch_deg=10.0, hip_w=(0.4, 0.4, 1.8))
# (pose parameters, hold frames, coder's level and finer read off the spec by hand)
SCRIPT = [
    (dict(forearms_forward=0.3), 50, ("IV", 12)),  # T/T upright, arms nearer: IV 12
    (dict(lower_yaw=35, upper_yaw=35), 50, ("I", 2)),  # A/A, arms beside: I 2
    (
        dict(lower_yaw=-30, upper_yaw=-30, forearms_forward=0.2),
        20,
        None,
    ),  # held 2 s only: not static
    (dict(lower_yaw=1, upper_yaw=8, lean_left=15), 55, ("III", 8)),  # T/N leaning left: III 8
    (dict(lower_yaw=8, upper_yaw=-9), 45, ("II", 5)),  # N/N: II 5
]
MOVE = 15  # frames of movement between holds


def joints_array(params: dict) -> np.ndarray:
    j = skeleton_person(SCENE, **params)
    return np.array([j[n] for n in KINECT_JOINTS])


def write_session(root, *, labels=True, script=SCRIPT, gravity=True):
    """meta.json, frames.csv, joints.csv, poses.csv of a scripted person; returns the holds."""
    root.mkdir(parents=True)
    meta = {
        "format": "accessibot-rgbd/1",
        "fps": FPS,
        "width": 4,
        "height": 4,
        "fx": 525.0,
        "fy": 525.0,
        "cx": 1.5,
        "cy": 1.5,
        "depth_scale": 0.001,
    }
    if gravity:
        meta["gravity"] = SCENE.gravity.tolist()
    (root / "meta.json").write_text(json.dumps(meta))
    (root / "color").mkdir()
    (root / "depth").mkdir()
    cv2.imwrite(str(root / "color" / "000000.png"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(root / "depth" / "000000.png"), np.full((4, 4), 1500, np.uint16))
    frames, holds, prev = [], [], None
    for params, n, label in script:
        target = joints_array(params)
        if prev is not None:
            for k in range(1, MOVE + 1):
                frames.append(prev + (target - prev) * k / (MOVE + 1))
        holds.append((len(frames), len(frames) + n - 1, label, params))
        frames += [target] * n
        prev = target
    frames += [joints_array(dict(lower_yaw=90, upper_yaw=90)) + 0.01 * k for k in range(5)]
    with (root / "frames.csv").open("w") as f:
        f.write("index,timestamp_s,color,depth\n")
        for i in range(len(frames)):
            f.write(f"{i},{i / FPS:.4f},color/000000.png,depth/000000.png\n")
    with (root / "joints.csv").open("w") as f:
        f.write("frame,joint,x,y,z\n")
        for i, fr in enumerate(frames):
            for name, (x, y, z) in zip(KINECT_JOINTS, fr, strict=False):
                f.write(f"{i},{name},{x:.5f},{y:.5f},{z:.5f}\n")
    if labels:
        with (root / "poses.csv").open("w") as f:
            f.write("start_frame,end_frame,lower_trunk,upper_trunk,lean,arms,level,finer\n")
            for s, e, label, _ in holds:
                if label:
                    f.write(f"{s},{e},T,T,upright,T,{label[0]},{label[1]}\n")
    return holds, len(frames)


def test_skeleton_eval_end_to_end(tmp_path, capsys):
    holds, n = write_session(tmp_path / "s1")
    out_json, plots = tmp_path / "out" / "r.json", tmp_path / "plots"
    rc = main(
        [
            str(tmp_path / "s1"),
            "--method",
            "skeleton",
            "--json",
            str(out_json),
            "--plots",
            str(plots),
        ]
    )
    assert rc == 0
    r = json.loads(out_json.read_text())
    assert (r["method"], r["sessions"], r["frames"], r["labelled"]) == ("skeleton", 1, n, 4)
    assert (r["detected"], r["matched"], r["spurious"]) == (4, 4, 0)
    assert r["level_agreement"] == 1.0 and r["finer_agreement"] == 1.0 and r["kappa_level"] == 1.0
    assert r["confusion_level"] == [
        [1, 0, 0, 0, 0],
        [0, 1, 0, 0, 0],
        [0, 0, 1, 0, 0],
        [0, 0, 0, 1, 0],
    ]
    assert set(r["per_stage_ms"]) == {"decode", "static_pose", "nisa"} and r["ms_per_frame"] > 0
    detected = r["per_session"][0]["detected"]
    for (s, e, _label, _), d in zip([h for h in holds if h[2]], detected, strict=False):
        assert s - 3 <= d["start_frame"] <= s + 1  # where stillness began, not 4 s later
        assert e - 1 <= d["end_frame"] <= e + 5  # the first movement frames may be within tolerance
    assert "Table V" in capsys.readouterr().out
    pngs = sorted(p.name for p in plots.iterdir())
    assert pngs == ["confusion_skeleton.png", "levels_s1_skeleton.png"]
    assert all((plots / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in pngs)


def test_skeleton_eval_with_kinect_noise_runs_and_is_seeded(tmp_path):
    write_session(tmp_path / "s1")
    reports = []
    for k in range(2):
        out = tmp_path / f"r{k}.json"
        assert (
            main(
                [
                    str(tmp_path / "s1"),
                    "--method",
                    "skeleton",
                    "--noise",
                    "kinect",
                    "--seed",
                    "7",
                    "--json",
                    str(out),
                ]
            )
            == 0
        )
        reports.append(json.loads(out.read_text()))
    a, b = reports
    assert a["variant"] == "kinect noise" and a["labelled"] == 4
    assert a["per_session"] == b["per_session"]


def test_unlabelled_session_gives_detections_only(tmp_path):
    write_session(tmp_path / "real", labels=False, gravity=False)
    out = tmp_path / "r.json"
    assert main([str(tmp_path / "real"), "--method", "skeleton", "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["labelled"] == 0 and r["detected"] == 4 and r["level_agreement"] is None


@pytest.mark.parametrize(
    "argv,message",
    [
        (["/nonexistent/session", "--method", "skeleton"], "no such folder"),
        (["{tmp}/empty", "--method", "skeleton"], "no meta.json"),
        (["{tmp}/s1", "--method", "bogus"], "invalid choice"),
        (["{tmp}/s1", "--method", "multimodal", "--noise", "kinect"], "--noise applies"),
        (["{tmp}/nojoints", "--method", "skeleton"], "no joints.csv"),
    ],
)
def test_errors_are_one_line_with_exit_code_2(tmp_path, capsys, argv, message):
    write_session(tmp_path / "s1")
    (tmp_path / "empty").mkdir()
    write_session(tmp_path / "nojoints")
    (tmp_path / "nojoints" / "joints.csv").unlink()
    rc = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and message in err and "\n" not in err


def test_bad_poses_csv_names_the_line(tmp_path, capsys):
    write_session(tmp_path / "s1")
    p = tmp_path / "s1" / "poses.csv"
    p.write_text(p.read_text() + "10,20,T,T,upright,T,IV,3\n")
    assert main([str(tmp_path / "s1"), "--method", "skeleton"]) == 2
    assert "poses.csv line 6: finer 3 does not belong to level IV" in capsys.readouterr().err


# --- the service's adapter --------------------------------------------------------------------


def test_skeleton_levels_adapter_declares_then_ends(tmp_path):
    from schemas import SkeletonFrame

    levels = SkeletonLevels(hold_s=4.0)
    pose = skeleton_person(SCENE, forearms_forward=0.3)
    moved = skeleton_person(SCENE, lower_yaw=60, upper_yaw=60)
    outs = []
    for i in range(60):
        j = pose if i < 50 else moved
        frame = SkeletonFrame(
            frame_index=i,
            stream_time_s=i / FPS,
            capture_time_s=1000.0 + i / FPS,
            joints={k: tuple(map(float, v)) for k, v in j.items()},
            gravity=tuple(map(float, SCENE.gravity)),
        )
        out = levels.update(frame)
        if out:
            outs.append((i, out))
    assert [i for i, _ in outs] == [40, 51]  # declared after 4 s; ended when movement persisted
    first, last = outs[0][1], outs[1][1]
    assert (first["level"], first["finer"], first["end_frame"]) == ("IV", 12, None)
    assert (last["start_frame"], last["end_frame"]) == (0, 49)
    assert first["components"].arms == "T"


def test_tracker_finish_closes_the_held_pose():
    t = SkeletonLevelTracker(hold_s=1.0, gravity=SCENE.gravity)
    j = joints_array({})
    for i in range(20):
        assert all(r.end_frame is None for r in t.update(i, i / FPS, j))
    (r,) = t.finish()
    assert (r.start_frame, r.end_frame, r.level) == (0, 19, "IV")
