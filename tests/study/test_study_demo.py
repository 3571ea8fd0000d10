"""`accessibot study-demo`: scripted study end to end, its effect found by analyse, and its logs
equal to a bus run of the same scripts."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from schemas import topics
from services.behaviour.service import BehaviourService, BehaviourSettings
from services.behaviour.session_log import read_records
from services.runtime import Service, ServiceSettings, ServiceThread, wait_until
from services.study.analyse import analyse
from services.study.demo import run_study, step_message

SEED = 3
#: Fields that hold clock times or ids derived from them: a bus run stamps wall-clock time.
CLOCK_FIELDS = {"t", "time_s", "tag", "action_id"}


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo") / "study"
    summary = run_study(out, 4, SEED)
    return out, summary


def test_demo_writes_a_study(demo):
    out, summary = demo
    assert sorted(p.name for p in (out / "logs").glob("P*.jsonl")) == [
        "P01.jsonl",
        "P02.jsonl",
        "P03.jsonl",
        "P04.jsonl",
    ]
    assert len(list((out / "scripts").glob("*.json"))) == 8
    plans = set()
    for path in sorted((out / "logs").glob("P*.jsonl")):
        records, bad = read_records(path)
        assert bad == 0
        sessions = [r for r in records if r["type"] == "session"]
        ends = [r["reason"] for r in records if r["type"] == "session_end"]
        assert [s["behaviour_type"] for s in sessions] in (
            ["aware", "non_aware"],
            ["non_aware", "aware"],
        )
        assert ends == ["finished", "finished"]
        plans.add((sessions[0]["behaviour_type"], sessions[0]["scenario_order"][0]))
    assert len(plans) == 4  # the four counterbalanced conditions of a block
    assert summary["poses"] > 40


def test_analyse_finds_the_scripted_effect(demo):
    out, _ = demo
    res = analyse(out)
    t8 = res["table_viii"]
    aware, non = t8["totals"]["aware"], t8["totals"]["non_aware"]
    assert aware["IV"] / aware["total"] > non["IV"] / non["total"]
    assert t8["wilcoxon"]["z"] > 0 and t8["wilcoxon"]["r"] > 0.3
    assert t8["wilcoxon"]["n_pairs"] == 4
    overall = res["table_ix"]["overall"]["mean"]
    assert overall["aware"] > overall["non_aware"]
    assert res["self_report"]["n_pairs"] > 20 and res["self_report"]["percent_matched"] > 50
    assert res["coder_agreement"]["system_vs_coder"] is None


class Wizard(Service):
    """Stands in for the wizard: publishes the script's messages."""

    name = "probe"

    def setup(self) -> None:
        self.pubs = {
            "operator": self.bus.publisher(topics.OPERATOR),
            "speech": self.bus.publisher(topics.SPEECH),
            "level": self.bus.publisher(topics.LEVEL),
        }


def _inputs(path) -> int:
    if not path.exists():
        return 0
    return sum(1 for r in read_records(path)[0] if r["type"] == "input")


def _clockless(rec):
    if isinstance(rec, dict):
        return {k: _clockless(v) for k, v in rec.items() if k not in CLOCK_FIELDS}
    if isinstance(rec, list):
        return [_clockless(v) for v in rec]
    return rec


def test_logs_match_a_bus_run(demo, router, tmp_path):
    out, _ = demo
    pid = "P02"
    log_dir = tmp_path / "logs"
    log = log_dir / f"{pid}.jsonl"
    for session in (1, 2):
        script = json.loads((out / "scripts" / f"{pid}-{session}.json").read_text())
        assert script["seed"] == SEED
        wizard = Wizard(ServiceSettings(connect=[router.endpoint]))
        wizard.open()
        svc = BehaviourService(
            BehaviourSettings(
                connect=[router.endpoint],
                health_period_s=0.5,
                log_dir=log_dir,
                tts=False,
                console=False,
                timeout_s=600,
                seed=SEED,
            )
        )
        try:
            with ServiceThread(svc):
                for pub in wizard.pubs.values():
                    assert wizard.bus.wait_for_subscribers(pub, timeout=5)
                for step in script["steps"]:
                    before = _inputs(log)
                    wizard.pubs[step["topic"]].put(step_message(step))
                    assert wait_until(lambda: _inputs(log) == before + 1, 5), step
        finally:
            wizard.close()
    live, _ = read_records(log)
    offline, _ = read_records(out / "logs" / f"{pid}.jsonl")
    assert len(live) == len(offline)
    assert [_clockless(r) for r in live] == [_clockless(r) for r in offline]
    assert sum(r["type"] == "pose" for r in live) > 5


def test_cli(tmp_path):
    out = tmp_path / "s"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "study-demo",
            str(out),
            "--participants",
            "2",
            "--seed",
            "5",
        ],
        capture_output=True,
        text=True,
        timeout=170,
    )
    assert res.returncode == 0, res.stderr
    assert "Table VIII" in res.stdout and "Table IX" in res.stdout
    doc = json.loads((out / "analysis" / "analysis.json").read_text())
    assert doc["participants"] == ["P01", "P02"]
    again = subprocess.run(
        [sys.executable, "-m", "services.cli", "study-demo", str(out)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert again.returncode == 2 and "not empty" in again.stderr


def test_eight_participants_reach_significance(tmp_path):
    """With 8 participants the scripted effect is found at p < 0.05 (with 4 it cannot be:
    the smallest exact two-tailed p of 4 pairs is 2/16)."""
    run_study(tmp_path / "s8", 8, SEED)
    w = analyse(tmp_path / "s8")["table_viii"]["wilcoxon"]
    assert w["n_pairs"] == 8 and w["z"] > 0 and w["p"] < 0.05
