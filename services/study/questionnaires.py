"""Questionnaires of the study as data files and tidy CSV (paper V.C.3 and V.D.1).

Two instruments, their texts in editable JSON files under ``services/study/data/``:

- ``sbq.json``: the social behaviour questionnaire, answered after each scenario: 11 constructs,
  each a few 5-point Likert items (1 strongly disagree .. 5 strongly agree);
- ``self_report.json``: after the interaction the participant watches each stage's recording and
  rates their openness (1 not open, 2 somewhat open, 3 open), mapped to NISA levels
  1 -> I, 2 -> II and III, 3 -> IV.

Tidy CSV, one answer per row (a study folder holds any number of such files, filled by a page,
by :func:`write_rows` or by hand):

- ``questionnaire*.csv``: participant_id, behaviour_type, scenario, construct, item, rating
- ``self_report*.csv``:   participant_id, behaviour_type, scenario, stage, openness

Readers validate every row against the item file and name the file and line of the first bad
one (:class:`QuestionnaireError`, a one-line message).
"""

from __future__ import annotations

import csv
import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from schemas.vocab import BEHAVIOUR_TYPES
from services.behaviour.scenarios import registry

log = logging.getLogger(__name__)
DATA = Path(__file__).with_name("data")
SBQ_FILE = DATA / "sbq.json"
SELF_REPORT_FILE = DATA / "self_report.json"
QUESTIONNAIRE_COLUMNS = (
    "participant_id",
    "behaviour_type",
    "scenario",
    "construct",
    "item",
    "rating",
)
SELF_REPORT_COLUMNS = ("participant_id", "behaviour_type", "scenario", "stage", "openness")


class QuestionnaireError(ValueError):
    """A questionnaire file or row that cannot be used (one line naming it)."""


@dataclass(frozen=True)
class Item:
    id: str
    construct: str
    text: str


@dataclass(frozen=True)
class Instruments:
    """The SBQ items (in file order) and the self-report's scale and level mapping."""

    items: tuple[Item, ...]
    likert: dict[int, str]
    openness: dict[int, str]
    openness_levels: dict[int, tuple[str, ...]]
    self_report_question: str

    @property
    def constructs(self) -> tuple[str, ...]:
        return tuple(dict.fromkeys(i.construct for i in self.items))

    def items_of(self, construct: str) -> tuple[Item, ...]:
        return tuple(i for i in self.items if i.construct == construct)


def _load_json(path: Path) -> dict:
    try:
        doc = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise QuestionnaireError(f"{path}: cannot read ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise QuestionnaireError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(doc, dict):
        raise QuestionnaireError(f"{path}: expected a JSON object")
    return doc


def _scale(doc: dict, path: Path, key: str) -> dict[int, str]:
    try:
        scale = {int(k): str(v) for k, v in doc[key].items()}
    except (KeyError, AttributeError, ValueError):
        raise QuestionnaireError(f"{path}: {key!r} must map integer points to labels") from None
    if sorted(scale) != list(range(1, len(scale) + 1)) or len(scale) < 2:
        raise QuestionnaireError(f"{path}: {key!r} points must be 1..N, got {sorted(scale)}")
    return scale


def load_instruments(
    sbq: Path | str = SBQ_FILE, self_report: Path | str = SELF_REPORT_FILE
) -> Instruments:
    """Both instruments from their JSON files; QuestionnaireError names a bad entry."""
    sbq, self_report = Path(sbq), Path(self_report)
    doc = _load_json(sbq)
    likert = _scale(doc, sbq, "scale")
    items: list[Item] = []
    constructs = doc.get("constructs")
    if not isinstance(constructs, dict) or not constructs:
        raise QuestionnaireError(f"{sbq}: 'constructs' must map construct names to item lists")
    for name, entries in constructs.items():
        if not isinstance(entries, list) or not entries:
            raise QuestionnaireError(f"{sbq}: construct {name!r} has no items")
        for e in entries:
            if not isinstance(e, dict) or not e.get("id") or not e.get("text"):
                raise QuestionnaireError(
                    f"{sbq}: construct {name!r}: every item needs an id and a text"
                )
            items.append(Item(str(e["id"]), str(name), str(e["text"])))
    dup = {i.id for i in items if sum(j.id == i.id for j in items) > 1}
    if dup:
        raise QuestionnaireError(f"{sbq}: item ids used twice: {sorted(dup)}")
    sr = _load_json(self_report)
    openness = _scale(sr, self_report, "scale")
    try:
        levels = {int(k): tuple(v) for k, v in sr["levels"].items()}
    except (KeyError, AttributeError, ValueError, TypeError):
        raise QuestionnaireError(
            f"{self_report}: 'levels' must map points to NISA levels"
        ) from None
    if set(levels) != set(openness):
        raise QuestionnaireError(f"{self_report}: 'levels' must cover points {sorted(openness)}")
    return Instruments(tuple(items), likert, openness, levels, str(sr.get("question", "")))


# --- tidy CSV -----------------------------------------------------------------------------


def write_rows(path: Path | str, columns: Sequence[str], rows: Iterable[dict]) -> Path:
    """Write ``rows`` (dicts with ``columns``) as CSV with a header; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow(r)
    return path


def _read_csv(path: Path, columns: Sequence[str]) -> list[tuple[int, dict]]:
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            reader = csv.DictReader(f)
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                raise QuestionnaireError(
                    f"{path}: missing column(s) {missing} (expected {list(columns)})"
                )
            return [
                (n + 2, {k: (v or "").strip() for k, v in row.items() if k})
                for n, row in enumerate(reader)
            ]
    except OSError as exc:
        raise QuestionnaireError(f"{path}: cannot read ({exc.strerror})") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise QuestionnaireError(f"{path}: not a CSV file ({exc})") from None


def _check_common(path: Path, line: int, row: dict) -> None:
    from services.behaviour.engine import PARTICIPANT_ID

    if not PARTICIPANT_ID.match(row["participant_id"]):
        raise QuestionnaireError(
            f"{path}:{line}: participant_id {row['participant_id']!r} is not a pseudonym"
        )
    if row["behaviour_type"] not in BEHAVIOUR_TYPES:
        raise QuestionnaireError(
            f"{path}:{line}: behaviour_type {row['behaviour_type']!r} not "
            f"in {list(BEHAVIOUR_TYPES)}"
        )
    if row["scenario"] not in registry.names():
        raise QuestionnaireError(
            f"{path}:{line}: scenario {row['scenario']!r} not in {list(registry.names())}"
        )


def _int_in(path: Path, line: int, name: str, value: str, points: Iterable[int]) -> int:
    pts = sorted(points)
    try:
        v = int(value)
    except ValueError:
        v = None
    if v not in pts:
        raise QuestionnaireError(f"{path}:{line}: {name} {value!r} is not one of {pts}")
    return v


def read_questionnaire(path: Path | str, instruments: Instruments) -> list[dict]:
    """Validated SBQ rows of ``path`` (rating as int; empty rating = unanswered, skipped).

    A second answer to the same (participant, behaviour type, scenario, item) is an error.
    """
    path = Path(path)
    by_id = {i.id: i for i in instruments.items}
    out, seen = [], set()
    for line, row in _read_csv(path, QUESTIONNAIRE_COLUMNS):
        _check_common(path, line, row)
        item = by_id.get(row["item"])
        if item is None:
            raise QuestionnaireError(f"{path}:{line}: unknown item {row['item']!r}")
        if row["construct"] and row["construct"] != item.construct:
            raise QuestionnaireError(
                f"{path}:{line}: item {item.id!r} belongs to "
                f"{item.construct!r}, not {row['construct']!r}"
            )
        if row["rating"] == "":
            continue
        key = (row["participant_id"], row["behaviour_type"], row["scenario"], item.id)
        if key in seen:
            raise QuestionnaireError(
                f"{path}:{line}: second answer to {item.id!r} for {key[0]} {key[1]} {key[2]}"
            )
        seen.add(key)
        out.append(
            {
                **row,
                "construct": item.construct,
                "rating": _int_in(path, line, "rating", row["rating"], instruments.likert),
            }
        )
    return out


def read_self_report(path: Path | str, instruments: Instruments) -> list[dict]:
    """Validated self-report rows of ``path`` (openness as int; empty = unanswered)."""
    path = Path(path)
    out, seen = [], set()
    for line, row in _read_csv(path, SELF_REPORT_COLUMNS):
        _check_common(path, line, row)
        if not row["stage"]:
            raise QuestionnaireError(f"{path}:{line}: stage is empty")
        if row["openness"] == "":
            continue
        key = (row["participant_id"], row["behaviour_type"], row["scenario"], row["stage"])
        if key in seen:
            raise QuestionnaireError(f"{path}:{line}: second self-report for {' '.join(key)}")
        seen.add(key)
        out.append(
            {
                **row,
                "openness": _int_in(path, line, "openness", row["openness"], instruments.openness),
            }
        )
    return out


def template_rows(
    instruments: Instruments,
    participant_id: str,
    behaviour_type: str,
    scenarios: Sequence[str] | None = None,
) -> list[dict]:
    """Blank SBQ rows (rating empty) of one session, for filling by hand (default scenarios:
    the study's, from the scenario registry)."""
    scenarios = registry.study_scenarios() if scenarios is None else scenarios
    return [
        {
            "participant_id": participant_id,
            "behaviour_type": behaviour_type,
            "scenario": sc,
            "construct": i.construct,
            "item": i.id,
            "rating": "",
        }
        for sc in scenarios
        for i in instruments.items
    ]


def read_study_answers(
    study_dir: Path | str, instruments: Instruments
) -> tuple[list[dict], list[dict]]:
    """All ``questionnaire*.csv`` and ``self_report*.csv`` rows of a study folder; an answer
    given in two files (a session imported and also entered on the page) is an error."""
    d = Path(study_dir)
    q = _once(d, "questionnaire*.csv", lambda p: read_questionnaire(p, instruments), "item")
    s = _once(d, "self_report*.csv", lambda p: read_self_report(p, instruments), "stage")
    return q, s


def _once(d: Path, pattern: str, read, last: str) -> list[dict]:
    rows, first_file = [], {}
    for path in sorted(d.glob(pattern)):
        for r in read(path):
            key = (r["participant_id"], r["behaviour_type"], r["scenario"], r[last])
            other = first_file.setdefault(key, path)
            if other != path:
                raise QuestionnaireError(
                    f"{path}: {' '.join(key)} is also answered in "
                    f"{other.name} (keep one of the two files)"
                )
            rows.append(r)
    return rows


# --- command line -------------------------------------------------------------------------
