"""The questionnaire page in headless Chromium: answers become the tidy CSV that analyse reads."""

from __future__ import annotations

import json
import urllib.error
import urllib.request

import pytest

from services.study.analyse import analyse
from services.study.demo import run_study
from services.study.questionnaire_page import QuestionnairePage
from services.study.questionnaires import load_instruments, read_questionnaire, read_self_report
from services.study.study_data import StudyError
from tests.chromium import run_page


@pytest.fixture
def study(tmp_path):
    d = tmp_path / "study"
    run_study(d, 1, 11)
    for f in ("questionnaire.csv", "self_report.csv"):
        (d / f).unlink()  # the page fills them in
    return d


@pytest.fixture
def qpage(study):
    p = QuestionnairePage(study, load_instruments(), "P01", "aware").start()
    yield p
    p.stop()


def test_unknown_session_is_one_line(study):
    with pytest.raises(StudyError, match="no logged non_aware session of P09"):
        QuestionnairePage(study, load_instruments(), "P09", "non_aware")


def test_page_needs_token_and_same_origin(qpage):
    def status(url, headers, data=None):
        req = urllib.request.Request(
            url, headers=headers, data=data, method="POST" if data else "GET"
        )
        try:
            with urllib.request.urlopen(req, timeout=5) as r:
                return r.status
        except urllib.error.HTTPError as exc:
            return exc.code

    assert status(qpage.url + "api/form", {}) == 401
    auth = {"Authorization": f"Bearer {qpage.policy.token_for('researcher')}"}
    assert status(qpage.url + "api/form", auth) == 200
    body = json.dumps({"sbq": {}, "self_report": {}}).encode()
    assert status(qpage.url + "api/answers", {**auth, "Origin": "http://evil.example"}, body) == 403


def test_answers_in_chromium(qpage, study):
    inst = load_instruments()
    first, second = qpage.scenarios

    async def scenario(page, errors):
        await page.goto(qpage.token_url())
        await page.wait_for_selector("#report input[type=radio]")
        counts = (
            await page.locator("#sbq input[type=radio]").count(),
            await page.locator("#report input[type=radio]").count(),
        )
        # every item of the first scenario 4, of the second 2; every stage "open" (3)
        for item in inst.items:
            await page.check(f"input[name='sbq:{first}:{item.id}'][value='4']")
            await page.check(f"input[name='sbq:{second}:{item.id}'][value='2']")
        for sc, st in qpage.stages:
            await page.check(f"input[name='report:all:{sc}/{st}'][value='3']")
        await page.click("#submit")
        await page.wait_for_function(
            "document.getElementById('status').textContent.startsWith('saved')"
        )
        return counts, errors

    (n_sbq, n_report), errors = run_page(scenario)
    n_items, stages = len(inst.items), len(qpage.stages)
    assert n_sbq == 2 * n_items * 5 and n_report == stages * 3 and stages >= 6
    assert errors == []
    q_path, s_path = qpage.files
    q = read_questionnaire(q_path, inst)
    assert len(q) == 2 * n_items
    assert {r["rating"] for r in q if r["scenario"] == first} == {4}
    assert {r["rating"] for r in q if r["scenario"] == second} == {2}
    s = read_self_report(s_path, inst)
    assert len(s) == stages and {r["openness"] for r in s} == {3}
    res = analyse(study, inst=inst)
    assert res["table_ix"]["constructs"]["trust"]["mean"]["aware"] == pytest.approx(3.0)
    assert res["self_report"]["n_answers"] == stages
