"""What the hub does with inputs while the link to the robot is down (injected clock, no bus)."""

from services.wizard.hub import OperatorHub
from tests.wizard.robot_actions import robot_action

NOW = 1_700_000_000.0


def _hub(**kw):
    clock = [NOW]
    sent = []
    hub = OperatorHub(
        publish_speech=sent.append,
        publish_operator=sent.append,
        clock=lambda: clock[0],
        ack_timeout_s=5.0,
        **kw,
    )
    events = []
    hub.add_listener(events.append)
    hub.on_alive("behaviour", "robot-1", True)
    hub.on_link(True)
    return hub, clock, sent, events


def _ids(sent):
    return [getattr(m, "input_id", None) or m.action_id for m in sent]


def test_inputs_typed_during_an_outage_are_held_then_sent_in_order():
    hub, clock, sent, events = _hub()
    before = hub.speech("just before the cut")  # published, not yet acknowledged
    clock[0] += 1.0
    hub.on_link(False, "the robot's router did not answer within 1 s")
    assert events[-1] == {
        "type": "link",
        "link": {
            "up": False,
            "since_s": NOW + 1.0,
            "detail": "the robot's router did not answer within 1 s",
        },
    }
    held = [
        hub.speech("typed during the cut"),
        hub.operator("say", text="One moment."),
        hub.operator("emergency_stop"),
    ]
    assert [r.status for r in held] == ["held"] * 3
    assert _ids(sent) == [before.input_id, held[2].input_id]  # a stop is tried at once too
    assert "sent now, and again" in held[2].reason
    assert "link to the robot is down" in held[0].reason
    assert hub.snapshot()["link"]["up"] is False
    clock[0] += 20.0
    hub.on_link(True)
    # what was held goes out in the order typed, with its own id; what was in flight when the
    # link went down goes again (same id: behaviour ignores a duplicate)
    assert _ids(sent)[2:] == [before.input_id] + [r.input_id for r in held]
    assert [hub.tracker.get(r.input_id).status for r in held] == ["pending"] * 3
    assert hub.tracker.get(before.input_id).attempts == 2
    clock[0] += 1.0
    hub.tick()  # nothing more to settle: no third copy
    assert len(sent) == 6


def test_inputs_older_than_the_limit_are_refused_visibly_but_a_stop_goes():
    hub, clock, sent, events = _hub(held_max_age_s=30.0)
    hub.on_link(False)
    old = hub.speech("an answer that is stale by now")
    stop = hub.operator("emergency_stop")
    clock[0] += 100.0
    hub.on_link(True)
    rec = hub.tracker.get(old.input_id)
    assert rec.status == "not_delivered" and "typed 100 s ago" in rec.reason
    assert _ids(sent) == [stop.input_id] * 2  # tried at once, and again: never too old
    assert any(
        e["type"] == "input"
        and e["input"]["id"] == old.input_id
        and e["input"]["status"] == "not_delivered"
        for e in events
    )
    assert hub.resend(old.input_id).status == "pending"  # the operator may still send it


def test_held_inputs_wait_for_behaviour_then_are_refused_visibly():
    hub, clock, sent, events = _hub()
    hub.on_link(False)
    rec = hub.speech("hello?")
    hub.on_alive("behaviour", "robot-1", False)  # the lease expired during the cut
    clock[0] += 5.0
    hub.on_link(True)
    assert hub.tracker.get(rec.input_id).status == "held"  # behaviour's token is not back yet
    clock[0] += 1.0
    hub.on_alive("behaviour", "robot-1", True)
    hub.tick()
    assert _ids(sent) == [rec.input_id]
    # and when behaviour never comes back, the held input is refused, visibly
    hub.on_link(False)
    lost = hub.speech("anyone?")
    hub.on_alive("behaviour", "robot-1", False)
    hub.on_link(True)
    hub.tick()
    assert hub.tracker.get(lost.input_id).status == "held"
    clock[0] += 3.5
    hub.tick()
    rec = hub.tracker.get(lost.input_id)
    assert rec.status == "not_delivered" and "not alive" in rec.reason


def test_an_input_in_flight_when_the_link_went_is_resent_unless_too_old():
    hub, clock, sent, events = _hub(held_max_age_s=30.0)
    fresh = hub.speech("sent just before the cut")
    clock[0] += 0.5
    hub.on_link(False)
    clock[0] += 10.0
    hub.tick()  # the ack timeout (5 s) passes during the outage: visible, resendable
    assert hub.tracker.get(fresh.input_id).status == "not_acknowledged"
    hub.on_link(True)
    assert _ids(sent) == [fresh.input_id] * 2  # same id again
    assert hub.tracker.get(fresh.input_id).status == "pending"
    old = hub.speech("sent before a long cut")
    hub.on_link(False)
    clock[0] += 100.0
    hub.on_link(True)
    rec = hub.tracker.get(old.input_id)
    assert rec.status == "not_delivered" and "typed 100 s ago" in rec.reason
    assert _ids(sent).count(old.input_id) == 1


def test_an_acknowledgement_racing_the_publish_is_never_overtaken_by_pending():
    """The behaviour service may acknowledge on another thread before the hub has told the page
    the input is pending: the page must still see pending, then acknowledged."""
    import threading
    import time

    from schemas.interaction import InteractionState

    acks: list[threading.Thread] = []

    def publish(msg) -> None:  # the ack comes back at once, on the subscriber's thread
        state = InteractionState(
            status="running",
            scenario="robot_tutor",
            stage="logic",
            last_input_id=msg.input_id,
            time_s=NOW,
        )
        acks.append(threading.Thread(target=hub.on_state, args=(state,)))
        acks[-1].start()

    hub = OperatorHub(
        publish_speech=publish,
        publish_operator=lambda m: None,
        clock=lambda: NOW,
        ack_timeout_s=5.0,
    )
    seen: list[tuple[str, str]] = []

    def listener(event: dict) -> None:
        if event["type"] == "transcript":
            time.sleep(0.05)  # a slow listener: the ack thread gets every chance to overtake
        if event["type"] == "input":
            seen.append((event["input"]["id"], event["input"]["status"]))

    hub.add_listener(listener)
    hub.on_alive("behaviour", "robot-1", True)
    hub.on_link(True)
    ids = [hub.speech(f"sentence {i}").input_id for i in range(3)]
    for t in acks:
        t.join(5)
    for input_id in ids:
        assert [s for i, s in seen if i == input_id] == ["pending", "acknowledged"]


def test_voice_test_counts_a_reply_that_comes_before_the_send_returns():
    # On a loaded machine the robot's reply (a zenoh thread) can be handled before
    # voice_test_start's own publish returns; here the publish itself delivers it.
    hub, clock, sent, events = _hub()

    def publish_and_reply(msg):
        sent.append(msg)
        hub.on_action(
            robot_action("a1", "This is a voice test.", reply=msg.action_id, rule="operator.say")
        )

    hub._publish_operator = publish_and_reply
    hub.voice_test_start()
    assert hub.voice_test is True
    assert {c.name: c for c in hub.checks()}["voice"].state == "ok"


def test_voice_test_fails_when_the_robot_is_unreachable():
    hub, clock, sent, events = _hub()
    hub.on_link(False, "no answer")
    hub.voice_test_start()
    assert hub.voice_test is False


def test_an_undo_acknowledged_before_the_send_returns_still_marks_its_target():
    # The robot's acknowledgement (a zenoh thread) can be handled right after the send is
    # recorded and before operator() looks at the undo's status: here the delivery does it.
    hub, clock, sent, events = _hub()
    said = hub.speech("the eagle")
    deliver = hub._deliver

    def deliver_then_ack(msg):
        rec = deliver(msg)
        hub.on_action(
            robot_action("a2", "Let us try that again.", reply=msg.action_id, rule="operator.undo")
        )
        return rec

    hub._deliver = deliver_then_ack
    undo = hub.operator("undo")
    assert hub.tracker.get(undo.input_id).status == "acknowledged"
    assert hub.tracker.get(said.input_id).undone_by == undo.input_id
