"""The pre-session checklist: is everything ready before a participant comes in?

Pure: it reads plain snapshots (liveliness, health, the latest perception state, a voice test
result, free disk space) and returns one :class:`Check` per item.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Literal, Mapping

from schemas.health import Health

CheckState = Literal["ok", "fail", "unknown"]
#: Services the robot needs for a session (the wizard itself excluded).
ROBOT_SERVICES = ("sensor", "perception", "nisa", "behaviour")
#: Perception states meaning there is no usable background model yet.
NO_BACKGROUND = ("no_background", "learning_background")
#: Counter names, in order of preference, under which behaviour may report free log space.
DISK_COUNTERS = ("disk_free_bytes", "log_disk_free_bytes", "disk_free_mb", "disk_free_gb")
_COUNTER_SCALE = {
    "disk_free_bytes": 1.0,
    "log_disk_free_bytes": 1.0,
    "disk_free_mb": 1e6,
    "disk_free_gb": 1e9,
}


@dataclass(frozen=True)
class Check:
    """One checklist item."""

    name: str
    label: str
    state: CheckState
    detail: str

    def to_json(self) -> dict:
        return asdict(self)


def _background(health: Mapping[str, Health], frame_state: str | None) -> Check:
    label = "Empty-scene background captured"
    h = health.get("perception")
    state = frame_state or (h.detail.split(":")[0].strip() if h is not None else None)
    if state is None:
        return Check("background", label, "unknown", "no perception state received yet")
    if state in NO_BACKGROUND:
        return Check(
            "background",
            label,
            "fail",
            f"perception reports {state}: capture the empty scene before the participant enters",
        )
    return Check("background", label, "ok", f"perception state {state}")


def _voice(health: Mapping[str, Health], voice_test: bool | None) -> Check:
    label = "Robot voice working"
    if voice_test:
        return Check("voice", label, "ok", "test utterance answered by the robot")
    h = health.get("behaviour")
    spoken = 0.0
    if h is not None:
        spoken = max(
            (
                v
                for k, v in h.counters.items()
                if any(w in k for w in ("utterance", "tts", "spoken", "voice"))
                and "error" not in k
                and "fail" not in k
            ),
            default=0.0,
        )
    if spoken > 0:
        return Check("voice", label, "ok", f"behaviour reports {spoken:g} utterances spoken")
    if voice_test is False:
        return Check("voice", label, "fail", "the test utterance got no answer from the robot")
    return Check("voice", label, "unknown", "press 'Test voice' and listen")


def _link(alive: Mapping[str, int]) -> Check:
    label = "Link to the robot up"
    missing = [s for s in ROBOT_SERVICES if alive.get(s, 0) <= 0]
    if not missing:
        return Check("link", label, "ok", "alive: " + ", ".join(ROBOT_SERVICES))
    return Check("link", label, "fail", "not alive: " + ", ".join(missing))


def _disk(
    health: Mapping[str, Health], local_free_bytes: float | None, path: str, min_free_bytes: float
) -> Check:
    label = "Disk space for the session log"
    free, source = None, ""
    h = health.get("behaviour")
    if h is not None:
        for name in DISK_COUNTERS:
            if name in h.counters:
                free, source = h.counters[name] * _COUNTER_SCALE[name], "behaviour reports"
                break
    if free is None and local_free_bytes is not None:
        free, source = local_free_bytes, f"{path} has"
    if free is None:
        return Check("disk", label, "unknown", "free space not known")
    state: CheckState = "ok" if free >= min_free_bytes else "fail"
    return Check(
        "disk",
        label,
        state,
        f"{source} {free / 1e9:.1f} GB free (need {min_free_bytes / 1e9:.1f} GB)",
    )


def evaluate(
    *,
    alive: Mapping[str, int],
    health: Mapping[str, Health],
    frame_state: str | None = None,
    voice_test: bool | None = None,
    local_free_bytes: float | None = None,
    disk_path: str = ".",
    min_free_bytes: float = 1e9,
) -> list[Check]:
    """The four checks, in the order the operator goes through them.

    alive: service -> number of live instances. health: service -> its latest Health.
    frame_state: latest ``FrameParts.state`` (None if none yet). voice_test: result of the
    operator's test utterance (None = not tried). local_free_bytes: ``shutil.disk_usage`` of
    ``disk_path``, used when behaviour does not report its own.
    """
    return [
        _background(health, frame_state),
        _voice(health, voice_test),
        _link(alive),
        _disk(health, local_free_bytes, disk_path, min_free_bytes),
    ]
