import json

import cv2
import numpy as np
import pytest

from services.sensor.session_check import check_session
from services.sensor.session_format import (
    SessionFormatError,
    SessionReader,
    SessionWriter,
    read_meta,
)

META = {
    "format": "accessibot-rgbd/1",
    "fps": 10.0,
    "width": 32,
    "height": 24,
    "fx": 30.0,
    "fy": 30.0,
    "cx": 15.5,
    "cy": 11.5,
    "depth_scale": 0.001,
}


def _write(tmp_path, n=3, color_format="png", **meta):
    rng = np.random.default_rng(0)
    frames = []
    with SessionWriter(tmp_path / "s", {**META, **meta}, color_format=color_format) as w:
        for _ in range(n):
            c = rng.integers(0, 256, (24, 32, 3), dtype=np.uint8)
            d = rng.integers(0, 5000, (24, 32)).astype(np.uint16)
            lab = rng.integers(0, 5, (24, 32)).astype(np.uint8)
            w.write_frame(c, d, labels=lab)
            frames.append((c, d, lab))
        w.write_background(frames[0][1])
    return tmp_path / "s", frames


def test_round_trip_is_exact(tmp_path):
    path, frames = _write(tmp_path)
    r = SessionReader(path)
    assert len(r) == 3 and r.meta.fps == 10.0 and r.gravity is None
    for i, f in enumerate(r):
        assert f.index == i and f.timestamp_s == pytest.approx(i / 10)
        assert np.array_equal(f.color_bgr, frames[i][0])
        assert np.array_equal(f.depth_mm, frames[i][1])
        assert np.array_equal(f.labels, frames[i][2])
    assert np.array_equal(r[2].depth_mm, frames[2][1])  # random access
    assert np.array_equal(r.background()[0], frames[0][1])
    assert check_session(path).ok


def test_jpeg_colour_and_gravity(tmp_path):
    path, frames = _write(tmp_path, color_format="jpg", gravity=[0.0, 0.8, 0.6])
    r = SessionReader(path)
    assert np.allclose(r.gravity, [0, 0.8, 0.6])
    assert r[0].color_bgr.shape == (24, 32, 3)
    assert (path / "color" / "000000.jpg").exists()


def test_missing_and_corrupt_files_name_file_and_frame(tmp_path):
    path, _ = _write(tmp_path)
    (path / "depth" / "000001.png").unlink()
    (path / "color" / "000002.png").write_bytes(b"not a png")
    r = SessionReader(path)
    with pytest.raises(SessionFormatError) as e:
        r[1]
    msg = str(e.value)
    assert "depth/000001.png" in msg and "frame 1" in msg and "missing" in msg and "\n" not in msg
    with pytest.raises(SessionFormatError, match=r"color/000002.png \(frame 2\).*decoded"):
        r[2]
    with pytest.raises(SessionFormatError):
        list(r)
    skipping = SessionReader(path, on_error="skip")
    assert [f.index for f in skipping] == [0] and skipping.skipped == 2
    problems = check_session(path).problems
    assert len(problems) == 2 and all("\n" not in p for p in problems)


def test_wrong_dtype_and_size(tmp_path):
    path, _ = _write(tmp_path)
    cv2.imwrite(str(path / "depth" / "000000.png"), np.zeros((24, 32), np.uint8))
    cv2.imwrite(str(path / "depth" / "000001.png"), np.zeros((20, 32), np.uint16))
    r = SessionReader(path)
    with pytest.raises(SessionFormatError, match="uint16"):
        r[0]
    with pytest.raises(SessionFormatError, match="32x24, got 32x20"):
        r[1]


def test_bad_meta_and_frames_csv(tmp_path):
    path, _ = _write(tmp_path)
    (path / "meta.json").write_text(json.dumps({**META, "fps": -1}))
    with pytest.raises(SessionFormatError, match="meta.json: fps"):
        read_meta(path)
    (path / "meta.json").write_text("{")
    with pytest.raises(SessionFormatError, match="not valid JSON"):
        SessionReader(path)
    (path / "meta.json").write_text(json.dumps(META))
    (path / "frames.csv").write_text("index,timestamp_s,color,depth\n0,zero,a,b\n")
    with pytest.raises(SessionFormatError, match="frames.csv: line 2"):
        SessionReader(path)
    assert not check_session(path).ok


def test_writer_rejects_wrong_arrays(tmp_path):
    with SessionWriter(tmp_path / "w", META) as w:
        with pytest.raises(ValueError, match="depth_mm"):
            w.write_frame(np.zeros((24, 32, 3), np.uint8), np.zeros((24, 32), np.float32))
    with pytest.raises(ValueError, match="not empty"):
        SessionWriter(tmp_path / "w", META)


def test_check_flags_poses_inconsistent_with_table_iii(tmp_path):
    path, _ = _write(tmp_path, n=50)
    (path / "poses.csv").write_text(
        "start_frame,end_frame,lower_trunk,upper_trunk,lean,arms,level,finer\n"
        "0,44,T,T,upright,T,II,6\n"
    )
    rep = check_session(path)
    assert any("Table III" in p for p in rep.problems)
