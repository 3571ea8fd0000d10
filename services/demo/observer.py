"""The demo's view of the bus: shows what happens live and collects what the summary needs."""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

from schemas import (
    AccessibilityLevel,
    FrameParts,
    FrameTruth,
    Health,
    InteractionState,
    OperatorAction,
    RobotAction,
    SpeechInput,
    StaticPoseEvent,
    topics,
)
from schemas.topics import health_topic
from services.runtime import Service

from .summary import Observed, plural


def describe_action(a: RobotAction) -> str:
    """What the robot does, in words: its face, voice, gestures and utterance."""
    if a.silence:
        return "robot: stops speaking and moving (emergency stop)"
    how = [a.face.replace("_", " ") + " face", a.valence.replace("_", " ") + " voice"]
    if a.gestures:
        how.append(" and ".join(g.replace("_", " ") for g in a.gestures))
    said = f'"{a.utterance}"' if a.utterance else "(says nothing)"
    return f"robot: {said}  ({', '.join(how)})"


def describe_pose(lv: AccessibilityLevel, levels: int, end_frame: int | None, fps: float) -> str:
    """One line per static pose: its final level, what it rests on, how often it was refined."""
    c = lv.components
    side = {"A": "away", "N": "neutral", "T": "toward"}
    held = (
        f"held {(end_frame - lv.start_frame + 1) / fps:.1f} s"
        if end_frame is not None
        else "still held at the end"
    )
    refits = f", level refined {plural(levels - 1, 'time')} while held" if levels > 1 else ""
    return (
        f"pose {lv.pose_id}: level {lv.level} (finer {lv.finer} of 12), {held}{refits}; "
        f"lower trunk {side[c.lower_trunk]}, upper trunk {side[c.upper_trunk]}, "
        f"lean {c.lean}, arms {side[c.arms]}"
    )


class DemoObserver(Service):
    """Subscribes to the interaction's keys; prints one line per event; fills :class:`Observed`."""

    name = "demo"

    def __init__(self, settings, *, fps: float, out: TextIO | None = None) -> None:
        super().__init__(settings)
        self.obs = Observed(fps=fps)
        self.out = out or sys.stdout
        self.t0 = time.time()
        self.done = threading.Event()
        self._lock = threading.Lock()
        self._speech_sent: dict[str, float] = {}
        self._last_scenario: str | None = None
        self._was_running = False
        # pose id -> (latest level, levels received): printed once, when the pose ends
        self._pending: dict[int, tuple[AccessibilityLevel, int]] = {}

    def say(self, text: str) -> None:
        with self._lock:
            self.out.write(f"[{time.time() - self.t0:6.1f} s] {text}\n")
            self.out.flush()

    def setup(self) -> None:
        b = self.bus
        b.subscribe(topics.FRAME_TRUTH, self.on_truth, latest=False)
        b.subscribe(topics.FRAME_PARTS, self.on_parts)
        b.subscribe(topics.LEVEL, self.on_level)
        b.subscribe(topics.STATIC_POSE_EVENT, self.on_pose_event)
        b.subscribe(topics.SPEECH, self.on_speech)
        b.subscribe(topics.OPERATOR, self.on_operator)
        b.subscribe(topics.ROBOT_ACTION, self.on_action)
        b.subscribe(topics.INTERACTION_STATE, self.on_state)
        b.subscribe(health_topic("sensor"), self.on_health)
        b.subscribe(health_topic("perception"), self.on_health)

    def on_truth(self, t: FrameTruth) -> None:
        p = t.pose
        self.obs.truth[t.frame_index] = (p.level, p.finer, p.in_hold)

    def on_parts(self, f: FrameParts) -> None:
        self.obs.frame_latency_ms.append((time.time() - f.capture_time_s) * 1e3)

    def on_level(self, lv: AccessibilityLevel) -> None:
        if lv.capture_time_s < self.t0:  # a latched level of an earlier run
            return
        latency = (time.time() - lv.capture_time_s) * 1e3
        self.obs.levels.append(
            {
                "level": lv.level,
                "finer": lv.finer,
                "pose_id": lv.pose_id,
                "start_frame": lv.start_frame,
                "latency_ms": latency,
            }
        )
        with self._lock:
            _, n = self._pending.get(lv.pose_id, (lv, 0))
            self._pending[lv.pose_id] = (lv, n + 1)

    def _print_pose(self, pose_id: int, end_frame: int | None) -> None:
        with self._lock:
            entry = self._pending.pop(pose_id, None)
        if entry is None:
            return
        self.say(describe_pose(entry[0], entry[1], end_frame, self.obs.fps))

    def flush_poses(self) -> None:
        """Print the poses still held when the run ends."""
        for pid in sorted(self._pending):
            self._print_pose(pid, None)

    def on_pose_event(self, ev: StaticPoseEvent) -> None:
        if ev.event == "end" and ev.end_frame is not None:
            self.obs.pose_ends[ev.pose_id] = ev.end_frame
            self._print_pose(ev.pose_id, ev.end_frame)

    def on_speech(self, s: SpeechInput) -> None:
        self._speech_sent[s.input_id] = s.sent_time_s
        cat = f" (the operator marked it {s.category.replace('_', ' ')})" if s.category else ""
        self.say(
            f'participant: "{s.transcript}"{cat}'
            if s.transcript
            else f"participant says nothing{cat}"
        )

    def on_operator(self, a: OperatorAction) -> None:
        self.say(f"operator: {a.action.replace('_', ' ')}" + (f' "{a.text}"' if a.text else ""))

    def on_action(self, a: RobotAction) -> None:
        sent = self._speech_sent.get(a.in_reply_to or "")
        latency = (time.time() - sent) * 1e3 if sent is not None else None
        self.obs.actions.append({"valence": a.valence, "rule": a.rule, "latency_ms": latency})
        self.say(describe_action(a))

    def on_state(self, st: InteractionState) -> None:
        self.obs.status = st.status
        if st.scenario and st.scenario != self._last_scenario:
            if self._last_scenario and self._last_scenario not in self.obs.scenarios_done:
                self.obs.scenarios_done.append(self._last_scenario)
            self._last_scenario = st.scenario
            kind = {"aware": "accessibility-aware", "non_aware": "not accessibility-aware"}.get(
                st.behaviour_type or "", ""
            )
            self.say(f"--- {st.scenario.replace('_', ' ')} ({kind} robot) ---")
        if st.status == "running":
            self._was_running = True
        if self._was_running and st.status in ("finished", "stopped"):
            if self._last_scenario and self._last_scenario not in self.obs.scenarios_done:
                self.obs.scenarios_done.append(self._last_scenario)
            self.done.set()

    def on_health(self, h: Health) -> None:
        frames = int(h.counters.get("frames", 0))
        if h.service == "sensor":
            self.obs.frames_published = max(self.obs.frames_published, frames)
        elif h.service == "perception":
            self.obs.frames_processed = max(self.obs.frames_processed, frames)
