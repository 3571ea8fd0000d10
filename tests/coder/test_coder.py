"""The coder tool: work list, Table III, files, agreement, and the page in headless Chromium."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
import urllib.error
import urllib.request
from datetime import datetime, timezone

import pytest

from services.coder.poses import (
    CoderError,
    agreement,
    code_pose,
    coder_file,
    read_coder_rows,
    session_poses,
    write_coder_rows,
)
from services.coder.server import CoderServer
from tests.chromium import run_page


def test_work_list(session):
    poses = session_poses(session)
    assert [(p.pose_id, p.start_frame, p.end_frame) for p in poses] == [(0, 2, 5), (1, 7, None)]
    # the middle of the hold; an open pose 2 s (20 frames) in, clamped to the last frame
    assert [p.shown_frame for p in poses] == [3, 9]
    assert poses[0].participant_id == "P04" and poses[0].behaviour_type == "aware"


def test_bad_sessions(tmp_path, session):
    with pytest.raises(CoderError, match="no meta.json"):
        session_poses(tmp_path)
    (session / "live" / "levels.csv").unlink()
    with pytest.raises(CoderError, match="no live/levels.csv"):
        session_poses(session)


def test_table_iii_and_files(session):
    p0, p1 = session_poses(session)
    t = datetime(2026, 1, 2, 3, 4, 5, tzinfo=timezone.utc)
    rows = [
        code_pose(p0, "A", lower_trunk="N", upper_trunk="T", lean="back", arms="T", now=t),
        code_pose(p1, "A", lower_trunk="A", upper_trunk="A", lean="upright", arms="N", now=t),
    ]
    assert [(r["level"], r["finer"]) for r in rows] == [("III", 9), ("I", 2)]
    path = coder_file(session, "A")
    write_coder_rows(path, rows[::-1])
    back = read_coder_rows(path)
    assert [r["pose_id"] for r in back] == [0, 1] and back[0]["coded_at"] == t.isoformat()
    assert sorted(p.name for p in session.iterdir()) == [
        "coders",
        "color",
        "depth",
        "frames.csv",
        "live",
        "meta.json",
    ]  # nothing else touched
    with pytest.raises(CoderError, match="lean 'sideways'"):
        code_pose(p0, "A", lower_trunk="T", upper_trunk="T", lean="sideways", arms="N")
    text = path.read_text().replace(",III,9,", ",IV,12,")
    path.write_text(text)
    with pytest.raises(CoderError, match="does not follow"):
        read_coder_rows(path)


def test_agreement_by_hand(tmp_path, session):
    poses = session_poses(session)
    # A: IV, II; B: IV, IV -> level agreement 1/2; kappa: po 1/2, pe 1/2 * 1 = 1/2 -> 0
    a = [
        code_pose(poses[0], "A", lower_trunk="T", upper_trunk="T", lean="upright", arms="N"),
        code_pose(poses[1], "A", lower_trunk="N", upper_trunk="N", lean="upright", arms="N"),
    ]
    b = [
        code_pose(poses[0], "B", lower_trunk="T", upper_trunk="T", lean="upright", arms="T"),
        code_pose(poses[1], "B", lower_trunk="T", upper_trunk="T", lean="upright", arms="N"),
    ]
    write_coder_rows(tmp_path / "a.csv", a)
    write_coder_rows(tmp_path / "b.csv", b)
    res = agreement(tmp_path / "a.csv", tmp_path / "b.csv")
    assert res["n_poses"] == 2 and res["level_agreement"] == 0.5
    assert res["finer_agreement"] == 0.0 and res["kappa_level"] == pytest.approx(0.0)
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "code",
            "--agreement",
            str(tmp_path / "a.csv"),
            str(tmp_path / "b.csv"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0 and json.loads(out.stdout)["level_agreement"] == 0.5
    bad = subprocess.run(
        [sys.executable, "-m", "services.cli", "code", str(tmp_path / "nope")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2 and "not a session folder" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1


@pytest.fixture
def server(session):
    s = CoderServer(session_poses(session), "A").start()
    yield s
    s.stop()


def _status(url, headers=None, data=None):
    req = urllib.request.Request(
        url, headers=headers or {}, data=data, method="POST" if data is not None else "GET"
    )
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status
    except urllib.error.HTTPError as exc:
        return exc.code


def test_access_needs_the_token(server):
    assert _status(server.url + "api/poses") == 401
    token = server.policy.token_for("coder")
    auth = {"Authorization": f"Bearer {token}"}
    assert _status(server.url + "api/poses", auth) == 200
    body = json.dumps(
        {"lower_trunk": "T", "upper_trunk": "T", "lean": "upright", "arms": "N"}
    ).encode()
    evil = {**auth, "Origin": "http://evil.example", "Content-Type": "application/json"}
    assert _status(server.url + "api/code/0", evil, body) == 403
    assert _status(server.url + "api/poses", {**auth, "Host": "rebound.example"}) == 421


def test_coding_in_chromium(server, session):
    async def scenario(page, errors):
        fn = page.wait_for_function
        await page.goto(server.token_url())
        await fn("document.querySelectorAll('#list li').length === 2", timeout=10000)
        assert "token=" not in page.url  # the token went into a cookie
        await fn("document.getElementById('frame').naturalWidth === 64")
        for key in ("e", "d", "2", "c"):
            await page.keyboard.press(key)
        await page.keyboard.press("Enter")
        await fn("document.getElementById('progress').textContent.startsWith('1 of')")
        await page.keyboard.press("v")  # depth on request
        await fn("document.getElementById('frame').src.includes('kind=depth')")
        await fn("document.getElementById('frame').naturalWidth === 64")
        for key in ("q", "a", "3", "z"):
            await page.keyboard.press(key)
        await page.keyboard.press("Enter")
        await fn("document.getElementById('progress').textContent.startsWith('2 of')")
        result = await page.text_content("#result")
        await page.reload()  # the answers are on disk: a new page shows them
        await fn("document.getElementById('progress').textContent.startsWith('2 of')")
        return result, errors

    result, errors = run_page(scenario)
    assert "level I, finer 1" in result and errors == []
    with open(coder_file(session, "A"), newline="") as f:
        rows = list(csv.DictReader(f))
    assert [
        (
            r["pose_id"],
            r["lower_trunk"],
            r["upper_trunk"],
            r["lean"],
            r["arms"],
            r["level"],
            r["finer"],
            r["coder"],
        )
        for r in rows
    ] == [
        ("0", "T", "T", "forward", "T", "IV", "12", "A"),
        ("1", "A", "A", "back", "A", "I", "1", "A"),
    ]


def test_labels_for_eval(session):
    from services.sensor.session_format import SessionReader

    p0, p1 = session_poses(session)
    write_coder_rows(
        coder_file(session, "A"),
        [
            code_pose(p0, "A", lower_trunk="T", upper_trunk="N", lean="left", arms="A"),
            code_pose(p1, "A", lower_trunk="N", upper_trunk="N", lean="upright", arms="T"),
        ],
    )
    res = subprocess.run(
        [sys.executable, "-m", "services.cli", "code", str(session), "--coder", "A", "--labels"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 0, res.stderr
    labels = SessionReader(session).poses()
    # Table III: T/N with a side lean is III (arms A: 7); N/N is II (arms T: 6); the open pose
    # ends at the last frame
    assert [(r["start_frame"], r["end_frame"], r["level"], r["finer"]) for r in labels] == [
        (2, 5, "III", 7),
        (7, 9, "II", 6),
    ]
    res = subprocess.run(
        [sys.executable, "-m", "services.cli", "code", str(session), "--coder", "B", "--labels"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "coder 'B' has coded no pose" in res.stderr
