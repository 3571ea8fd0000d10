"""`accessibot study-demo OUT --participants N --seed S`: a whole Section V study, offline.

Each scripted participant (services.study.participant) meets the robot twice, once per
behaviour type, both scenarios each time, in the counterbalanced plan of the wizard's
``counterbalance.assign`` (half aware first; scenario order A B | B A). Every session runs
through the behaviour service's own core (:class:`BehaviourController` over the interaction
engine) with an injected :class:`FakeClock` and the same messages the bus would carry, so the
session logs are the ones a live run writes. The inputs of each session are kept as a script
(``OUT/scripts/<participant>-<session>.json``) that a bus run can replay.

Writes ``OUT/logs/*.jsonl``, ``OUT/questionnaire.csv``, ``OUT/self_report.csv`` and
``OUT/scripts/``, then the analysis into ``OUT/analysis/`` (tables, box plots, analysis.json) and
prints its tables (``accessibot analyse OUT`` redoes it at any time).
"""

from __future__ import annotations

import argparse
import json
import logging
import time
from collections import defaultdict
from pathlib import Path
from typing import Sequence

import numpy as np

from schemas.interaction import OperatorAction, SpeechInput
from schemas.nisa import AccessibilityLevel, PoseComponents
from services.behaviour.controller import BehaviourController
from services.behaviour.engine import EngineConfig
from services.behaviour.events import FakeClock
from services.wizard.counterbalance import assign

from .participant import Participant, ParticipantModel
from .questionnaires import (
    QUESTIONNAIRE_COLUMNS,
    SELF_REPORT_COLUMNS,
    Instruments,
    load_instruments,
    write_rows,
)

log = logging.getLogger(__name__)
#: Fake-clock start of the study (s since the Unix epoch) and the paper's week between sessions.
STUDY_START = 1_760_000_000.0
WEEK_S = 7 * 24 * 3600.0
ANGLE = {"T": 1.0, "N": 20.0, "A": 60.0}  # trunk angle to the line of sight, deg
ARMS_OFFSET = {"T": -0.15, "N": 0.0, "A": 0.15}  # forearms nearer (-) or farther, m
LEAN = {"upright": 0.0, "back": -15.0}  # lean toward the robot, deg
FPS = 15


def level_message(
    t: float, t0: float, pose_id: int, level: str, finer: int, pose: tuple[str, str, str, str]
) -> AccessibilityLevel:
    """The nisa service's message for one scripted static pose at clock time ``t``."""
    lower, upper, lean, arms = pose
    comps = PoseComponents(
        lower_trunk=lower,
        upper_trunk=upper,
        lean=lean,
        arms=arms,
        lower_trunk_angle_deg=ANGLE[lower],
        upper_trunk_angle_deg=ANGLE[upper],
        lean_toward_deg=LEAN[lean],
        lean_side_deg=0.0,
        arms_offset_m=ARMS_OFFSET[arms],
    )
    return AccessibilityLevel(
        level=level,
        finer=finer,
        components=comps,
        method="multimodal",
        pose_id=pose_id,
        start_frame=int((t - t0) * FPS),
        stream_time_s=t - t0,
        capture_time_s=t,
    )


_TOPIC = {"operator": OperatorAction, "speech": SpeechInput, "level": AccessibilityLevel}


def step_message(step: dict):
    """The message of a script step (``{"t", "topic", "message"}``)."""
    return _TOPIC[step["topic"]].model_validate(step["message"])


def apply_step(controller: BehaviourController, step: dict) -> list:
    """Hand one script step to the controller as the service would; returns its actions."""
    msg = step_message(step)
    return {
        "operator": controller.on_operator,
        "speech": controller.on_speech,
        "level": controller.on_level,
    }[step["topic"]](msg)


def run_session(
    log_dir: Path,
    participant: Participant,
    *,
    session: int,
    behaviour_type: str,
    scenario_order: Sequence[str],
    t0: float,
    seed: int,
    name: str = "Alex",
    max_steps: int = 600,
) -> dict:
    """One session of ``participant`` through a fresh controller; its script and poses."""
    clock = FakeClock(t0)
    ctl = BehaviourController(log_dir, clock=clock, config=EngineConfig(seed=seed))
    rng, model = participant.rng, participant.model
    pid = participant.participant_id
    steps: list[dict] = []
    poses: dict[int, dict] = {}  # pose_id -> level, finer, scenario, stage (a refit replaces)

    def send(topic: str, msg) -> None:
        step = {"t": clock.now(), "topic": topic, "message": msg.model_dump(mode="json")}
        steps.append(step)
        apply_step(ctl, step)

    try:
        send(
            "operator",
            OperatorAction(
                action_id=f"{pid}-{session}-start",
                action="session_start",
                participant_id=pid,
                participant_name=name,
                behaviour_type=behaviour_type,
                scenario_order=list(scenario_order),
                sent_time_s=clock.now(),
            ),
        )
        current: int | None = None
        for n in range(max_steps):
            s = ctl.engine.s
            if s is None or s.status != "running":
                break
            sc = s.scenario
            u = rng.random()
            if current is None or u < model.p_new_pose:
                current = len(poses)
                level, finer, pose = participant.pose(behaviour_type)
            elif u < model.p_new_pose + model.p_refit:
                level, finer = participant.refit(poses[current]["level"], poses[current]["finer"])
                pose = poses[current]["pose"][:3] + (_arms_of(finer),)
            else:
                level = None
            if level is not None:
                clock.advance(float(rng.uniform(0.5, 2.0)))
                poses[current] = {
                    "level": level,
                    "finer": finer,
                    "pose": pose,
                    "scenario": sc.name,
                    "stage": sc.stage,
                }
                send("level", level_message(clock.now(), t0, current, level, finer, pose))
            transcript, category = participant.answer(sc)
            clock.advance(float(rng.uniform(3.0, 8.0)))
            send(
                "speech",
                SpeechInput(
                    input_id=f"{pid}-{session}-s{n}",
                    transcript=transcript,
                    category=category,
                    sent_time_s=clock.now(),
                ),
            )
        else:
            raise RuntimeError(f"session {session} of {pid} did not finish in {max_steps} steps")
        end = ctl.engine.snapshot()["status"]
    finally:
        ctl.close()
    return {
        "participant_id": pid,
        "session": session,
        "behaviour_type": behaviour_type,
        "scenario_order": list(scenario_order),
        "seed": seed,
        "end": end,
        "steps": steps,
        "poses": poses,
    }


def _arms_of(finer: int) -> str:
    return ("A", "N", "T")[(finer - 1) % 3]


def run_study(
    out: Path,
    participants: int,
    seed: int,
    *,
    model: ParticipantModel | None = None,
    inst: Instruments | None = None,
) -> dict:
    """Write a whole study into ``out``; returns counts and the run time."""
    if participants < 1:
        raise ValueError(f"participants must be >= 1, got {participants}")
    inst = inst or load_instruments()
    t_start = time.perf_counter()
    logs, scripts = out / "logs", out / "scripts"
    scripts.mkdir(parents=True, exist_ok=True)
    q_rows, sr_rows, n_poses, n_steps = [], [], 0, 0
    for i in range(participants):
        pid = f"P{i + 1:02d}"
        person = Participant(pid, np.random.default_rng([seed, i]), model)
        for plan in assign(i, seed=seed).sessions:
            t0 = STUDY_START + i * 3 * WEEK_S + (plan.session - 1) * WEEK_S
            res = run_session(
                logs,
                person,
                session=plan.session,
                behaviour_type=plan.behaviour_type,
                scenario_order=plan.scenario_order,
                t0=t0,
                seed=seed,
            )
            poses = res.pop("poses")
            (scripts / f"{pid}-{plan.session}.json").write_text(json.dumps(res, indent=1) + "\n")
            n_poses += len(poses)
            n_steps += len(res["steps"])
            by_stage = defaultdict(list)
            for p in poses.values():
                by_stage[(p["scenario"], p["stage"])].append(p["level"])
            for (sc, st), lvs in sorted(by_stage.items()):
                sr_rows.append(
                    {
                        "participant_id": pid,
                        "behaviour_type": plan.behaviour_type,
                        "scenario": sc,
                        "stage": st,
                        "openness": person.self_report(lvs, inst),
                    }
                )
            for sc in plan.scenario_order:
                for item_id, rating in person.sbq(plan.behaviour_type, inst).items():
                    construct = next(it.construct for it in inst.items if it.id == item_id)
                    q_rows.append(
                        {
                            "participant_id": pid,
                            "behaviour_type": plan.behaviour_type,
                            "scenario": sc,
                            "construct": construct,
                            "item": item_id,
                            "rating": rating,
                        }
                    )
    write_rows(out / "questionnaire.csv", QUESTIONNAIRE_COLUMNS, q_rows)
    write_rows(out / "self_report.csv", SELF_REPORT_COLUMNS, sr_rows)
    return {
        "participants": participants,
        "sessions": 2 * participants,
        "poses": n_poses,
        "inputs": n_steps,
        "seconds": time.perf_counter() - t_start,
    }


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"accessibot study-demo: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = _Parser(
        prog="accessibot study-demo",
        description="a whole Section V study with scripted participants, then analyse",
    )
    p.add_argument("out", type=Path)
    p.add_argument("--participants", type=int, default=8)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    if args.participants < 1:
        p.error(f"--participants must be >= 1, got {args.participants}")
    if args.out.exists() and any(args.out.iterdir()):
        p.error(f"{args.out} is not empty (the logs would mix two studies)")
    logging.basicConfig(level=logging.WARNING)
    from .analyse import analyse
    from .report import markdown, write_outputs

    summary = run_study(args.out, args.participants, args.seed)
    print(
        f"study-demo: {summary['participants']} participants, {summary['sessions']} sessions, "
        f"{summary['inputs']} inputs, {summary['poses']} poses in {summary['seconds']:.1f} s "
        f"-> {args.out}"
    )
    result = analyse(args.out)
    write_outputs(result, args.out / "analysis")
    (args.out / "analysis" / "analysis.json").write_text(json.dumps(result, indent=2) + "\n")
    print(markdown(result))
    return 0
