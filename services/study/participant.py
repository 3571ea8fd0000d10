"""A scripted study participant with a known effect of the robot's behaviour type.

The participant is a latent openness: a trait per participant plus ``level_effect`` when the
robot is accessibility-aware. Each static pose draws an ordinal latent
``trait + effect + N(0, 1)`` and cuts it into a NISA level (thresholds in :data:`CUTS`, which
make level III rare, as in the paper's Table VIII); the finer point comes from a uniform arm
orientation. The answers to the robot are mostly right, sometimes wrong or absent. After each
stage the participant reports openness from the stage's most frequent level (with
``report_noise`` probability one point off); after each scenario they fill in the SBQ with
``trait`` + the construct's effect (``construct_effects``) + a per-construct factor + item noise.
A construct without a shared factor (``unreliable``) gets a low Cronbach's alpha, as the paper's
dutifulness did.

Pure: every random draw comes from the numpy Generator the caller passes in.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from schemas.vocab import LEVELS
from services.behaviour.scenarios import registry

from .questionnaires import Instruments
from .stats import most_frequent_level

#: Latent cut points: below CUTS[0] level I, below CUTS[1] II, below CUTS[2] III, else IV.
CUTS = (-1.6, 0.75, 0.95)
#: Lower trunk, upper trunk and lean that give each level in Table III (arms give the finer).
LEVEL_POSE = {
    "IV": ("T", "T", "upright"),
    "III": ("N", "T", "back"),
    "II": ("N", "N", "upright"),
    "I": ("A", "A", "upright"),
}
FINER = {
    ("IV", "T"): 12,
    ("IV", "N"): 11,
    ("IV", "A"): 10,
    ("III", "T"): 9,
    ("III", "N"): 8,
    ("III", "A"): 7,
    ("II", "T"): 6,
    ("II", "N"): 5,
    ("II", "A"): 4,
    ("I", "T"): 3,
    ("I", "N"): 2,
    ("I", "A"): 1,
}
#: What the participant adds to each SBQ construct when the robot is aware (Likert points).
CONSTRUCT_EFFECTS = {
    "altruism": 0.6,
    "assertiveness": -0.3,
    "competence": 0.0,
    "dutifulness": 0.3,
    "empathy": 0.6,
    "helpfulness": 0.8,
    "modesty": 0.2,
    "responsibility": 0.2,
    "sociability": 0.3,
    "sympathy": 0.2,
    "trust": 0.3,
}


@dataclass
class ParticipantModel:
    """Parameters of the scripted participants (effects in latent units / Likert points)."""

    level_effect: float = 1.0
    trait_sd: float = 0.5
    p_new_pose: float = 0.5
    p_refit: float = 0.25
    p_wrong: float = 0.12
    p_silent: float = 0.08
    report_noise: float = 0.15
    construct_effects: Mapping[str, float] = field(default_factory=lambda: dict(CONSTRUCT_EFFECTS))
    unreliable: tuple[str, ...] = ("dutifulness",)
    construct_sd: float = 0.6
    item_sd: float = 0.45
    base_rating: float = 3.6


class Participant:
    """One scripted participant; ``rng`` is theirs alone (np.random.default_rng([seed, i]))."""

    def __init__(
        self, participant_id: str, rng: np.random.Generator, model: ParticipantModel | None = None
    ) -> None:
        self.participant_id = participant_id
        self.rng = rng
        self.model = model or ParticipantModel()
        self.trait = float(rng.normal(0.0, self.model.trait_sd))

    # --- body language --------------------------------------------------------------------

    def pose(self, behaviour_type: str) -> tuple[str, int, tuple[str, str, str, str]]:
        """A new static pose: (level, finer, (lower, upper, lean, arms))."""
        m = self.model
        latent = (
            self.trait + (m.level_effect if behaviour_type == "aware" else 0.0) + self.rng.normal()
        )
        level = LEVELS[int(np.searchsorted(CUTS, latent))]
        arms = ("A", "N", "T")[int(self.rng.integers(3))]
        return level, FINER[(level, arms)], (*LEVEL_POSE[level], arms)

    def refit(self, level: str, finer: int) -> tuple[str, int]:
        """A refit of the same pose: the arms read again (the level stays)."""
        arms = ("A", "N", "T")[int(self.rng.integers(3))]
        return level, FINER[(level, arms)]

    # --- speech ---------------------------------------------------------------------------

    def answer(self, scenario) -> tuple[str, str | None]:
        """(transcript, category or None) for the scenario's current question."""
        u = self.rng.random()
        if u < self.model.p_silent:
            return "", "no_response"
        if u < self.model.p_silent + self.model.p_wrong and scenario.stage != "greeting":
            return "I am not sure", "negative"
        return right_answer(scenario), None

    # --- questionnaires -------------------------------------------------------------------

    def self_report(self, levels: list[str], inst: Instruments) -> int:
        """Openness point (1..3) for a stage in which the robot saw ``levels``."""
        point_of = {lv: pt for pt, lvs in inst.openness_levels.items() for lv in lvs}
        mode = most_frequent_level(levels)
        point = point_of[mode] if mode else (3 if self.trait > 0.3 else 2)
        if self.rng.random() < self.model.report_noise:
            point += int(self.rng.choice((-1, 1)))
        return int(np.clip(point, min(inst.openness), max(inst.openness)))

    def sbq(self, behaviour_type: str, inst: Instruments) -> dict[str, int]:
        """item id -> Likert rating after one scenario."""
        m = self.model
        lo, hi = min(inst.likert), max(inst.likert)
        out = {}
        for c in inst.constructs:
            shared = 0.0 if c in m.unreliable else self.rng.normal(0.0, m.construct_sd)
            centre = (
                m.base_rating
                + self.trait
                + shared
                + (m.construct_effects.get(c, 0.0) if behaviour_type == "aware" else 0.0)
            )
            for item in inst.items_of(c):
                sd = m.construct_sd if c in m.unreliable else m.item_sd
                out[item.id] = int(np.clip(round(centre + self.rng.normal(0.0, sd)), lo, hi))
        return out


def right_answer(scenario) -> str:
    """A good answer to the scenario's current question (its registry entry's ``answer``)."""
    spec = registry.get(scenario.name)
    return spec.answer(scenario) if spec.answer is not None else "yes"
