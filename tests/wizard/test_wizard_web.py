"""The web console in real headless Chromium (Playwright), on a real router and aiohttp server."""

from __future__ import annotations

import asyncio
import time
from concurrent.futures import ThreadPoolExecutor

import cv2
import numpy as np

from schemas.nisa import AccessibilityLevel, PoseComponents
from schemas.perception import BBox, FrameParts, Person, UserMask
from schemas.sensor import AudioChunk, CameraIntrinsics, RgbdFrame
from services.runtime import wait_until


def _run(coro):
    """asyncio.run on a helper thread (Playwright's sync API owns this thread's loop)."""
    with ThreadPoolExecutor(1) as pool:
        return pool.submit(asyncio.run, coro).result(20)


def _open(page, wiz, role="operator"):
    """The operator's flow: open the tokenised URL; the page ends on the clean URL, connected."""
    page.goto(wiz.web.token_url(role))
    page.wait_for_selector("#conn.ok", timeout=10000)
    assert "token" not in page.url


def _ws_headers(wiz, role="operator"):
    """What a page of the console sends with its websocket: its token and its origin."""
    return {
        "Authorization": f"Bearer {wiz.web.policy.token_for(role)}",
        "Origin": wiz.url.rstrip("/"),
    }


def _level(level="IV", finer=11) -> AccessibilityLevel:
    return AccessibilityLevel(
        level=level,
        finer=finer,
        method="multimodal",
        pose_id=3,
        start_frame=10,
        stream_time_s=1.0,
        capture_time_s=time.time(),
        components=PoseComponents(
            lower_trunk="T",
            upper_trunk="T",
            lean="forward",
            arms="N",
            lower_trunk_angle_deg=8.0,
            upper_trunk_angle_deg=5.0,
            lean_toward_deg=12.0,
            lean_side_deg=1.0,
            arms_offset_m=-0.02,
        ),
    )


def test_typed_sentence_reaches_the_bus(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    assert wait_until(lambda: page.locator('#alive [data-service="behaviour"].ok').count() == 1, 10)
    page.fill("#speech", "I would like italian food")
    page.press("#speech", "Enter")
    assert wait_until(lambda: len(probe.speech) == 1, 10)
    msg = probe.speech[0]
    assert msg.transcript == "I would like italian food" and msg.category is None
    assert msg.input_id.startswith(wiz.hub.id_prefix)
    page.wait_for_selector(f'#outbox li[data-id="{msg.input_id}"][data-status="acknowledged"]')
    assert page.input_value("#speech") == ""  # cleared, ready for the next words
    page.wait_for_function("document.getElementById('utterance').textContent.includes('italian')")


def test_level_and_robot_action_appear(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    probe.level_pub.put(_level("II", 5))
    page.wait_for_function("document.getElementById('level').textContent === 'II'")
    probe.level_pub.put(_level("IV", 11))
    page.wait_for_function("document.getElementById('level').textContent === 'IV'")
    assert "finer 11" in page.text_content("#finer")
    comps = page.text_content("#components")
    assert "lean" in comps and "forward" in comps and "-2 cm" in comps
    assert len(wiz.hub.timeline) == 2
    behaviour._say("Italian food sounds great!", None, "VII.IV.positive")
    page.wait_for_function(
        "document.getElementById('utterance').textContent === 'Italian food sounds great!'"
    )
    assert "trunk_sway" in page.text_content("#face")


def test_category_keys(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    keys = [
        ("F1", "positive"),
        ("F2", "negative"),
        ("F3", "no_response"),
        ("F4", "repeat"),
        ("Alt+1", "positive"),
        ("Alt+2", "negative"),
        ("Alt+3", "no_response"),
        ("Alt+4", "repeat"),
    ]
    for i, (key, category) in enumerate(keys):
        page.keyboard.press(key)  # nothing typed: the category alone
        assert wait_until(lambda: len(probe.speech) == 2 * i + 1, 10), key
        assert (probe.speech[-1].category, probe.speech[-1].transcript) == (category, ""), key
        page.fill("#speech", "eight")
        page.keyboard.press(key)  # with words: both go
        assert wait_until(lambda: len(probe.speech) == 2 * i + 2, 10), key
        assert (probe.speech[-1].category, probe.speech[-1].transcript) == (category, "eight")


def test_emergency_stop_and_session_controls(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    page.fill("#pindex", "1")
    page.click("#plan")
    page.wait_for_function(
        "document.getElementById('session-hint').textContent.includes('session 1')"
    )
    assert page.input_value("#btype") == "non_aware"
    page.fill("#pid", "P02")
    page.fill("#pname", "Robin")
    page.click("#start")
    assert wait_until(lambda: [o.action for o in probe.operator] == ["session_start"], 10)
    start = probe.operator[0]
    assert (start.participant_id, start.participant_name, start.behaviour_type) == (
        "P02",
        "Robin",
        "non_aware",
    )
    page.keyboard.press("Escape")
    assert wait_until(lambda: [o.action for o in probe.operator][-1:] == ["emergency_stop"], 10)
    page.click("#estop")
    assert wait_until(lambda: len(probe.operator) == 3, 10)
    page.wait_for_function(
        "document.getElementById('session-status').textContent.includes('emergency_stopped')"
    )
    page.keyboard.press("Alt+P")  # paused? no: emergency stopped, so pause
    page.click("#resume")
    assert wait_until(lambda: [o.action for o in probe.operator][-2:] == ["pause", "resume"], 10)


def test_say_marker_undo(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    page.keyboard.press("Alt+S")
    assert page.evaluate("document.activeElement.id") == "say"
    page.keyboard.type("Let us try another game")
    page.keyboard.press("Enter")
    page.keyboard.press("Alt+M")
    page.keyboard.type("participant laughed")
    page.keyboard.press("Enter")
    page.keyboard.press("Alt+U")
    assert wait_until(lambda: len(probe.operator) == 3, 10)
    say, mark, undo = probe.operator
    assert (say.action, say.text) == ("say", "Let us try another game")
    assert (mark.action, mark.text) == ("marker", "participant laughed")
    assert undo.action == "undo" and undo.target_id == say.action_id


def test_bad_inputs(behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    page.press("#speech", "Enter")
    page.wait_for_function(
        "document.getElementById('speech-hint').textContent.includes('Nothing to send')"
    )
    page.fill("#speech", "x" * 2500)
    page.press("#speech", "Enter")
    page.wait_for_function(
        "document.getElementById('speech-hint').textContent.includes('limit is 2000')"
    )
    time.sleep(0.3)
    assert probe.speech == []
    evil = (
        '<img src=x onerror="window.__pwned=1;alert(1)"><script>window.__pwned=2;alert(2)</script>'
    )
    page.fill("#speech", evil)
    page.press("#speech", "Enter")
    assert wait_until(lambda: len(probe.speech) == 1, 10)
    assert probe.speech[0].transcript == evil
    # The fake robot's own reply to it first ("You said ..."), so that the line below is the
    # last utterance the page gets.
    page.wait_for_function(
        "document.getElementById('utterance').textContent.startsWith('You said')"
    )
    behaviour._say(evil, None, "echo")  # and back from the robot, as its utterance
    page.wait_for_function(f"document.getElementById('utterance').textContent === {evil!r}")
    page.wait_for_selector('#outbox li[data-status="acknowledged"]')
    assert evil[:60] in page.text_content("#outbox")  # shown as text (summary is shortened)
    assert (
        page.locator("#outbox img, #outbox script, #utterance img, #utterance script").count() == 0
    )
    assert page.evaluate("window.__pwned") is None
    assert page.dialogs == [] and page.js_errors == []
    # the server refuses what a modified page would send
    page.evaluate("""() => { const ws = new WebSocket(`ws://${location.host}/ws`);
        ws.onopen = () => ws.send(JSON.stringify({type: 'speech', id: 'raw-1', transcript: 'y'.repeat(2001)})); }""")  # noqa: E501
    time.sleep(0.5)
    assert len(probe.speech) == 1 and wiz.hub.tracker.get("raw-1") is None


def test_disconnected_robot_shows_not_delivered(make_behaviour, probe, web_wizard, page):
    wiz = web_wizard()
    _open(page, wiz)
    page.wait_for_selector('#alive [data-service="behaviour"].bad')
    page.fill("#speech", "hello, is the robot there")
    page.press("#speech", "Enter")
    item = page.wait_for_selector('#outbox li[data-status="not_delivered"]')
    assert "not alive" in item.text_content() and "NOT DELIVERED" in item.text_content()
    assert probe.speech == []
    fb = make_behaviour()
    page.wait_for_selector('#alive [data-service="behaviour"].ok')
    page.keyboard.press("Alt+R")  # resend what was not delivered, same id
    page.wait_for_selector('#outbox li[data-status="acknowledged"]')
    assert [m.transcript for m in fb.speech] == ["hello, is the robot there"]


def test_live_view_preview(behaviour, probe, web_wizard, page, tmp_path):
    wiz = web_wizard()
    _open(page, wiz)
    bgr = np.full((240, 320, 3), 90, np.uint8)
    mask = np.zeros((120, 160), np.uint8)
    mask[30:110, 60:100] = 255
    intr = CameraIntrinsics(width=320, height=240, fx=300, fy=300, cx=160, cy=120)
    probe.mask_pub.put(
        UserMask(
            frame_index=1,
            stream_time_s=0.0,
            width=160,
            height=120,
            scale=0.5,
            mask=cv2.imencode(".png", mask)[1].tobytes(),
        )
    )
    probe.parts_pub.put(
        FrameParts(
            frame_index=1,
            stream_time_s=0.0,
            capture_time_s=time.time(),
            state="ok",
            persons=[
                Person(
                    bbox=BBox(x0=110, y0=50, x1=210, y1=230),
                    centroid=(0, 0, 2),
                    distance_m=2,
                    n_pixels=100,
                    is_user=True,
                )
            ],
            user=0,
            parts={"head": BBox(x0=140, y0=55, x1=180, y1=100)},
        )
    )
    time.sleep(0.3)
    for i in range(3):
        probe.rgbd_pub.put(
            RgbdFrame(
                frame_index=1 + i,
                stream_time_s=0.0,
                capture_time_s=time.time(),
                intrinsics=intr,
                color_codec="jpeg",
                color=cv2.imencode(".jpg", bgr)[1].tobytes(),
                depth_codec="raw",
                depth=b"",
            )
        )
        time.sleep(0.25)
    page.wait_for_function("document.getElementById('preview').src.startsWith('blob:')")
    page.wait_for_function("document.getElementById('preview').naturalWidth === 320")
    page.wait_for_selector('#checklist li[data-check="background"].ok')
    shot = tmp_path / "wizard.png"
    page.screenshot(path=str(shot))
    img = cv2.imread(str(shot))
    assert img is not None and img.std() > 10


def test_audio_reaches_listening_pages(probe, web_wizard):
    wiz = web_wizard()

    async def listen():
        import aiohttp

        async with aiohttp.ClientSession() as s:
            async with s.ws_connect(wiz.url + "ws", headers=_ws_headers(wiz)) as ws:
                assert (await ws.receive_json())["type"] == "snapshot"
                await ws.send_json({"type": "listen", "on": True})
                while (await ws.receive_json())["type"] != "listen":
                    pass
                pcm = (np.sin(np.arange(1600) / 5) * 8000).astype("<i2").tobytes()
                probe.audio_pub.put(
                    AudioChunk(stream_id="mic", seq=0, capture_time_s=time.time(), data=pcm)
                )
                while True:
                    msg = await asyncio.wait_for(ws.receive(), 5)
                    if msg.type == aiohttp.WSMsgType.BINARY:
                        return msg.data, pcm

    data, pcm = _run(listen())
    assert data[0] == 2 and int.from_bytes(data[1:5], "little") == 16000 and data[6:] == pcm
