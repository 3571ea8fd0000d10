"""`accessibot analyse STUDY_DIR`: the paper's Section V results from a study folder.

- Table VIII: poses per level and behaviour type (per participant and in total) and the
  two-tailed Wilcoxon signed-rank test of each participant's mean level (I=1 .. IV=4), aware
  minus non-aware;
- ``stage_levels``: the most frequent level of every stage of every session;
- ``self_report``: those levels mapped to the self-report's openness points (I -> 1, II and
  III -> 2, IV -> 3) against what the participant reported: percent matched, per point, and
  the Wilcoxon test of system minus self-report over the stages that have both;
- Table IX: per SBQ construct, the mean and SD over participants of their construct scores (mean
  of the construct's items over both scenarios of a session) per behaviour type, the Wilcoxon
  test per construct, Cronbach's alpha per behaviour type; a construct whose alpha is below
  ``alpha_min`` (0.5) is reported and left out of the overall score, as the paper left out one;
- ``coder_agreement``: the system's levels against each coder's (Table V) and between coders.

Statistics from services.study.stats (scipy.stats); anything not computable is null with a
``reason``.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from collections import Counter, defaultdict
from pathlib import Path
from typing import Sequence

import numpy as np

from schemas.vocab import BEHAVIOUR_TYPES, LEVELS
from services.nisa.scoring import cohen_kappa

from .questionnaires import Instruments, QuestionnaireError, load_instruments, read_study_answers
from .stats import (
    LEVEL_RANK,
    cronbach_alpha,
    mean_sd,
    most_frequent_level,
    unavailable,
    wilcoxon_paired,
)
from .study_data import Session, StudyError, read_coder_file, read_sessions

log = logging.getLogger(__name__)
NON_AWARE, AWARE = BEHAVIOUR_TYPES  # ("non_aware", "aware")


def _level_counts(levels: Sequence[str]) -> dict:
    c = Counter(levels)
    return {lv: int(c.get(lv, 0)) for lv in reversed(LEVELS)} | {"total": len(levels)}


def table_viii(sessions: Sequence[Session]) -> dict:
    by = defaultdict(list)  # (participant, behaviour type) -> levels of its poses
    for s in sessions:
        by[(s.participant_id, s.behaviour_type)].extend(p["level"] for p in s.poses)
    totals = {
        bt: _level_counts([lv for (_, b), lvs in by.items() if b == bt for lv in lvs])
        for bt in BEHAVIOUR_TYPES
    }
    percent = {
        bt: {lv: (100.0 * t[lv] / t["total"] if t["total"] else None) for lv in reversed(LEVELS)}
        for bt, t in totals.items()
    }
    people = sorted({p for p, _ in by})
    rows, pairs, unpaired = [], [], []
    for pid in people:
        means = {}
        for bt in BEHAVIOUR_TYPES:
            lvs = by.get((pid, bt), [])
            means[bt] = float(np.mean([LEVEL_RANK[lv] for lv in lvs])) if lvs else None
            rows.append(
                {
                    "participant_id": pid,
                    "behaviour_type": bt,
                    **_level_counts(lvs),
                    "mean_level": means[bt],
                    "most_frequent": most_frequent_level(lvs),
                }
            )
        if None in means.values():
            unpaired.append(pid)
        else:
            pairs.append((means[NON_AWARE], means[AWARE]))
    test = wilcoxon_paired([a for a, _ in pairs], [b for _, b in pairs], labels=(NON_AWARE, AWARE))
    test["measure"] = "each participant's mean level over their poses (I=1, II=2, III=3, IV=4)"
    test["participants_without_both"] = unpaired
    return {"totals": totals, "percent": percent, "per_participant": rows, "wilcoxon": test}


def stage_levels(sessions: Sequence[Session]) -> list[dict]:
    out = []
    for s in sessions:
        by_stage = defaultdict(list)
        for p in s.poses:
            by_stage[(p.get("scenario"), p.get("stage"))].append(p["level"])
        for sc, st in s.stages + [k for k in by_stage if k not in s.stages]:
            lvs = by_stage.get((sc, st), [])
            out.append(
                {
                    "participant_id": s.participant_id,
                    "behaviour_type": s.behaviour_type,
                    "scenario": sc,
                    "stage": st,
                    "n_poses": len(lvs),
                    "most_frequent": most_frequent_level(lvs),
                }
            )
    return out


def self_report(stages: Sequence[dict], answers: Sequence[dict], inst: Instruments) -> dict:
    point_of = {lv: pt for pt, lvs in inst.openness_levels.items() for lv in lvs}
    system = {
        (r["participant_id"], r["behaviour_type"], r["scenario"], r["stage"]): r["most_frequent"]
        for r in stages
        if r["most_frequent"]
    }
    pairs = []
    for a in answers:
        key = (a["participant_id"], a["behaviour_type"], a["scenario"], a["stage"])
        if key in system:
            pairs.append((a["openness"], point_of[system[key]]))
    if not answers:
        return {
            "n_pairs": 0,
            "percent_matched": None,
            "per_point": {},
            "wilcoxon": {
                "z": None,
                "p": None,
                "r": None,
                "reason": "no self_report*.csv answers in the study folder",
            },
            "reason": "no self_report*.csv answers in the study folder",
        }
    per_point = {}
    for pt in sorted(inst.openness):
        sel = [(s, y) for s, y in pairs if s == pt]
        per_point[str(pt)] = {
            "n": len(sel),
            "percent_matched": 100.0 * sum(s == y for s, y in sel) / len(sel) if sel else None,
        }
    test = wilcoxon_paired(
        [s for s, _ in pairs], [y for _, y in pairs], labels=("self_report", "system")
    )
    test["measure"] = (
        "openness point per stage: the system's most frequent level mapped "
        "I->1, II/III->2, IV->3, against the participant's own"
    )
    return {
        "n_pairs": len(pairs),
        "n_answers": len(answers),
        "percent_matched": 100.0 * sum(s == y for s, y in pairs) / len(pairs) if pairs else None,
        "per_point": per_point,
        "wilcoxon": test,
        "reason": None if pairs else "no stage has both a detected level and a self-report",
    }


def table_ix(answers: Sequence[dict], inst: Instruments, *, alpha_min: float = 0.5) -> dict:
    if not answers:
        reason = "no questionnaire*.csv answers in the study folder"
        return {"constructs": {}, "overall": unavailable(reason), "reason": reason}
    ratings = defaultdict(dict)  # (participant, btype, scenario) -> item -> rating
    for a in answers:
        ratings[(a["participant_id"], a["behaviour_type"], a["scenario"])][a["item"]] = a["rating"]
    people = sorted({k[0] for k in ratings})
    constructs, scores = {}, {}
    for c in inst.constructs:
        items = [i.id for i in inst.items_of(c)]
        entry = {"n_items": len(items), "mean": {}, "sd": {}, "n": {}, "cronbach_alpha": {}}
        scores[c] = {}
        for bt in BEHAVIOUR_TYPES:
            forms = [v for (p, b, _), v in sorted(ratings.items()) if b == bt]
            m = np.array([[f.get(i, np.nan) for i in items] for f in forms], dtype=float)
            entry["cronbach_alpha"][bt] = cronbach_alpha(m.reshape(len(forms), len(items)))
            per = {}
            for pid in people:
                vals = [
                    r
                    for (p, b, _), f in ratings.items()
                    if p == pid and b == bt
                    for i, r in f.items()
                    if i in items
                ]
                if vals:
                    per[pid] = float(np.mean(vals))
            scores[c][bt] = per
            ms = mean_sd(list(per.values()))
            entry["mean"][bt], entry["sd"][bt], entry["n"][bt] = ms["mean"], ms["sd"], ms["n"]
        low = [
            bt
            for bt in BEHAVIOUR_TYPES
            if entry["cronbach_alpha"][bt]["alpha"] is not None
            and entry["cronbach_alpha"][bt]["alpha"] < alpha_min
        ]
        entry["excluded"] = bool(low)
        entry["exclusion_reason"] = f"Cronbach's alpha below {alpha_min} for {low}" if low else None
        both = [p for p in people if p in scores[c][NON_AWARE] and p in scores[c][AWARE]]
        entry["wilcoxon"] = wilcoxon_paired(
            [scores[c][NON_AWARE][p] for p in both],
            [scores[c][AWARE][p] for p in both],
            labels=(NON_AWARE, AWARE),
        )
        constructs[c] = entry
    kept = [c for c in inst.constructs if not constructs[c]["excluded"]]
    overall = {"constructs": kept, "mean": {}, "sd": {}}
    per_overall = {}
    for bt in BEHAVIOUR_TYPES:
        per_overall[bt] = {
            p: float(np.mean([scores[c][bt][p] for c in kept]))
            for p in people
            if kept and all(p in scores[c][bt] for c in kept)
        }
        ms = mean_sd(list(per_overall[bt].values()))
        overall["mean"][bt], overall["sd"][bt] = ms["mean"], ms["sd"]
    both = [p for p in people if p in per_overall[NON_AWARE] and p in per_overall[AWARE]]
    overall["wilcoxon"] = wilcoxon_paired(
        [per_overall[NON_AWARE][p] for p in both],
        [per_overall[AWARE][p] for p in both],
        labels=(NON_AWARE, AWARE),
    )
    return {
        "constructs": constructs,
        "overall": overall,
        "alpha_min": alpha_min,
        "scores": {c: scores[c] for c in inst.constructs},
        "reason": None,
    }


def _agreement(a: Sequence[dict], b: Sequence[dict]) -> dict:
    n = len(a)
    return {
        "n_poses": n,
        "level_agreement": sum(x["level"] == y["level"] for x, y in zip(a, b, strict=False)) / n,
        "finer_agreement": sum(x["finer"] == y["finer"] for x, y in zip(a, b, strict=False)) / n,
        "kappa_level": _nan_none(cohen_kappa([x["level"] for x in a], [y["level"] for y in b])),
        "kappa_finer": _nan_none(cohen_kappa([x["finer"] for x in a], [y["finer"] for y in b])),
    }


def _nan_none(x: float) -> float | None:
    return None if x is None or np.isnan(x) else float(x)


def coder_agreement(sessions: Sequence[Session], study_dir: Path) -> dict:
    """System vs each coder, and the first two coders against each other, over the coder files
    of ``study_dir/coders/*.csv`` and ``study_dir/sessions/*/coders/*.csv``."""
    files = sorted(study_dir.glob("coders/*.csv")) + sorted(
        study_dir.glob("sessions/*/coders/*.csv")
    )
    if not files:
        return {
            "system_vs_coder": None,
            "inter_coder": None,
            "reason": "no coder files in coders/ or sessions/*/coders/ "
            "(accessibot code writes them)",
        }
    system = {
        (s.participant_id, s.behaviour_type, int(p["pose_id"])): p
        for s in sessions
        for p in s.poses
    }
    coders: dict[str, dict] = defaultdict(dict)
    for f in files:
        for r in read_coder_file(f):
            coders[r["coder"]][(r["participant_id"], r["behaviour_type"], r["pose_id"])] = r
    vs = {}
    for name, rows in sorted(coders.items()):
        keys = [k for k in rows if k in system]
        vs[name] = (
            _agreement([system[k] for k in keys], [rows[k] for k in keys])
            | {
                "not_in_logs": len(rows) - len(keys),
                "not_coded": len(system) - len(keys),
                "reason": None,
            }
            if keys
            else {"n_poses": 0, "reason": "no coded pose is in the logs"}
        )
    names = sorted(coders)
    inter = None
    reason = "one coder only: inter-coder agreement needs two"
    if len(names) >= 2:
        a, b = coders[names[0]], coders[names[1]]
        keys = sorted(set(a) & set(b))
        inter = (
            _agreement([a[k] for k in keys], [b[k] for k in keys]) | {"coders": names[:2]}
            if keys
            else None
        )
        reason = None if keys else "the two coders share no pose"
    return {"system_vs_coder": vs, "inter_coder": inter, "reason": reason}


def analyse(
    study_dir: Path | str,
    *,
    inst: Instruments | None = None,
    method: str = "multimodal",
    alpha_min: float = 0.5,
) -> dict:
    """Every result of the study folder as one JSON-ready dict."""
    d = Path(study_dir)
    if not d.is_dir():
        raise StudyError(f"{d}: no such study folder")
    inst = inst or load_instruments()
    sessions = read_sessions(d / "logs", method=method)
    if not sessions:
        raise StudyError(f"{d / 'logs'}: no session in the logs")
    questionnaire, reports = read_study_answers(d, inst)
    stages = stage_levels(sessions)
    return {
        "study_dir": str(d),
        "method": method,
        "participants": sorted({s.participant_id for s in sessions}),
        "sessions": len(sessions),
        "table_viii": table_viii(sessions),
        "stage_levels": stages,
        "self_report": self_report(stages, reports, inst),
        "table_ix": table_ix(questionnaire, inst, alpha_min=alpha_min),
        "coder_agreement": coder_agreement(sessions, d),
    }


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, exit code 2
        self.exit(2, f"accessibot analyse: {message}\n")


def main(argv: Sequence[str] | None = None) -> int:
    p = _Parser(
        prog="accessibot analyse",
        description="Tables VIII and IX, self-report and coder agreement of a study",
    )
    p.add_argument("study_dir", type=Path)
    p.add_argument("--json", type=Path, help="write every result here")
    p.add_argument("--out", type=Path, help="folder for Markdown and CSV tables and box plots")
    p.add_argument("--latex", action="store_true", help="also LaTeX tables (with --out)")
    p.add_argument("--method", default="multimodal", help="whose poses count (default multimodal)")
    p.add_argument(
        "--alpha-min",
        type=float,
        default=0.5,
        help="constructs with a lower Cronbach's alpha are left out (default 0.5)",
    )
    args = p.parse_args(argv)
    from .report import markdown, write_outputs

    try:
        result = analyse(args.study_dir, method=args.method, alpha_min=args.alpha_min)
    except (StudyError, QuestionnaireError) as exc:
        print(f"accessibot analyse: {exc}", file=sys.stderr)
        return 2
    print(markdown(result))
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    if args.out:
        write_outputs(result, args.out, latex=args.latex)
    return 0
