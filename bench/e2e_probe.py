"""The e2e bench's client on the bus (bench/e2e.py): it plays the operator (session starts,
participant answers) and timestamps what the system publishes on the one wall clock every
process shares (``time.time()``): parts of each frame, the static pose and level of each pose,
the robot's reply to each answer, and the raw rgbd frames it counts without decoding them;
of the frames that declare a pose, what perception's own timings say they cost.
"""

from __future__ import annotations

import threading
import time
import uuid

from schemas import (
    AccessibilityLevel,
    FrameParts,
    Health,
    InteractionState,
    OperatorAction,
    RobotAction,
    SpeechInput,
    StaticPose,
    topics,
)
from schemas.topics import health_key_all
from services.runtime import Service, ServiceSettings

#: The robot id of the bench's system.
ROBOT = "e2e"


class E2EProbe(Service):
    """The bench's client on the bus: the operator's inputs out, what the system does in."""

    name = "e2e_bench"

    def __init__(self, settings: ServiceSettings) -> None:
        super().__init__(settings)
        self.services_health: dict[str, Health] = {}  # latest Health of each service

    def setup(self) -> None:
        self._lock = threading.Lock()
        self.measuring = False
        self.t_open = time.time()
        self.parts_ms: list[float] = []
        self.parts_ok = 0
        self.level_ms: list[float] = []
        self.levels_seen: set[int] = set()
        self.compute_ms: list[float] = []
        self.pose_ms: list[float] = []
        self.pose_at: dict[int, float] = {}
        self.nisa_ms: list[float] = []
        # The declaring frame's FrameParts and its StaticPose travel on two keys: either may
        # arrive first. Frames that declared a pose, parts not yet seen; parts of recent frames.
        self.declared_frames: set[int] = set()
        self.recent_timings: dict[int, dict[str, float]] = {}
        self.declaring_compute_ms: list[float] = []
        self.declaring_hold_ms: list[float] = []
        self.sent: dict[str, float] = {}
        self.reply_ms: dict[str, float] = {}
        self.rgbd_count = 0
        self.parts_count = 0
        self.state: InteractionState | None = None
        b = self.bus
        b.subscribe(topics.FRAME_PARTS, self.on_parts, latest=False)
        b.subscribe(topics.LEVEL, self.on_level)
        b.subscribe(topics.STATIC_POSE, self.on_pose)
        b.subscribe(topics.ROBOT_ACTION, self.on_action)
        b.subscribe(topics.INTERACTION_STATE, self.on_state)
        b.subscribe(topics.health_topic("sensor"), self.on_health, key=health_key_all(ROBOT))
        # count frames without decoding them: the bench must not compete with perception
        self._rgbd_sub = b.session.declare_subscriber(topics.RGBD_FRAME.key(ROBOT), self._on_rgbd)
        self.speech_pub = b.publisher(topics.SPEECH)
        self.operator_pub = b.publisher(topics.OPERATOR)

    def _on_rgbd(self, _sample) -> None:
        if self.measuring:
            self.rgbd_count += 1

    def on_parts(self, f: FrameParts) -> None:
        now = time.time()
        if f.state == "ok":
            self.parts_ok += 1
        if self.measuring:
            self.parts_count += 1
            self.parts_ms.append((now - f.capture_time_s) * 1e3)
            self.compute_ms.append(sum(f.timings_ms.values()))
        with self._lock:
            if f.frame_index in self.declared_frames:
                self.declared_frames.discard(f.frame_index)
                self._declaring(f.timings_ms)
            else:
                self.recent_timings[f.frame_index] = dict(f.timings_ms)
                if len(self.recent_timings) > 256:
                    del self.recent_timings[next(iter(self.recent_timings))]

    def _declaring(self, timings_ms: dict[str, float]) -> None:
        self.declaring_compute_ms.append(sum(timings_ms.values()))
        self.declaring_hold_ms.append(timings_ms.get("ellipsoids", 0.0))

    def on_pose(self, pose: StaticPose) -> None:
        now = time.time()
        if pose.capture_time_s < self.t_open or pose.pose_id in self.pose_at:
            return
        self.pose_at[pose.pose_id] = now
        if self.measuring:
            self.pose_ms.append((now - pose.capture_time_s) * 1e3)
            with self._lock:
                seen = self.recent_timings.pop(pose.declared_frame, None)
                if seen is not None:
                    self._declaring(seen)
                else:
                    self.declared_frames.add(pose.declared_frame)

    def on_level(self, lv: AccessibilityLevel) -> None:
        now = time.time()
        if lv.capture_time_s < self.t_open or lv.pose_id in self.levels_seen:
            return  # a latched level of an earlier run, or a later update of the same pose
        self.levels_seen.add(lv.pose_id)
        if self.measuring:
            self.level_ms.append((now - lv.capture_time_s) * 1e3)
            if lv.pose_id in self.pose_at:
                self.nisa_ms.append((now - self.pose_at[lv.pose_id]) * 1e3)

    def on_action(self, a: RobotAction) -> None:
        now = time.time()
        with self._lock:
            sent = self.sent.get(a.in_reply_to or "")
            if sent is not None and a.in_reply_to not in self.reply_ms:
                self.reply_ms[a.in_reply_to] = (now - sent) * 1e3

    def on_state(self, st: InteractionState) -> None:
        self.state = st

    def on_health(self, h: Health) -> None:
        self.services_health[h.service] = h

    def running(self) -> bool:
        return self.state is not None and self.state.status == "running"

    def session_start(self, participant_id: str) -> None:
        self.operator_pub.put(
            OperatorAction(
                action_id=f"bench-{uuid.uuid4().hex[:10]}",
                action="session_start",
                participant_id=participant_id,
                participant_name="Bench",
                behaviour_type="aware",
                scenario_order=["robot_tutor", "restaurant_finder"],
                operator_id="bench",
                sent_time_s=time.time(),
            )
        )

    def say(self, transcript: str) -> str:
        iid = f"bench-{uuid.uuid4().hex[:10]}"
        t = time.time()
        with self._lock:
            self.sent[iid] = t
        self.speech_pub.put(
            SpeechInput(input_id=iid, transcript=transcript, operator_id="bench", sent_time_s=t)
        )
        return iid

    def teardown(self) -> None:
        try:
            self._rgbd_sub.undeclare()
        except Exception:
            pass
