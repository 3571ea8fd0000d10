"""Recording stores raw bus payloads exactly; replay puts them back byte for byte."""

from __future__ import annotations

import time

import pytest

from schemas import SpeechInput, codec, topics
from services.recorder.mcap_io import RecordingError, read_bus_records
from services.recorder.record import Recorder
from services.recorder.record import main as record_main
from services.recorder.replay import main as replay_main
from services.recorder.replay import remap_robot, replay
from services.runtime import open_session, wait_until, zenoh_config
from tests.foundation.test_schemas import EXAMPLES


def _session(router):
    return open_session(zenoh_config(mode="client", connect=[router.endpoint]))


def test_record_then_replay_is_byte_exact(router, tmp_path):
    path = tmp_path / "run.mcap"
    pub_s, rec_s = _session(router), _session(router)
    try:
        rec = Recorder(rec_s, path, "accessibot/robot1/**", viewer=False)
        time.sleep(0.3)
        sent = []
        for msg in EXAMPLES:
            topic = next((t for t in topics.ALL_TOPICS if isinstance(msg, t.message)), None)
            if topic is None:
                continue
            payload = codec.encode(msg)
            pub_s.put(topic.key("robot1"), payload)
            sent.append((topic.key("robot1"), payload))
        pub_s.put("accessibot/robot1/wizard/speech", b"not a message")  # recorded as is
        sent.append(("accessibot/robot1/wizard/speech", b"not a message"))
        assert wait_until(lambda: rec.count == len(sent), 5)
        rec.close()
        records = list(read_bus_records(path))
        assert [(r.key, r.payload) for r in records] == sent
        assert all(r.log_time_ns > 0 for r in records)

        got = []
        sub = rec_s.declare_subscriber(
            "accessibot/robot2/**", lambda s: got.append((str(s.key_expr), s.payload.to_bytes()))
        )
        time.sleep(0.3)
        n = replay(pub_s, path, speed=0, robot_id="robot2")
        assert n == len(sent)
        assert wait_until(lambda: len(got) == len(sent), 5)
        assert got == [(remap_robot(k, "robot2"), p) for k, p in sent]
        sub.undeclare()
    finally:
        pub_s.close()
        rec_s.close()


def test_replay_key_filter_and_timing(router, tmp_path):
    path = tmp_path / "f.mcap"
    s = _session(router)
    try:
        rec = Recorder(s, path, "accessibot/robot1/**", viewer=False)
        time.sleep(0.2)
        for i in range(3):
            s.put(
                topics.SPEECH.key("robot1"),
                codec.encode(SpeechInput(input_id=str(i), transcript="x", sent_time_s=1.0)),
            )
            s.put(topics.OPERATOR.key("robot1"), b"op")
            time.sleep(0.1)
        assert wait_until(lambda: rec.count == 6, 5)
        rec.close()
        got = []
        sub = s.declare_subscriber(
            "accessibot/robot1/wizard/**", lambda x: got.append(time.monotonic())
        )
        time.sleep(0.2)
        n = replay(s, path, speed=1.0, keys="accessibot/*/wizard/speech")
        assert n == 3
        assert wait_until(lambda: len(got) == 3, 5)
        # the recording's spacing (~0.2 s from first to last) is kept: replay waits, never rushes
        assert got[-1] - got[0] >= 0.15
        sub.undeclare()
    finally:
        s.close()


def test_bad_files_give_one_line_errors(tmp_path, capsys):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not mcap at all")
    with pytest.raises(RecordingError, match="bad.mcap"):
        list(read_bus_records(bad))
    assert replay_main([str(tmp_path / "missing.mcap")]) == 2
    err = capsys.readouterr().err
    assert "no such recording" in err and len(err.strip().splitlines()) == 1
    assert record_main([str(tmp_path / "no" / "dir" / "x.mcap")]) == 2
    assert "no such directory" in capsys.readouterr().err
