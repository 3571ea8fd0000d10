"""`accessibot view`: the Foxglove WebSocket server, read with a websocket client."""

from __future__ import annotations

import json
import re
import socket
import struct
import time

import pytest
from mcap.records import Schema
from mcap_protobuf.decoder import DecoderFactory
from websockets.sync.client import connect

from schemas import topics
from schemas.nisa import AccessibilityLevel
from services.recorder.foxglove_channels import FoxgloveConverter
from services.recorder.view import LiveView
from services.runtime import (
    Service,
    ServiceSettings,
    free_tcp_port,
    open_session,
    zenoh_config,
)
from tests.foundation.test_schemas import EXAMPLES
from tests.recorder.test_foxglove import FRAME, INTR

ROBOT = "robot1"
LEVEL = next(m for m in EXAMPLES if m.KIND == AccessibilityLevel.KIND)


def _recv_json(ws, op: str, timeout: float = 5.0) -> dict:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(msg, str) and json.loads(msg).get("op") == op:
            return json.loads(msg)
    raise AssertionError(f"no {op} message")


def _recv_data(ws, sub_id: int, timeout: float = 5.0) -> bytes:
    """Payload of the next message data frame of subscription ``sub_id`` (opcode 1)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        msg = ws.recv(timeout=max(0.01, deadline - time.monotonic()))
        if isinstance(msg, bytes) and msg[0] == 1:
            sid, _log_time = struct.unpack_from("<IQ", msg, 1)
            if sid == sub_id:
                return msg[13:]
    raise AssertionError(f"no data for subscription {sub_id}")


def _decoder(spec):
    """A protobuf decoder for a channel, from the schema the server advertises."""
    schema = Schema(
        id=1, name=spec.schema_name, encoding=spec.schema_encoding, data=spec.schema_data
    )
    return DecoderFactory().decoder_for("protobuf", schema)


@pytest.fixture
def view(router):
    session = open_session(zenoh_config(mode="client", connect=[router.endpoint]))
    v = LiveView(session, ROBOT, port=0)
    yield v
    v.close()
    session.close()


def test_live_channels_reach_a_websocket_client(router, view):
    robot = Service(ServiceSettings(connect=[router.endpoint], robot_id=ROBOT))
    robot.name = "probe"
    robot.open()
    try:
        robot.bus.publisher(topics.LEVEL).put(LEVEL)  # latched, before anyone views
        time.sleep(0.5)
        with connect(
            f"ws://127.0.0.1:{view.port}", subprotocols=["foxglove.sdk.v1"], open_timeout=5
        ) as ws:
            info = _recv_json(ws, "serverInfo")
            # a viewer cannot publish, call services or change parameters
            assert not {"clientPublish", "services", "parameters"} & set(info["capabilities"])
            channels = {}
            deadline = time.monotonic() + 5
            while len(channels) < len(view.converter.channels()) and time.monotonic() < deadline:
                adv = _recv_json(ws, "advertise")
                channels.update({c["topic"]: c for c in adv["channels"]})
            assert set(channels) == {c.topic for c in view.converter.channels()}
            assert channels[f"/{ROBOT}/camera/color"]["schemaName"] == "foxglove.CompressedImage"
            assert channels[f"/{ROBOT}/nisa/level"]["encoding"] == "json"
            subs = {
                1: f"/{ROBOT}/nisa/level",
                2: f"/{ROBOT}/camera/calibration",
                3: f"/{ROBOT}/camera/color",
            }
            ws.send(
                json.dumps(
                    {
                        "op": "subscribe",
                        "subscriptions": [
                            {"id": i, "channelId": channels[t]["id"]} for i, t in subs.items()
                        ],
                    }
                )
            )
            # the level was latched before the client came: it is sent on subscribing
            assert json.loads(_recv_data(ws, 1))["finer"] == LEVEL.finer
            pub = robot.bus.publisher(topics.RGBD_FRAME)
            pub.put(FRAME)
            cal = _decoder(view.converter.calibration)(_recv_data(ws, 2))
            assert list(cal.K) == [INTR.fx, 0, INTR.cx, 0, INTR.fy, INTR.cy, 0, 0, 1]
            color = _decoder(view.converter.color)(_recv_data(ws, 3))
            assert bytes(color.data) == FRAME.color
    finally:
        robot.close()


def _lan_address() -> str | None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.connect(("192.0.2.1", 9))  # no packet is sent: this only picks the route
            addr = s.getsockname()[0]
        except OSError:
            return None
    return None if addr.startswith("127.") else addr


def test_server_listens_on_loopback_only(router):
    lan = _lan_address()
    if lan is None:
        pytest.skip("this machine has no non-loopback address")
    session = open_session(zenoh_config(mode="client", connect=[router.endpoint]))
    port = free_tcp_port()
    view = LiveView(session, ROBOT, port=port)  # the command's default host
    try:
        socket.create_connection(("127.0.0.1", port), timeout=2).close()
        with pytest.raises(OSError):
            socket.create_connection((lan, port), timeout=2).close()
    finally:
        view.close()
        session.close()


def test_layout_shows_the_robots_channels(tmp_path):
    from services.recorder.view import main

    out = tmp_path / "layout.json"
    assert main(["--robot-id", "r9", "--write-layout", str(out)]) == 0
    layout = json.loads(out.read_text())
    text = json.dumps(layout)
    topics_named = set(re.findall(r'"(/r9/[a-z_/]+)', text))
    channels = {c.topic for c in FoxgloveConverter("r9").channels()}
    assert topics_named and topics_named <= channels
    panels = set(re.findall(r'"panelType": "(\w+)"', text))
    assert {"Image", "ThreeDee", "Log", "Plot", "RawMessages"} <= panels
    assert '"/r9/nisa/level.finer"' in text
