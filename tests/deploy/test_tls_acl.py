"""The robot's mutual-TLS router with access control (deploy/robot-router-tls.json5), for real.

An in-process router is opened from a copy of the shipped file (free ports, certificates from
deploy/make-certs.sh in a temp folder). Clients: the robot's own services over loopback TCP
(robot-services.json5), the operator's wizard over TLS (laptop-wizard-tls.json5) and variants of
that file with another certificate. A drop is proven with a sentinel: the denied message is put
before an allowed one on the same session; once the allowed one has arrived, the denied one would
have too.
"""

from __future__ import annotations

import json
import time

import pytest
import zenoh
from deploy_helpers import (
    FAIL_OPEN_MS,
    ROBOT,
    Watch,
    deliver,
    deployed_copy,
    dropped,
    laptop_conf,
    robot_conf,
)

from schemas import AccessibilityLevel, PoseComponents, SpeechInput
from schemas.codec import encode
from schemas.topics import AUDIO, LEVEL, RGBD_FRAME, SPEECH, health_topic, liveliness_key_all
from services.runtime import Service, ServiceSettings, ServiceThread, wait_until
from services.runtime.session import zenoh_config

SPEECH_KEY = SPEECH.key(ROBOT)
OPERATOR_KEY = f"accessibot/{ROBOT}/wizard/operator"
LEVEL_KEY = LEVEL.key(ROBOT)
STATE_KEY = f"accessibot/{ROBOT}/behaviour/state"
RGBD_KEY = RGBD_FRAME.key(ROBOT)


def test_wizard_certificate_may_send_operator_input_only(tmp_path, tls_router, certs, sessions):
    robot = sessions(robot_conf(tmp_path, tls_router))
    watch = Watch(robot)
    wizard = sessions(laptop_conf(tmp_path, tls_router, certs))
    speech = encode(SpeechInput(input_id="s1", transcript="I like robots", sent_time_s=time.time()))
    assert deliver(wizard, SPEECH_KEY, watch, speech)
    assert deliver(wizard, OPERATOR_KEY, watch)
    # the operator cannot pose as a robot service
    assert dropped(wizard, LEVEL_KEY, watch, sentinel_key=OPERATOR_KEY)
    assert dropped(wizard, STATE_KEY, watch, sentinel_key=SPEECH_KEY)


def test_a_robot_service_certificate_publishes_its_own_keys_only(
    tmp_path, tls_router, certs, sessions
):
    robot = sessions(robot_conf(tmp_path, tls_router))
    watch = Watch(robot)
    laptop_watch = Watch(sessions(laptop_conf(tmp_path, tls_router, certs)))
    nisa = sessions(laptop_conf(tmp_path, tls_router, certs, cert="nisa"))
    assert deliver(nisa, LEVEL_KEY, watch)
    assert deliver(nisa, LEVEL_KEY, laptop_watch)  # and it reaches the operator
    assert dropped(nisa, SPEECH_KEY, watch, sentinel_key=LEVEL_KEY)
    assert dropped(nisa, OPERATOR_KEY, laptop_watch, sentinel_key=LEVEL_KEY)
    assert dropped(nisa, STATE_KEY, watch, sentinel_key=LEVEL_KEY)  # behaviour's, not nisa's


def test_robot_loopback_clients_publish_all_but_operator_input(
    tmp_path, tls_router, certs, sessions
):
    laptop_watch = Watch(sessions(laptop_conf(tmp_path, tls_router, certs)))
    robot_watch = Watch(sessions(robot_conf(tmp_path, tls_router)))
    robot = sessions(robot_conf(tmp_path, tls_router))  # a second session: no local shortcut
    for key in (STATE_KEY, LEVEL_KEY, RGBD_KEY, AUDIO.key(ROBOT)):  # the microphone too
        assert deliver(robot, key, laptop_watch)
    assert dropped(robot, SPEECH_KEY, robot_watch, sentinel_key=STATE_KEY)
    assert dropped(robot, OPERATOR_KEY, laptop_watch, sentinel_key=STATE_KEY)


def test_another_name_of_our_ca_gets_nothing(tmp_path, tls_router, certs, sessions):
    """Default deny: a valid certificate of our CA whose name has no policy (here the router's)."""
    robot = sessions(robot_conf(tmp_path, tls_router))
    watch = Watch(robot)
    stranger = sessions(laptop_conf(tmp_path, tls_router, certs, cert="router"))
    stranger_watch = Watch(stranger)
    publisher = sessions(robot_conf(tmp_path, tls_router))
    assert deliver(publisher, LEVEL_KEY, watch)  # the router routes; the stranger is connected
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        stranger.put(SPEECH_KEY, b"x")
        stranger.put(LEVEL_KEY, b"x")
        publisher.put(STATE_KEY, b"y")
        time.sleep(0.05)
    assert not watch.seen(SPEECH_KEY) and not watch.seen(LEVEL_KEY, b"x")
    assert not stranger_watch.seen(STATE_KEY)


@pytest.mark.parametrize("cert", ["intruder", None], ids=["other-ca", "no-certificate"])
def test_client_without_our_certificate_is_refused(tmp_path, tls_router, certs, sessions, cert):
    watch = Watch(sessions(robot_conf(tmp_path, tls_router)))
    conf = laptop_conf(tmp_path, tls_router, certs, cert=cert, timeout_ms=FAIL_OPEN_MS)
    with pytest.raises(zenoh.ZError, match="Unable to connect"):
        sessions(conf)
    assert not watch.seen(SPEECH_KEY)


def test_plain_tcp_on_the_tls_port_is_refused(tmp_path, tls_router, sessions):
    conf = zenoh_config(mode="client", connect=[f"tcp/127.0.0.1:{tls_router.lan}"])
    conf.insert_json5("connect/timeout_ms", str(FAIL_OPEN_MS))
    with pytest.raises(zenoh.ZError):
        sessions(conf)


def test_wizard_must_name_the_robot_as_its_certificate_does(tmp_path, tls_router, certs, sessions):
    # 127.0.0.1 and localhost are in the certificate; another name of this machine is not
    path = deployed_copy(
        "laptop-wizard-tls.json5", tmp_path, ports=tls_router, certs=certs, host="127.0.0.1"
    )
    robot_watch = Watch(sessions(robot_conf(tmp_path, tls_router)))
    assert deliver(sessions(zenoh_config(mode="client", config_file=path)), SPEECH_KEY, robot_watch)
    path = deployed_copy(
        "laptop-wizard-tls.json5", tmp_path, ports=tls_router, certs=certs, host="127.0.0.2"
    )
    conf = zenoh_config(mode="client", config_file=path)
    conf.insert_json5("connect/timeout_ms", str(FAIL_OPEN_MS))
    with pytest.raises(zenoh.ZError):
        sessions(conf)


# --- the runtime's services across the TLS link ----------------------------------------------


class RobotNisa(Service):
    name = "nisa"

    def setup(self) -> None:
        self.speech: list[SpeechInput] = []
        self.wizard_health: list = []
        self.level_pub = self.bus.publisher(LEVEL)
        self.bus.subscribe(SPEECH, self.speech.append)
        self.bus.subscribe(health_topic("wizard"), self.wizard_health.append)


class LaptopWizard(Service):
    name = "wizard"

    def setup(self) -> None:
        self.levels: list[AccessibilityLevel] = []
        self.nisa_health: list = []
        self.speech_pub = self.bus.publisher(SPEECH)
        self.bus.subscribe(LEVEL, self.levels.append)
        self.bus.subscribe(health_topic("nisa"), self.nisa_health.append)


def _level() -> AccessibilityLevel:
    components = PoseComponents(
        lower_trunk="T",
        upper_trunk="N",
        lean="forward",
        arms="T",
        lower_trunk_angle_deg=1.5,
        upper_trunk_angle_deg=7.0,
        lean_toward_deg=12.0,
        lean_side_deg=-2.0,
        arms_offset_m=-0.12,
    )
    return AccessibilityLevel(
        level="IV",
        finer=11,
        components=components,
        method="multimodal",
        pose_id=3,
        start_frame=10,
        stream_time_s=4.0,
        capture_time_s=time.time(),
    )


def test_services_work_across_the_tls_link(tmp_path, tls_router, certs, capsys):
    """Settings as in robot.toml / laptop.toml: connect = [], the endpoint from the deploy file."""
    robot_file = deployed_copy("robot-services.json5", tmp_path, ports=tls_router)
    laptop_file = deployed_copy("laptop-wizard-tls.json5", tmp_path, ports=tls_router, certs=certs)
    robot = RobotNisa(
        ServiceSettings(robot_id=ROBOT, connect=[], zenoh_config=robot_file, health_period_s=0.3)
    )
    with ServiceThread(robot):
        level = _level()
        robot.level_pub.put(level)  # before the operator joins: latched, cached for late joiners
        wizard = LaptopWizard(
            ServiceSettings(
                robot_id=ROBOT, connect=[], zenoh_config=laptop_file, health_period_s=0.3
            )
        )
        with ServiceThread(wizard):
            assert wait_until(lambda: wizard.levels, timeout=5.0), "latched level not received"
            assert wizard.levels[0] == level
            n = iter(range(1000))
            assert wait_until(
                lambda: (
                    wizard.speech_pub.put(
                        SpeechInput(
                            input_id=f"s{next(n)}", transcript="yes", sent_time_s=time.time()
                        )
                    ),
                    bool(robot.speech),
                )[1],
                timeout=5.0,
                interval=0.1,
            )
            assert robot.speech[0].transcript == "yes"
            assert wait_until(lambda: wizard.nisa_health and robot.wizard_health, timeout=5.0)
            assert wizard.nisa_health[-1].service == "nisa"
            replies = list(wizard._session.liveliness().get(liveliness_key_all(ROBOT), timeout=2.0))
            alive = {str(r.ok.key_expr).split("/")[3] for r in replies if r.ok is not None}
            assert {"nisa", "wizard"} <= alive
            # `accessibot status` on the laptop, as README.md says (bare --connect)
            from services.runtime.status import main as status_main

            capsys.readouterr()
            status_main(
                [
                    "--robot-id",
                    ROBOT,
                    "--zenoh-config",
                    str(laptop_file),
                    "--connect",
                    "--timeout",
                    "1.0",
                    "--json",
                ]
            )
            status = json.loads(capsys.readouterr().out)
            assert status["nisa"]["alive"] and not status["sensor"]["alive"]


def test_frames_to_the_laptop_are_thinned_not_those_to_the_robot(
    tmp_path, tls_router, certs, sessions
):
    laptop = Watch(sessions(laptop_conf(tmp_path, tls_router, certs)))
    robot_seen: list[int] = []
    robot = sessions(robot_conf(tmp_path, tls_router))
    robot.declare_subscriber(RGBD_KEY, lambda s: robot_seen.append(int(s.payload.to_bytes())))
    camera = sessions(robot_conf(tmp_path, tls_router))
    assert deliver(camera, LEVEL_KEY, laptop)  # both routes are up
    n, period = 40, 0.01  # ~100 fps; the rule lets 5 Hz through
    t0 = time.monotonic()
    for i in range(n):
        camera.put(RGBD_KEY, str(i).encode())
        time.sleep(period)
    span_s = time.monotonic() - t0  # measured: a loaded machine stretches it, the bound follows
    assert wait_until(lambda: len(robot_seen) == n, timeout=5.0)
    assert robot_seen == list(range(n))  # every frame to the robot, in order
    time.sleep(0.2)
    to_laptop = laptop.count(RGBD_KEY)
    assert 1 <= to_laptop <= 2 + 5.0 * span_s and to_laptop < n, (to_laptop, span_s)
