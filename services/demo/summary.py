"""Pure summary of a demo run from the messages observed on the bus (no Zenoh here)."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from schemas.vocab import LEVELS, VALENCES


@dataclass
class Observed:
    """What the demo driver saw. Times are wall-clock seconds; ``truth`` maps frame index to
    (level, finer, in_hold) of the synthetic ground truth."""

    fps: float = 15.0
    truth: dict[int, tuple[str, int, bool]] = field(default_factory=dict)
    levels: list[dict] = field(
        default_factory=list
    )  # level, finer, pose_id, start_frame, latency_ms
    pose_ends: dict[int, int] = field(default_factory=dict)  # pose_id -> end frame
    actions: list[dict] = field(default_factory=list)  # valence, rule, latency_ms or None
    frame_latency_ms: list[float] = field(default_factory=list)
    frames_published: int = 0
    frames_processed: int = 0
    scenarios_done: list[str] = field(default_factory=list)
    status: str = "idle"


def _stats(values: list[float]) -> dict:
    if not values:
        return {"n": 0, "median_ms": None, "p95_ms": None}
    arr = np.asarray(values, dtype=float)
    return {
        "n": int(arr.size),
        "median_ms": round(float(np.median(arr)), 2),
        "p95_ms": round(float(np.percentile(arr, 95)), 2),
    }


def truth_of_pose(
    truth: dict[int, tuple[str, int, bool]], start: int, end: int
) -> tuple[str, int] | None:
    """Majority ground-truth (level, finer) over the held frames start..end (inclusive)."""
    votes = Counter(
        (lv, fi)
        for k in range(start, end + 1)
        if (t := truth.get(k)) is not None and t[2]
        for lv, fi in [t[:2]]
    )
    return votes.most_common(1)[0][0] if votes else None


def plural(n: int, word: str) -> str:
    """``1 pose``, ``2 poses``."""
    return f"{n} {word}{'' if n == 1 else 's'}"


def scored_holds(
    obs: Observed,
) -> list[tuple[tuple[int, int, str, int], tuple[int, int, str, int] | None]]:
    """Each ground-truth hold of at least the 4 s a pose needs to be declared, with the
    detected pose matched to it (None: missed). These are the holds the timeline plots."""
    from services.nisa.scoring import ScoredPose, match_poses

    need = int(round(4.0 * obs.fps))
    holds = [h for h in truth_holds(obs.truth) if h[1] - h[0] + 1 >= need]
    found = detected_holds(obs)
    assigned = match_poses([ScoredPose(*h) for h in holds], [ScoredPose(*d) for d in found])
    return [(h, found[j] if j is not None else None) for h, j in zip(holds, assigned, strict=False)]


def summarise(obs: Observed) -> dict:
    """The demo's summary: levels held, agreement with ground truth, actions, latency.

    Agreement is over the ground-truth holds the timeline shows (scored_holds): a hold no
    pose was detected for counts as a disagreement, as in `accessibot eval`.
    """
    held: dict[str, dict] = {lv: {"poses": 0, "seconds": 0.0} for lv in LEVELS}
    detected = detected_holds(obs)
    for start, end, level, _finer in detected:
        held[level]["poses"] += 1
        held[level]["seconds"] = round(held[level]["seconds"] + (end - start + 1) / obs.fps, 2)
    pairs = scored_holds(obs)
    agree = sum(d is not None and d[2] == h[2] for h, d in pairs)
    agree_finer = sum(d is not None and d[3] == h[3] for h, d in pairs)
    found = sum(d is not None for _, d in pairs)
    valence = Counter(a["valence"] for a in obs.actions)
    share = obs.frames_processed / obs.frames_published if obs.frames_published else None
    n = len(pairs)
    return {
        "status": obs.status,
        "scenarios_done": obs.scenarios_done,
        "levels_held": held,
        "poses_scored": n,
        "poses_found": found,
        "poses_spurious": len(detected) - found,
        "level_agreement": round(agree / n, 4) if n else None,
        "finer_agreement": round(agree_finer / n, 4) if n else None,
        "actions": len(obs.actions),
        "actions_by_valence": {v: valence.get(v, 0) for v in VALENCES},
        "actions_by_rule": dict(sorted(Counter(a["rule"] for a in obs.actions).items())),
        "latency": {
            "frame_to_parts": _stats(obs.frame_latency_ms),
            "pose_to_level": _stats([lv["latency_ms"] for lv in obs.levels]),
            "speech_to_action": _stats(
                [a["latency_ms"] for a in obs.actions if a.get("latency_ms") is not None]
            ),
        },
        "frames": {
            "published": obs.frames_published,
            "processed": obs.frames_processed,
            "processed_share": round(share, 4) if share is not None else None,
        },
    }


def format_summary(s: dict) -> str:
    """Human-readable summary block."""
    lines = [
        "",
        "=== accessibot demo summary ===",
        f"status: {s['status']}; scenarios done: "
        f"{', '.join(x.replace('_', ' ') for x in s['scenarios_done']) or 'none'}",
    ]
    held = ", ".join(
        f"{lv}: {plural(v['poses'], 'pose')} / {v['seconds']:.0f} s"
        for lv, v in s["levels_held"].items()
    )
    lines.append(f"levels held: {held}")
    if s["level_agreement"] is not None:
        lines.append(
            f"agreement with the synthetic ground truth over its "
            f"{plural(s['poses_scored'], 'hold')} of 4 s or more: level "
            f"{100 * s['level_agreement']:.0f} %, finer "
            f"{100 * s['finer_agreement']:.0f} % ({s['poses_found']} found, "
            f"{s['poses_scored'] - s['poses_found']} missed, "
            f"{s['poses_spurious']} spurious)"
        )
    lines.append(
        "robot actions by valence: "
        + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["actions_by_valence"].items())
        + f" (total {s['actions']})"
    )
    names = {
        "frame_to_parts": "frame to part boxes",
        "pose_to_level": "static pose to level",
        "speech_to_action": "speech to robot action",
    }
    for name, st in s["latency"].items():
        if st["n"]:
            lines.append(
                f"latency, {names.get(name, name)}: median {st['median_ms']:.1f} ms, "
                f"p95 {st['p95_ms']:.1f} ms (n={st['n']})"
            )
    fr = s["frames"]
    if fr["processed_share"] is not None:
        lines.append(
            f"frames processed by perception: {fr['processed']} of {fr['published']} "
            f"({100 * fr['processed_share']:.1f} %)"
        )
    return "\n".join(lines)


def truth_holds(truth: dict[int, tuple[str, int, bool]]) -> list[tuple[int, int, str, int]]:
    """Runs of held frames with one ground-truth level: (start, end, level, finer), inclusive."""
    runs: list[tuple[int, int, str, int]] = []
    for k in sorted(truth):
        level, finer, held = truth[k]
        if not held:
            continue
        if runs and runs[-1][1] == k - 1 and runs[-1][2:] == (level, finer):
            runs[-1] = (runs[-1][0], k, level, finer)
        else:
            runs.append((k, k, level, finer))
    return runs


def detected_holds(obs: Observed) -> list[tuple[int, int, str, int]]:
    """The detected poses as (start, end, level, finer), the last level of each pose."""
    last: dict[int, dict] = {}
    for lv in obs.levels:
        last[lv["pose_id"]] = lv
    hold = int(round(4.0 * obs.fps))
    return [
        (
            lv["start_frame"],
            obs.pose_ends.get(pid, lv["start_frame"] + hold),
            lv["level"],
            lv["finer"],
        )
        for pid, lv in sorted(last.items())
    ]
