"""README's first command, `accessibot demo`, end to end in its own process (about a minute)."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from services.behaviour.session_log import read_records

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_demo_runs_both_scenarios_to_its_summary(tmp_path):
    cwd, state = tmp_path / "cwd", tmp_path / "state"
    cwd.mkdir()
    env = {
        k: v for k, v in os.environ.items() if k not in ("ACCESSIBOT_STATE_DIR", "STATE_DIRECTORY")
    }
    env.update(PYTHONPATH=str(ROOT), XDG_STATE_HOME=str(state))
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "demo",
            "--json",
            str(tmp_path / "summary.json"),
            "--max-seconds",
            "240",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env=env,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "finished"
    assert summary["scenarios_done"] == ["robot_tutor", "restaurant_finder"]
    assert summary["behaviour_type"] == "aware"
    assert summary["actions"] >= 20
    assert sum(summary["actions_by_valence"].values()) == summary["actions"]
    assert summary["latency"]["speech_to_action"]["n"] >= 15
    assert summary["frames"]["published"] > 0 and summary["frames"]["processed"] > 0
    assert "=== accessibot demo summary ===" in proc.stdout
    assert list(cwd.iterdir()) == []  # everything in the state folder
    out = Path(summary["output"])
    assert out.parent == state / "accessibot" / "runs" and summary["recording"] is None
    assert not (out / "recording.mcap").exists()  # recorded only with --record
    assert "add --record" in proc.stdout and str(out) in proc.stdout
    assert 'robot: "' in proc.stdout  # shown live, in words
    assert not re.search(r"\[(VI|VII|greeting)\.", proc.stdout)  # no rule tags
    assert not re.search(r"\b1 (poses|holds|messages)\b", proc.stdout)
    pose_lines = re.findall(r"\] pose (\d+): level", proc.stdout)
    assert pose_lines and len(pose_lines) == len(set(pose_lines))  # each pose once
    assert summary["poses_found"] + summary["poses_spurious"] == len(pose_lines)
    assert proc.stdout.rstrip().splitlines()[-1].startswith("accessibot demo: done in")
    logs = [p for p in summary["session_logs"] if p.endswith("demo01.jsonl")]
    assert logs, summary["session_logs"]
    records, bad = read_records(logs[0])
    assert bad == 0
    kinds = {r["type"] for r in records}
    assert {"session", "input", "output", "session_end"} <= kinds
    assert "Alex" not in logs[0]  # pseudonymous file names
    assert (out / "levels.png").stat().st_size > 1000
