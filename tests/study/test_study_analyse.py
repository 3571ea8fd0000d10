"""`accessibot analyse` on a small hand-made study against statistics computed by hand."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import pytest

from services.study.analyse import analyse
from services.study.questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    SELF_REPORT_COLUMNS,
    load_instruments,
    write_rows,
)

# participant -> behaviour type -> [(pose_id, level, finer, stage)], a repeated id is a refit
POSES = {
    "P1": {
        "non_aware": [(0, "II", 5, "greeting"), (1, "II", 5, "greeting"), (2, "IV", 11, "food")],
        "aware": [(0, "II", 5, "greeting"), (0, "IV", 11, "greeting"), (1, "IV", 12, "food")],
    },
    "P2": {
        "non_aware": [(0, "I", 2, "greeting"), (1, "II", 4, "food")],
        "aware": [(0, "II", 6, "greeting"), (1, "IV", 10, "food"), (2, "IV", 10, "food")],
    },
    "P3": {
        "non_aware": [(0, "IV", 11, "greeting")],
        "aware": [(0, "II", 5, "greeting"), (1, "IV", 11, "food")],
    },
}
# construct -> behaviour type -> participant -> item ratings (one robot_tutor form each)
ANSWERS = {
    "warmth": {
        "non_aware": {"P1": [3, 3], "P2": [2, 3], "P3": [4, 4]},
        "aware": {"P1": [4, 5], "P2": [4, 4], "P3": [5, 5]},
    },
    "skill": {
        "non_aware": {"P1": [5, 1], "P2": [1, 5], "P3": [3, 4]},
        "aware": {"P1": [4, 4], "P2": [3, 3], "P3": [5, 5]},
    },
}


def _write_log(path, pid):
    recs, t = [], 1000.0
    for bt, poses in POSES[pid].items():
        recs.append(
            {
                "type": "session",
                "t": t,
                "participant_id": pid,
                "tag": f"{pid}{bt}",
                "behaviour_type": bt,
                "scenario_order": ["restaurant_finder"],
            }
        )
        for stage in ("greeting", "food"):
            recs.append(
                {
                    "type": "state",
                    "t": t,
                    "behaviour_type": bt,
                    "state": {"status": "running", "scenario": "restaurant_finder", "stage": stage},
                }
            )
            for pose_id, level, finer, st in poses:
                if st == stage:
                    recs.append(
                        {
                            "type": "pose",
                            "t": t,
                            "behaviour_type": bt,
                            "pose_id": pose_id,
                            "method": "multimodal",
                            "level": level,
                            "finer": finer,
                            "confidence": None,
                            "scenario": "restaurant_finder",
                            "stage": stage,
                        }
                    )
        recs.append({"type": "session_end", "t": t, "reason": "finished"})
    path.write_text("".join(json.dumps({"seq": i, **r}) + "\n" for i, r in enumerate(recs)))


@pytest.fixture
def study(tmp_path):
    d = tmp_path / "study"
    (d / "logs").mkdir(parents=True)
    for pid in POSES:
        _write_log(d / "logs" / f"{pid}.jsonl", pid)
    sbq = {
        "instrument": "sbq",
        "scale": {str(k): str(k) for k in range(1, 6)},
        "constructs": {c: [{"id": f"{c}{i}", "text": "t"} for i in (1, 2)] for c in ANSWERS},
    }
    (tmp_path / "sbq.json").write_text(json.dumps(sbq))
    rows = [
        {
            "participant_id": pid,
            "behaviour_type": bt,
            "scenario": "robot_tutor",
            "construct": c,
            "item": f"{c}{i + 1}",
            "rating": r,
        }
        for c, by_bt in ANSWERS.items()
        for bt, by_p in by_bt.items()
        for pid, ratings in by_p.items()
        for i, r in enumerate(ratings)
    ]
    write_rows(d / "questionnaire.csv", QUESTIONNAIRE_COLUMNS, rows)
    write_rows(
        d / "self_report.csv",
        SELF_REPORT_COLUMNS,
        [
            {
                "participant_id": "P1",
                "behaviour_type": "non_aware",
                "scenario": "restaurant_finder",
                "stage": "greeting",
                "openness": 2,
            },
            {
                "participant_id": "P1",
                "behaviour_type": "non_aware",
                "scenario": "restaurant_finder",
                "stage": "food",
                "openness": 1,
            },
        ],
    )
    coders = d / "coders"
    coders.mkdir()
    for name, coded in {
        "A": [("II", 5), ("II", 4), ("II", 5)],
        "B": [("II", 5), ("IV", 11), ("IV", 11)],
    }.items():
        lines = ["participant_id,behaviour_type,pose_id,level,finer,coder"]
        lines += [f"P1,non_aware,{i},{lv},{f},{name}" for i, (lv, f) in enumerate(coded)]
        (coders / f"{name}.csv").write_text("\n".join(lines) + "\n")
    return d, load_instruments(tmp_path / "sbq.json")


def test_table_viii_by_hand(study):
    d, inst = study
    t = analyse(d, inst=inst)["table_viii"]
    # the refit of P1's aware pose 0 replaces its first reading: 7 aware poses, not 8
    assert t["totals"]["non_aware"] == {"IV": 2, "III": 0, "II": 3, "I": 1, "total": 6}
    assert t["totals"]["aware"] == {"IV": 5, "III": 0, "II": 2, "I": 0, "total": 7}
    assert t["percent"]["aware"]["IV"] == pytest.approx(500 / 7)
    # mean levels: P1 8/3 -> 4, P2 1.5 -> 10/3, P3 4 -> 3: differences 4/3, 11/6, -1
    # ranks 2, 3, 1: W+ = 5, z = (5 - 3) / sqrt(3.5), exact p = 2 * 2/8
    w = t["wilcoxon"]
    assert w["w_plus"] == 5 and w["z"] == pytest.approx(2 / math.sqrt(3.5))
    assert w["p"] == pytest.approx(0.5)
    assert w["r"] == pytest.approx(2 / math.sqrt(3.5) / math.sqrt(3))
    p1 = [r for r in t["per_participant"] if r["participant_id"] == "P1"]
    assert p1[0]["mean_level"] == pytest.approx(8 / 3) and p1[0]["most_frequent"] == "II"


def test_stage_levels_and_self_report(study):
    d, inst = study
    res = analyse(d, inst=inst)
    st = {
        (r["participant_id"], r["behaviour_type"], r["stage"]): r["most_frequent"]
        for r in res["stage_levels"]
    }
    assert st[("P1", "non_aware", "greeting")] == "II" and st[("P1", "aware", "greeting")] == "IV"
    assert st[("P2", "non_aware", "greeting")] == "I"
    sr = res["self_report"]
    # greeting: II -> 2, reported 2 (match); food: IV -> 3, reported 1
    assert sr["n_pairs"] == 2 and sr["percent_matched"] == 50.0
    assert sr["per_point"]["2"] == {"n": 1, "percent_matched": 100.0}
    assert sr["wilcoxon"]["z"] is None and "non-zero" in sr["wilcoxon"]["reason"]


def test_table_ix_by_hand(study):
    d, inst = study
    t = analyse(d, inst=inst)["table_ix"]
    w = t["constructs"]["warmth"]
    assert w["mean"]["non_aware"] == pytest.approx(19 / 6)
    assert w["sd"]["non_aware"] == pytest.approx(math.sqrt(7 / 12))
    assert w["mean"]["aware"] == pytest.approx(4.5) and w["sd"]["aware"] == pytest.approx(0.5)
    # alpha: 2 * (1 - (1 + 1/3) / (7/3)) and 2 * (1 - (2/3) / 1)
    assert w["cronbach_alpha"]["non_aware"]["alpha"] == pytest.approx(6 / 7)
    assert w["cronbach_alpha"]["aware"]["alpha"] == pytest.approx(2 / 3)
    # differences 1.5 1.5 1: tied ranks 2.5 2.5 1, var 3.5 - 6/48
    assert w["wilcoxon"]["z"] == pytest.approx(3 / math.sqrt(3.375))
    assert not w["excluded"]
    s = t["constructs"]["skill"]
    assert s["cronbach_alpha"]["non_aware"]["alpha"] == pytest.approx(2 * (1 - (25 / 3) / (1 / 3)))
    assert s["excluded"] and "below 0.5" in s["exclusion_reason"]
    assert t["overall"]["constructs"] == ["warmth"]
    assert t["overall"]["mean"]["aware"] == pytest.approx(4.5)


def test_coder_agreement_by_hand(study):
    d, inst = study
    ca = analyse(d, inst=inst)["coder_agreement"]
    a, b = ca["system_vs_coder"]["A"], ca["system_vs_coder"]["B"]
    assert a["level_agreement"] == pytest.approx(2 / 3)
    assert a["finer_agreement"] == pytest.approx(1 / 3)
    assert a["kappa_level"] == pytest.approx(0.0, abs=1e-12)
    assert b["kappa_level"] == pytest.approx(0.4)
    assert ca["inter_coder"]["level_agreement"] == pytest.approx(1 / 3)
    assert ca["inter_coder"]["kappa_level"] == pytest.approx(0.0, abs=1e-12)


def test_cli_json_keys_outputs_and_nulls(study, tmp_path):
    d, _ = study
    for f in ("questionnaire.csv", "self_report.csv"):
        (d / f).unlink()
    for f in (d / "coders").iterdir():
        f.unlink()
    out, js = tmp_path / "out", tmp_path / "a.json"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "services.cli",
            "analyse",
            str(d),
            "--json",
            str(js),
            "--out",
            str(out),
            "--latex",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr
    doc = json.loads(js.read_text())
    assert {"table_viii", "stage_levels", "self_report", "table_ix", "coder_agreement"} <= set(doc)
    assert "wilcoxon" in doc["table_viii"] and "wilcoxon" in doc["self_report"]
    assert doc["self_report"]["percent_matched"] is None and doc["self_report"]["reason"]
    assert doc["table_ix"]["overall"]["value"] is None and doc["table_ix"]["reason"]
    assert doc["coder_agreement"]["system_vs_coder"] is None and doc["coder_agreement"]["reason"]
    for f in (
        "tables.md",
        "table_viii.csv",
        "table_ix.csv",
        "stage_levels.csv",
        "tables.tex",
        "levels_box.png",
    ):
        assert (out / f).stat().st_size > 0, f
    assert "Table VIII" in res.stdout and "| IV | 2 (33.3 %) | 5 (71.4 %) |" in res.stdout


def test_cli_bad_folder_is_one_line(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "services.cli", "analyse", str(tmp_path / "no")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == 2 and "no such study folder" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1


def test_logs_without_pose_records(tmp_path):
    """A log of an earlier version (levels only as inputs) still gives Table VIII."""
    d = tmp_path / "old"
    (d / "logs").mkdir(parents=True)
    recs = [
        {
            "type": "session",
            "participant_id": "P1",
            "behaviour_type": "aware",
            "scenario_order": ["robot_tutor"],
            "tag": "x",
        },
        {"type": "state", "state": {"scenario": "robot_tutor", "stage": "logic"}},
    ]
    for pose_id, level in ((0, "II"), (0, "IV"), (1, "I")):
        recs.append(
            {
                "type": "input",
                "event": {
                    "kind": "level",
                    "level": level,
                    "method": "multimodal",
                    "input_id": f"pose-{pose_id}",
                },
            }
        )
    (d / "logs" / "P1.jsonl").write_text("".join(json.dumps(r) + "\n" for r in recs))
    res = analyse(d)
    assert res["table_viii"]["totals"]["aware"] == {"IV": 1, "III": 0, "II": 0, "I": 1, "total": 2}
    assert res["table_viii"]["wilcoxon"]["z"] is None
    assert {(r["stage"], r["most_frequent"]) for r in res["stage_levels"]} == {("logic", "I")}
