"""Pure parts of the wizard: inputs, tracker, checklist, preview, audio, console parser, script."""

import io
import json
import shutil
import time
import wave

import cv2
import numpy as np
import pytest

from schemas.health import Health
from schemas.perception import BBox
from services.sensor.codecs import decode_color
from services.wizard import audio, checklist, preview
from services.wizard.console import parse_line
from services.wizard.inputs import (
    MAX_TEXT,
    InputError,
    clean_text,
    operator_action,
    parse_scenario_order,
    speech_input,
)
from services.wizard.link_words import link_word, played_words, robot_words
from services.wizard.script import ScriptError, load_script, parse_script
from services.wizard.tracker import InputTracker

NOW = 1_700_000_000.0


def test_speech_input_checks():
    msg = speech_input("a1", "  hello\nrobot \x00", None, operator_id="op", now=NOW)
    assert msg.transcript == "hello robot" and msg.category is None
    assert (
        speech_input("a2", "", "no_response", operator_id="op", now=NOW).category == "no_response"
    )
    with pytest.raises(InputError, match="nothing to send"):
        speech_input("a3", "   ", None, operator_id="op", now=NOW)
    with pytest.raises(InputError, match=f"limit is {MAX_TEXT}"):
        speech_input("a4", "x" * (MAX_TEXT + 1), None, operator_id="op", now=NOW)
    assert (
        len(speech_input("a5", "x" * MAX_TEXT, None, operator_id="op", now=NOW).transcript)
        == MAX_TEXT
    )
    with pytest.raises(InputError, match="category"):
        speech_input("a6", "hi", "great", operator_id="op", now=NOW)
    with pytest.raises(InputError, match="input id"):
        speech_input("bad id!", "hi", None, operator_id="op", now=NOW)
    # markup is kept as plain text: escaping is the page's job (textContent)
    assert speech_input("a7", "<b>x</b>", None, operator_id="op", now=NOW).transcript == "<b>x</b>"


def test_operator_action_checks():
    a = operator_action(
        "o1",
        "session_start",
        operator_id="op",
        now=NOW,
        participant_id="P01",
        participant_name="Alex",
        behaviour_type="aware",
        scenario_order="rt,rrf",
    )
    assert a.scenario_order == ["robot_tutor", "restaurant_finder"]
    with pytest.raises(InputError, match="participant id"):
        operator_action(
            "o2",
            "session_start",
            operator_id="op",
            now=NOW,
            participant_id="Al ex",
            behaviour_type="aware",
            scenario_order="rt",
        )
    with pytest.raises(InputError, match="behaviour type"):
        operator_action(
            "o3",
            "session_start",
            operator_id="op",
            now=NOW,
            participant_id="P1",
            behaviour_type="friendly",
            scenario_order="rt",
        )
    with pytest.raises(InputError, match="robot's words"):
        operator_action("o4", "say", operator_id="op", now=NOW, text=" ")
    with pytest.raises(InputError, match="nothing to undo"):
        operator_action("o5", "undo", operator_id="op", now=NOW)
    with pytest.raises(InputError, match="action"):
        operator_action("o6", "dance", operator_id="op", now=NOW)
    with pytest.raises(InputError, match="twice"):
        parse_scenario_order("rt,robot_tutor")
    assert clean_text("a\u200bb\tc") == "ab c"


def test_tracker_lifecycle():
    tr = InputTracker(timeout_s=2.0)
    m1 = speech_input("s1", "hi", None, operator_id="op", now=NOW)
    m2 = speech_input("s2", "yo", None, operator_id="op", now=NOW)
    assert tr.sent(m1, NOW).status == "pending"
    assert tr.refused(m2, "behaviour down", NOW).status == "not_delivered"
    assert tr.ack("s2", NOW) is None  # never sent: cannot be acknowledged
    assert tr.expire(NOW + 1.0) == []
    assert [r.input_id for r in tr.expire(NOW + 2.5)] == ["s1"]
    assert tr.get("s1").status == "not_acknowledged"
    assert tr.ack("s1", NOW + 3).status == "acknowledged"  # a late ack still counts
    assert tr.ack("s1", NOW + 4) is None
    assert tr.last_undoable().input_id == "s1"
    with pytest.raises(ValueError, match="timeout_s"):
        InputTracker(timeout_s=0)


def _health(service, **kw):
    return Health(service=service, instance="h-1", pid=1, started_time_s=NOW, time_s=NOW, **kw)


def test_checklist():
    alive = {s: 1 for s in checklist.ROBOT_SERVICES}
    checks = {c.name: c for c in checklist.evaluate(alive=alive, health={}, frame_state=None)}
    assert checks["link"].state == "ok" and checks["background"].state == "unknown"
    assert checks["voice"].state == "unknown" and checks["disk"].state == "unknown"
    health = {
        "behaviour": _health(
            "behaviour",
            counters={"utterances_spoken": 3, "tts_failures": 0, "disk_free_bytes": 5e8},
        ),
        "perception": _health("perception", detail="no_background"),
    }
    checks = {
        c.name: c
        for c in checklist.evaluate(alive={"sensor": 1}, health=health, local_free_bytes=1e12)
    }
    assert checks["background"].state == "fail"
    assert checks["voice"].state == "ok"
    assert checks["disk"].state == "fail"  # behaviour's own figure wins over the local one
    assert checks["link"].state == "fail" and "behaviour" in checks["link"].detail
    checks = {
        c.name: c
        for c in checklist.evaluate(
            alive=alive, health={}, frame_state="ok", voice_test=False, local_free_bytes=2e9
        )
    }
    assert checks["background"].state == "ok" and checks["voice"].state == "fail"
    assert checks["disk"].state == "ok"


def test_preview_draws_mask_and_boxes():
    bgr = np.zeros((480, 640, 3), np.uint8)
    jpg = cv2.imencode(".jpg", bgr)[1].tobytes()
    mask = np.zeros((240, 320), bool)
    mask[60:180, 100:200] = True
    out = preview.compose(
        decode_color(jpg), mask=mask, parts={"head": BBox(x0=300, y0=40, x1=340, y1=90)}, width=320
    )
    img = cv2.imdecode(np.frombuffer(out, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (240, 320, 3)
    assert img[60:90, 110:190].mean() > 40  # mask tinted
    assert img[5:15, 5:15].mean() < 10  # background untouched
    assert img[20:45, 150].max() > 100  # head box drawn at half scale (x=150)
    with pytest.raises(ValueError, match="not a JPEG/PNG image"):
        decode_color(b"not a jpeg")


def test_wav_and_chunks():
    buf = io.BytesIO()
    with wave.open(buf, "wb") as w:
        w.setnchannels(1), w.setsampwidth(2), w.setframerate(16000)
        w.writeframes(np.arange(1600, dtype="<i2").tobytes())
    pcm, sr, ch = audio.wav_to_pcm(buf.getvalue())
    assert (sr, ch, len(pcm)) == (16000, 1, 3200)
    parts = list(audio.chunks(pcm, sr, chunk_ms=30))
    assert b"".join(parts) == pcm and len(parts[0]) == 960
    with pytest.raises(ValueError, match="WAV"):
        audio.wav_to_pcm(b"garbage")


@pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="espeak-ng not installed")
def test_espeak_synthesis():
    pcm, sr = audio.synthesize("fifteen degrees")
    assert sr > 8000 and len(pcm) > sr // 2  # more than a quarter second of 16-bit audio
    assert np.abs(np.frombuffer(pcm, "<i2")).max() > 1000


def test_espeak_missing(monkeypatch):
    monkeypatch.setattr(audio.shutil, "which", lambda _: None)
    assert not audio.espeak_available()
    with pytest.raises(audio.AudioUnavailable, match="espeak-ng is not installed"):
        audio.synthesize("hi")


def test_paced_audio_out():
    got = []
    out = audio.PacedAudioOut(lambda *a: got.append(a), chunk_ms=20)
    out.speak(b"\x00\x01" * 800, 16000, "hi")  # 50 ms
    deadline = time.monotonic() + 2
    while (len(got) < 3 or not out.idle()) and time.monotonic() < deadline:
        time.sleep(0.01)
    out.close()
    assert [g[0] for g in got] == [0, 1, 2] and got[0][4] == "hi" and got[1][4] is None


def test_console_parser():
    assert parse_line("hello there").name == "speech"
    assert parse_line("//slash").text == "/slash"
    assert parse_line("   ") is None
    c = parse_line("/pos fifteen degrees")
    assert (c.name, c.text, c.args["category"]) == ("speech", "fifteen degrees", "positive")
    assert parse_line("/none").args["category"] == "no_response"
    assert parse_line("/estop").name == "emergency_stop"
    c = parse_line('/start P07 "Ann Lee" non-aware rrf,rt')
    assert c.args == {
        "participant_id": "P07",
        "participant_name": "Ann Lee",
        "behaviour_type": "non_aware",
        "scenario_order": ["restaurant_finder", "robot_tutor"],
    }
    for bad, msg in [
        ("/start P07", "usage"),
        ("/say", "needs a text"),
        ("/dance", "unknown"),
        ("/start P1 A aware mars", "scenario"),
        ("/plan x", "usage"),
    ]:
        with pytest.raises(InputError, match=msg):
            parse_line(bad)


def test_script_parsing(tmp_path):
    good = [
        {
            "session_start": {
                "participant_id": "T1",
                "behaviour_type": "aware",
                "scenario_order": ["robot_tutor"],
            }
        },
        {"say": "hi"},
        {"silence": True},
        {"stop": True},
    ]
    assert [s.kind for s in parse_script(good).steps] == ["session_start", "say", "silence", "stop"]
    with pytest.raises(ScriptError, match="first step"):
        parse_script(good[1:])
    with pytest.raises(ScriptError, match="last step"):
        parse_script(good[:-1])
    with pytest.raises(ScriptError, match="step 1.*exactly one"):
        parse_script([good[0], {"say": "x", "silence": True}, good[-1]])
    with pytest.raises(ScriptError, match="step 1 category"):
        parse_script([good[0], {"say": "x", "category": "great"}, good[-1]])
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    with pytest.raises(ScriptError, match="not JSON"):
        load_script(bad)
    with pytest.raises(ScriptError, match="No such file"):
        load_script(tmp_path / "missing.json")
    (tmp_path / "ok.json").write_text(json.dumps({"steps": good}))
    assert len(load_script(tmp_path / "ok.json").steps) == 4


@pytest.mark.parametrize("name", ["robot_tutor", "restaurant_finder"])
def test_shipped_scripts(name):
    from pathlib import Path

    import services.wizard as pkg

    s = load_script(Path(pkg.__file__).parent / "scripts" / f"{name}.json")
    kinds = [st.kind for st in s.steps]
    assert kinds.count("silence") >= 1
    assert any(st.note and "wrong" in st.note for st in s.steps)
    assert s.steps[0].session_start.scenario_order == [name]


def test_link_word():
    assert (
        link_word(["Your turn: please say a word that starts with the letter T."], set())[0] == "t"
    )
    assert link_word(["My word is elephant."], set())[0] == "t"
    assert link_word(["My word is elephant."], {"tiger"}) != "tiger"
    assert link_word(["no hint here"], set()) == "apple"
    # The robot's own word is used: a scripted participant who repeated it ("Eagle was already
    # used") would be one answer behind the game for the rest of the script.
    said = ["Okay. Apple, good one. My word is eagle. Your turn: please say a word."]
    assert link_word(said, {"apple"}) == "engine"
    fallback = "I cannot think of a new word starting with x, so I will say Echo."
    assert robot_words([*said, fallback]) == {"eagle", "echo"}
    assert link_word(["My word is tiger."], robot_words(["My word is river."])) == "rocket"
    # The game's first word came from a plain "say" step, not from link_word: the robot's
    # acknowledgement says it is used ("Apple was already used" put the demo out of step).
    said = [
        "Good. Apple, good one. My word is emu. Your turn: please say a word that starts with "
        "the letter u.",
        "Okay. Umbrella, good one. My word is antenna. Your turn: please say a word that starts "
        "with the letter a.",
    ]
    assert played_words(said) == {"apple", "emu", "umbrella", "antenna"}
    assert link_word(said, set()) == "anchor"
