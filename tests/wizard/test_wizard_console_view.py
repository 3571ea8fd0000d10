"""The console's transcript, timestamps, no-response countdown with its hold key, and the
read-only observer page, in real headless Chromium on a real router (and, for the countdown,
the real behaviour service)."""

from __future__ import annotations

import re
import time

import pytest

from services.behaviour.service import BehaviourService, BehaviourSettings
from services.runtime import ServiceThread, wait_until

CLOCK = re.compile(r"^\d\d:\d\d:\d\d$")


@pytest.fixture
def real_behaviour(router, tmp_path):
    """services/behaviour itself, with a 2 s no-response timeout and no voice."""
    svc = BehaviourService(
        BehaviourSettings(
            connect=[router.endpoint],
            health_period_s=0.5,
            log_dir=tmp_path / "behaviour-logs",
            timeout_s=2.0,
            tts=False,
            console=False,
            resume=False,
        )
    )
    thread = ServiceThread(svc).start()
    yield svc
    thread.stop()


def _open(page, wiz, role="operator"):
    page.goto(wiz.web.token_url(role))
    page.wait_for_selector("#conn.ok", timeout=10000)
    assert "token" not in page.url


def _lines(page):
    return page.evaluate("""() => [...document.querySelectorAll('#transcript li')].map(li => ({
        who: li.dataset.who, time: li.querySelector('time').textContent,
        text: li.querySelector('.text').textContent, status: li.dataset.status || null}))""")


def test_transcript_of_both_sides_with_timestamps(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    assert wait_until(lambda: page.locator('#alive [data-service="behaviour"].ok').count() == 1, 10)
    for n, words in enumerate(("I would like italian food", "in the centre"), 1):
        page.fill("#speech", words)
        page.press("#speech", "Enter")
        # n inputs and their n replies: not "twice what the probe has seen", which holds at
        # once if the page has not drawn the new line yet and the probe has not seen it either
        assert wait_until(lambda: len(_lines(page)) == 2 * n and len(probe.speech) == n, 10)
    page.keyboard.press("F1")  # a category alone is a line too
    assert wait_until(lambda: len(_lines(page)) == 6, 10)
    lines = _lines(page)
    assert [ln["who"] for ln in lines] == ["participant", "robot"] * 3
    assert [ln["text"] for ln in lines] == [
        "I would like italian food",
        "You said I would like italian food.",
        "in the centre",
        "You said in the centre.",
        "[positive] ",
        "You said positive.",
    ]
    assert all(CLOCK.match(ln["time"]) for ln in lines)
    # every input in the outbox is timestamped as well, with the wizard's clock
    stamps = page.eval_on_selector_all("#outbox li time", "ts => ts.map(t => t.textContent)")
    assert len(stamps) == 3 and all(CLOCK.match(t) for t in stamps)
    now = time.strftime("%H:%M:%S")
    assert stamps[0][:5] == now[:5] or stamps[0][:2] == now[:2]  # today's clock, not 1970
    # a long session scrolls, and the newest line stays in view
    for i in range(40):
        behaviour._say(f"Line number {i} of a long session.", None, "test")
    page.wait_for_function(
        "document.querySelector('#transcript li:last-child .text')"
        ".textContent === 'Line number 39 of a long session.'"
    )
    box = page.evaluate("""() => { const t = document.getElementById('transcript');
        return {scroll: t.scrollHeight, client: t.clientHeight, top: t.scrollTop}; }""")
    assert box["scroll"] > box["client"] * 2
    assert box["top"] + box["client"] >= box["scroll"] - 10
    # a fresh page gets the transcript from the snapshot
    page.reload()
    page.wait_for_selector("#conn.ok")
    assert wait_until(lambda: len(_lines(page)) == 46, 10)
    again = _lines(page)
    assert [(ln["who"], ln["time"], ln["text"]) for ln in again[:6]] == [
        (ln["who"], ln["time"], ln["text"]) for ln in lines
    ]
    assert again[0]["status"] == "acknowledged"


def test_not_delivered_line_is_marked(make_behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    page.fill("#speech", "is anyone there")
    page.press("#speech", "Enter")  # behaviour is not alive: refused, and the line says so
    page.wait_for_selector('#transcript li[data-who="participant"][data-status="not_delivered"]')
    fb = make_behaviour()
    page.wait_for_selector('#alive [data-service="behaviour"].ok')
    page.keyboard.press("Alt+R")  # the resend is the same line, now delivered
    page.wait_for_selector('#transcript li[data-who="participant"][data-status="acknowledged"]')
    assert [ln["who"] for ln in _lines(page)] == ["participant", "robot"]
    assert [m.transcript for m in fb.speech] == ["is anyone there"]


@pytest.mark.slow
def test_countdown_and_hold_reach_the_behaviour_service(real_behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    assert page.text_content("#countdown") == "no-response timeout: not running"
    page.wait_for_selector('#alive [data-service="behaviour"].ok')
    page.fill("#pid", "P09")
    page.fill("#pname", "Kim")
    page.select_option("#order", "robot_tutor")
    page.click("#start")
    page.wait_for_selector('#countdown[data-state="running"], #countdown[data-state="soon"]')
    left0 = float(page.get_attribute("#countdown", "data-left"))
    time.sleep(0.6)
    left1 = float(page.get_attribute("#countdown", "data-left"))
    assert 0.2 < left0 - left1 < 1.5  # it counts down, in seconds
    assert re.match(r"^no response in \d+ s$", page.text_content("#countdown"))
    # the browser's countdown is behaviour's own deadline
    engine = real_behaviour.core.engine
    assert abs(left1 - (engine.deadline - time.time())) < 1.0
    page.keyboard.press("Alt+H")
    assert wait_until(lambda: [o.action for o in probe.operator][-1:] == ["timeout_hold"], 10)
    page.wait_for_selector('#countdown[data-state="held"]')
    assert engine.s.held and engine.deadline is None
    assert page.get_attribute("#hold", "aria-pressed") == "true"
    n_actions = wiz.hub.action_count
    time.sleep(left1 + 0.8)  # past the deadline it had: held, nothing fires
    assert wiz.hub.action_count == n_actions
    assert page.get_attribute("#countdown", "data-state") == "held"
    page.keyboard.press("Alt+H")
    assert wait_until(lambda: [o.action for o in probe.operator][-1:] == ["timeout_release"], 10)
    page.wait_for_selector('#countdown[data-state="soon"]')  # 2 s left: a whole timeout again
    assert wait_until(lambda: wiz.hub.action_count > n_actions, 6)
    assert wiz.hub.actions[-1].rule.endswith("no_response")
    page.wait_for_function(
        "document.querySelector('#transcript li:last-child').dataset.who === 'robot'"
    )
    holds = [o for o in probe.operator if o.action.startswith("timeout_")]
    assert [o.action for o in holds] == ["timeout_hold", "timeout_release"]
    assert all(wiz.hub.tracker.get(o.action_id).status == "acknowledged" for o in holds)


def test_observer_page_sees_everything_and_sends_nothing(behaviour, probe, web_wizard, browser):
    wiz = web_wizard()
    operator, observer = browser.new_page(), browser.new_page()
    try:
        _open(operator, wiz)
        _open(observer, wiz, "observer")
        observer.wait_for_selector("#role:text('observer (read-only)')")
        assert operator.text_content("#role") == "operator"
        for sel in ("#speech", "#estop", "#start", "#hold", "#say"):
            assert not observer.is_visible(sel), sel
        assert observer.is_visible("#listen") and observer.is_enabled("#listen")
        assert observer.is_visible("#transcript") and observer.is_visible("#countdown")
        operator.fill("#speech", "the observer sees this")
        operator.press("#speech", "Enter")
        observer.wait_for_function(
            "[...document.querySelectorAll('#transcript li .text')]"
            ".map(t => t.textContent).includes('You said the observer sees this.')"
        )
        observer.wait_for_selector('#outbox li[data-status="acknowledged"]')
        # keys do nothing on the observer's page, not even the emergency stop
        for key in ("Escape", "F1", "Alt+H", "Alt+P", "Alt+U"):
            observer.keyboard.press(key)
        # and a hand-made command from its page is refused by the server
        observer.evaluate("""() => { const ws = new WebSocket(`ws://${location.host}/ws`);
            ws.onopen = () => {
                ws.send(JSON.stringify({type: 'speech', id: 'forged-1', transcript: 'hi'}));
                ws.send(JSON.stringify({type: 'operator', id: 'forged-2',
                                        action: 'emergency_stop'})); }; }""")
        time.sleep(1.0)
        assert [m.transcript for m in probe.speech] == ["the observer sees this"]
        assert probe.operator == []
        assert wiz.hub.tracker.get("forged-1") is None and wiz.hub.tracker.get("forged-2") is None
        assert wiz.health.snapshot().counters.get("console_refused_role", 0) >= 2
    finally:
        operator.close()
        observer.close()


def test_link_down_is_shown_and_inputs_are_held(behaviour, probe, web_wizard, page):
    # the probe is slowed down so that the test decides what the link does (the partition
    # itself, with a real cut link, is tests/e2e/test_partition.py)
    wiz = web_wizard(link_probe_period_s=10.0)
    _open(page, wiz)
    page.wait_for_selector('#alive [data-service="behaviour"].ok')
    wiz.hub.on_link(False, "the robot's router did not answer within 1 s")
    page.wait_for_selector("#link.bad")
    assert page.text_content("#link").startswith("robot link: DOWN since ")
    assert CLOCK.match(page.text_content("#link").rsplit(" ", 1)[1])
    page.fill("#speech", "typed while the link is down")
    page.press("#speech", "Enter")
    item = page.wait_for_selector('#outbox li[data-status="held"]')
    assert (
        "HELD (link down)" in item.text_content()
        and "link to the robot is down" in item.text_content()
    )
    page.wait_for_selector('#transcript li[data-who="participant"][data-status="held"]')
    time.sleep(0.3)
    assert probe.speech == []
    wiz.hub.on_link(True)
    page.wait_for_selector("#link.ok")
    page.wait_for_selector('#outbox li[data-status="acknowledged"]')
    assert [m.transcript for m in probe.speech] == ["typed while the link is down"]
