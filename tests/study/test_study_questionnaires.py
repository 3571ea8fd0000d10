"""Questionnaire item files, tidy CSV round trip, hand-filled import and its errors."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from services.study.questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    SBQ_FILE,
    SELF_REPORT_COLUMNS,
    QuestionnaireError,
    load_instruments,
    read_questionnaire,
    read_self_report,
    read_study_answers,
    template_rows,
    write_rows,
)

PAPER_CONSTRUCTS = {
    "altruism",
    "assertiveness",
    "competence",
    "dutifulness",
    "empathy",
    "helpfulness",
    "modesty",
    "responsibility",
    "sociability",
    "sympathy",
    "trust",
}


def test_shipped_instruments():
    inst = load_instruments()
    assert set(inst.constructs) == PAPER_CONSTRUCTS
    assert all(len(inst.items_of(c)) >= 2 for c in inst.constructs)
    assert sorted(inst.likert) == [1, 2, 3, 4, 5] and sorted(inst.openness) == [1, 2, 3]
    assert inst.openness_levels == {1: ("I",), 2: ("II", "III"), 3: ("IV",)}


def test_round_trip_and_hand_edits(tmp_path):
    inst = load_instruments()
    rows = template_rows(inst, "P01", "aware")
    for n, r in enumerate(rows):
        r["rating"] = 1 + n % 5
    path = write_rows(tmp_path / "questionnaire.csv", QUESTIONNAIRE_COLUMNS, rows)
    back = read_questionnaire(path, inst)
    assert len(back) == len(rows) == 2 * len(inst.items)
    assert [r["rating"] for r in back] == [1 + n % 5 for n in range(len(rows))]
    # a researcher blanks one answer and fixes another by hand: unanswered rows are skipped
    lines = path.read_text().splitlines()
    lines[1] = lines[1].rsplit(",", 1)[0] + ","
    path.write_text("\n".join(lines) + "\n")
    assert len(read_questionnaire(path, inst)) == len(rows) - 1
    write_rows(
        tmp_path / "self_report.csv",
        SELF_REPORT_COLUMNS,
        [
            {
                "participant_id": "P01",
                "behaviour_type": "aware",
                "scenario": "robot_tutor",
                "stage": "logic",
                "openness": 3,
            }
        ],
    )
    q, s = read_study_answers(tmp_path, inst)
    assert len(q) == len(rows) - 1 and s[0]["openness"] == 3


@pytest.mark.parametrize(
    "column,value,message",
    [
        ("rating", "6", "rating '6' is not one of [1, 2, 3, 4, 5]"),
        ("item", "trust_9", "unknown item 'trust_9'"),
        ("behaviour_type", "friendly", "behaviour_type 'friendly'"),
        ("participant_id", "Jane Doe", "not a pseudonym"),
        ("construct", "trust", "belongs to"),
    ],
)
def test_bad_rows_name_file_and_line(tmp_path, column, value, message):
    inst = load_instruments()
    rows = [dict(r, rating=4) for r in template_rows(inst, "P02", "non_aware")[:5]]
    rows[3][column] = value
    path = write_rows(tmp_path / "q.csv", QUESTIONNAIRE_COLUMNS, rows)
    with pytest.raises(QuestionnaireError) as exc:
        read_questionnaire(path, inst)
    assert "q.csv:5:" in str(exc.value) and message in str(exc.value)
    assert "\n" not in str(exc.value)


def test_duplicate_answer_and_missing_column(tmp_path):
    inst = load_instruments()
    rows = [dict(r, rating=4) for r in template_rows(inst, "P02", "aware")[:2]]
    path = write_rows(tmp_path / "q.csv", QUESTIONNAIRE_COLUMNS, rows + rows[:1])
    with pytest.raises(QuestionnaireError, match="second answer"):
        read_questionnaire(path, inst)
    (tmp_path / "s.csv").write_text("participant_id,stage\nP01,logic\n")
    with pytest.raises(QuestionnaireError, match="missing column"):
        read_self_report(tmp_path / "s.csv", inst)


def test_edited_item_file_is_used(tmp_path):
    doc = json.loads(SBQ_FILE.read_text())
    doc["constructs"] = {
        "warmth": [
            {"id": "w1", "text": "The robot was warm."},
            {"id": "w2", "text": "The robot was kind."},
        ]
    }
    edited = tmp_path / "sbq.json"
    edited.write_text(json.dumps(doc))
    inst = load_instruments(edited)
    assert inst.constructs == ("warmth",) and [i.id for i in inst.items] == ["w1", "w2"]
    doc["constructs"]["warmth"].append({"id": "w1", "text": "again"})
    edited.write_text(json.dumps(doc))
    with pytest.raises(QuestionnaireError, match="used twice"):
        load_instruments(edited)


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "services.cli", "questionnaire", *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_cli_template_fill_import(tmp_path):
    blank = tmp_path / "p03.csv"
    assert (
        _cli("template", str(blank), "--participant", "P03", "--behaviour-type", "aware").returncode
        == 0
    )
    with open(blank, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        r["rating"] = "5"
    write_rows(blank, QUESTIONNAIRE_COLUMNS, rows)
    study = tmp_path / "study"
    res = _cli("import", str(blank), str(study))
    assert res.returncode == 0, res.stderr
    q, _ = read_study_answers(study, load_instruments())
    assert len(q) == len(rows) and {r["rating"] for r in q} == {5}
    rows[0]["rating"] = "seven"
    write_rows(blank, QUESTIONNAIRE_COLUMNS, rows)
    res = _cli("import", str(blank), str(study))
    assert res.returncode == 2 and "p03.csv:2: rating 'seven'" in res.stderr
    assert "Traceback" not in res.stderr


def test_same_answer_in_two_files_is_an_error(tmp_path):
    inst = load_instruments()
    rows = [dict(r, rating=3) for r in template_rows(inst, "P05", "aware")[:3]]
    write_rows(tmp_path / "questionnaire.csv", QUESTIONNAIRE_COLUMNS, rows)
    write_rows(tmp_path / "questionnaire-P05-aware.csv", QUESTIONNAIRE_COLUMNS, rows[1:2])
    with pytest.raises(QuestionnaireError, match="also answered in questionnaire-P05-aware.csv"):
        read_study_answers(tmp_path, inst)
