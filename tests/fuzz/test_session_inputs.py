"""Hostile session folders: a one-line SessionFormatError naming the file and field, eval exit 2."""

from __future__ import annotations

import json

import numpy as np
import pytest

from services.nisa.evaluate import main as eval_main
from services.sensor.session_check import check_session
from services.sensor.session_format import SessionFormatError, SessionReader, SessionWriter
from tests.fuzz.hostile import png_bomb

META = {
    "format": "accessibot-rgbd/1",
    "fps": 30.0,
    "width": 16,
    "height": 12,
    "fx": 14.0,
    "fy": 14.0,
    "cx": 8.0,
    "cy": 6.0,
    "depth_scale": 0.001,
}


def make_session(root, n: int = 3):
    rng = np.random.default_rng(0)
    with SessionWriter(root, META) as w:
        for _ in range(n):
            w.write_frame(
                rng.integers(0, 255, (12, 16, 3), dtype=np.uint8),
                rng.integers(500, 4000, (12, 16), dtype=np.uint16),
            )
    return root


def set_meta(root, **changes):
    meta = json.loads((root / "meta.json").read_text())
    meta.update(changes)
    # json.dumps writes NaN / Infinity as Python's json reads them
    (root / "meta.json").write_text(json.dumps(meta))


def set_frames(root, lines: list[str]):
    (root / "frames.csv").write_text(
        "index,timestamp_s,color,depth\n" + "".join(line + "\n" for line in lines)
    )


def _row(i: int, ts: str | None = None) -> str:
    return f"{i},{ts if ts is not None else i / 30:},color/{i:06d}.png,depth/{i:06d}.png"


CASES = {
    "width 1e12": (lambda r: set_meta(r, width=1e12), "meta.json", "width"),
    "height huge": (lambda r: set_meta(r, width=16384, height=16384), "meta.json", "height"),
    "cx NaN": (lambda r: set_meta(r, cx=float("nan")), "meta.json", "cx"),
    "fps Infinity": (lambda r: set_meta(r, fps=float("inf")), "meta.json", "fps"),
    "meta a list": (lambda r: (r / "meta.json").write_text("[]"), "meta.json", "object"),
    "meta not utf-8": (
        lambda r: (r / "meta.json").write_bytes(b'{"format": "\xff"}'),
        "meta.json",
        "UTF-8",
    ),
    "index 1e12": (
        lambda r: set_frames(r, [_row(0), "1000000000000,0.1,color/000001.png,depth/000001.png"]),
        "frames.csv",
        "index",
    ),
    "header only": (lambda r: set_frames(r, []), "frames.csv", "no frames"),
    "NaN timestamp": (
        lambda r: set_frames(r, [_row(0), _row(1, "nan")]),
        "frames.csv",
        "timestamp_s",
    ),
    "inf timestamp": (lambda r: set_frames(r, [_row(0, "inf")]), "frames.csv", "timestamp_s"),
    "duplicate index": (
        lambda r: set_frames(r, [_row(0), _row(1), _row(1)]),
        "frames.csv",
        "duplicate index 1",
    ),
    "negative index": (lambda r: set_frames(r, [_row(-1)]), "frames.csv", "index"),
    "path outside": (
        lambda r: set_frames(r, ["0,0.0,../../etc/passwd,depth/000000.png"]),
        "frames.csv",
        "color",
    ),
    "frames not utf-8": (
        lambda r: (r / "frames.csv").write_bytes(b"index,\xff\n"),
        "frames.csv",
        "UTF-8",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_bad_session_is_one_line_naming_file_and_field(tmp_path, case, capsys):
    mutate, file, field = CASES[case]
    root = make_session(tmp_path / "s")
    mutate(root)
    with pytest.raises(SessionFormatError) as info:
        SessionReader(root)
    msg = str(info.value)
    assert file in msg and field in msg and "\n" not in msg, msg
    rep = check_session(root)
    assert not rep.ok and file in rep.problems[0]
    assert eval_main([str(root)]) == 2
    err = capsys.readouterr().err
    assert file in err and "Traceback" not in err and err.count("\n") == 1


def test_a_png_bomb_in_a_session_is_refused_undecoded(tmp_path):
    root = make_session(tmp_path / "s")
    (root / "color" / "000001.png").write_bytes(png_bomb(10_000, 10_000))
    reader = SessionReader(root)
    assert reader[0].color_bgr.shape == (12, 16, 3)
    with pytest.raises(
        SessionFormatError,
        match=r"000001.png \(frame 1\): expected 16x12, "
        r"got 10000x10000",
    ):
        reader[1]


def test_the_valid_session_reads(tmp_path):
    root = make_session(tmp_path / "s")
    reader = SessionReader(root)
    assert reader.frame_indices() == [0, 1, 2]
    assert check_session(root).ok
