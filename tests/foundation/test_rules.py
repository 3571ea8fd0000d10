"""schemas/rules.py: the one home of the Table I and Table III rules.

Checks the classifiers at their thresholds, the finer scale, the probabilities of normally
distributed measures, that every shape of the component and measure names reads the one list,
that the bottom layer imports nothing above it, and that docs/nisa.md's tables and quoted
thresholds say what the code does.
"""

from __future__ import annotations

import ast
import dataclasses
import itertools
import math
import random
import re
from pathlib import Path

import pytest

import schemas
from schemas import rules
from schemas.vocab import LEANS, LEVELS, ORIENTATIONS

ROOT = Path(__file__).resolve().parents[2]
NISA_DOC = ROOT / "docs" / "nisa.md"


# --- classification -------------------------------------------------------------------------


@pytest.mark.parametrize(
    "angle,want",
    [(0.0, "T"), (2.999, "T"), (3.0, "N"), (-3.0, "N"), (15.0, "N"), (15.001, "A"), (-90, "A")],
)
def test_trunk_class_at_its_thresholds(angle, want):
    assert rules.classify_trunk(angle) == want


@pytest.mark.parametrize(
    "toward,side,want",
    [
        (10.0, 0.0, "upright"),
        (-10.0, 10.0, "upright"),
        (10.5, 0.0, "forward"),
        (-10.5, 3.0, "back"),
        (4.0, 12.0, "left"),
        (4.0, -12.0, "right"),
        (12.0, 12.0, "forward"),  # a tie goes to forward/back
        (-12.0, -12.0, "back"),
    ],
)
def test_lean_class_at_its_thresholds(toward, side, want):
    assert rules.classify_lean(toward, side) == want


@pytest.mark.parametrize(
    "offset,want", [(-0.0801, "T"), (-0.08, "N"), (0.0, "N"), (0.08, "N"), (0.0801, "A")]
)
def test_arms_class_at_its_thresholds(offset, want):
    assert rules.classify_arms(offset) == want


@pytest.mark.parametrize(
    "call,name",
    [
        (lambda: rules.classify_trunk(math.nan), "angle_deg"),
        (lambda: rules.classify_lean(0.0, math.inf), "side_deg"),
        (lambda: rules.classify_arms(math.nan), "offset_m"),
    ],
)
def test_a_non_finite_measure_is_named(call, name):
    with pytest.raises(ValueError, match=rf"^{name} must be finite"):
        call()


# --- Table III and the finer scale ----------------------------------------------------------


def test_finer_ranges_partition_the_scale_by_level():
    assert list(rules.FINER_RANGE) == list(LEVELS)
    assert [f for lv in LEVELS for f in rules.FINER_RANGE[lv]] == list(range(1, 13))
    for lv, points in rules.FINER_RANGE.items():
        assert len(points) == 3
        assert all(rules.LEVEL_OF_FINER[f] == lv for f in points)


def test_the_message_validates_finer_by_the_rules():
    base = dict(
        components=schemas.PoseComponents(
            lower_trunk="T", upper_trunk="T", lean="upright", arms="N",
            lower_trunk_angle_deg=1.0, upper_trunk_angle_deg=1.0, lean_toward_deg=0.0,
            lean_side_deg=0.0, arms_offset_m=0.0,
        ),
        method="multimodal", pose_id=0, start_frame=0, stream_time_s=0.0, capture_time_s=0.0,
    )  # fmt: skip
    for level, finer in itertools.product(LEVELS, range(1, 13)):
        if finer in rules.FINER_RANGE[level]:
            assert schemas.AccessibilityLevel(level=level, finer=finer, **base).finer == finer
        else:
            with pytest.raises(ValueError, match=f"finer {finer} not within level {level}"):
                schemas.AccessibilityLevel(level=level, finer=finer, **base)


def test_the_nisa_api_is_the_rules():
    from services.nisa import components, confidence, scale

    assert scale.nisa_level is rules.level_of
    assert scale.LEVEL_OF_FINER is rules.LEVEL_OF_FINER
    assert components.classify_trunk is rules.classify_trunk
    assert components.TOWARD_MAX_DEG == rules.TOWARD_MAX_DEG
    assert confidence.MEASURES is rules.MEASURES
    assert confidence.lean_open_probability is rules.lean_open_probability


def test_the_generators_truth_uses_the_rules_thresholds():
    from services.sensor.world import truth

    for name in ("TOWARD_MAX_DEG", "NEUTRAL_MAX_DEG", "LEAN_MIN_DEG", "ARMS_MARGIN_M"):
        assert getattr(truth, name) == getattr(rules, name)
    assert truth.level_of is rules.level_of


# --- probabilities of normal measures -------------------------------------------------------


def test_normal_cdf_known_values():
    assert rules.normal_cdf(0.0) == 0.5
    assert rules.normal_cdf(1.959963984540054) == pytest.approx(0.975, abs=1e-12)
    assert rules.normal_cdf(-1.0) + rules.normal_cdf(1.0) == pytest.approx(1.0, abs=1e-15)
    # the lower tail keeps its relative precision (1 + erf would round it to 0)
    assert rules.normal_cdf(-10.0) == pytest.approx(7.619853024160527e-24, rel=1e-9)


def _random_measures(rng: random.Random) -> dict[str, float]:
    return {
        "lower_trunk_angle_deg": rng.uniform(-40.0, 40.0),
        "upper_trunk_angle_deg": rng.uniform(-40.0, 40.0),
        "lean_toward_deg": rng.uniform(-25.0, 25.0),
        "lean_side_deg": rng.uniform(-25.0, 25.0),
        "arms_offset_m": rng.uniform(-0.2, 0.2),
    }


def _clear_of_thresholds(v: dict[str, float], gap: float) -> bool:
    trunks = [abs(v[m]) for m in ("lower_trunk_angle_deg", "upper_trunk_angle_deg")]
    t, s = abs(v["lean_toward_deg"]), abs(v["lean_side_deg"])
    return (
        all(abs(a - rules.TOWARD_MAX_DEG) > gap and abs(a - rules.NEUTRAL_MAX_DEG) > gap
            for a in trunks)
        and abs(t - rules.LEAN_MIN_DEG) > gap and abs(s - rules.LEAN_MIN_DEG) > gap
        and abs(t - s) > gap
    )  # fmt: skip


def test_level_probabilities_sum_to_one_and_sharpen_into_the_level():
    rng = random.Random(1414)
    checked = 0
    for _ in range(300):
        v = _random_measures(rng)
        wide = rules.normal_level_probabilities(v, dict.fromkeys(rules.MEASURES, 3.0))
        assert sum(wide.values()) == pytest.approx(1.0, abs=1e-12)
        assert all(0.0 <= p <= 1.0 for p in wide.values())
        if not _clear_of_thresholds(v, 0.5):
            continue
        sharp = rules.normal_level_probabilities(v, dict.fromkeys(rules.MEASURES, 0.05))
        classes = (
            rules.classify_trunk(v["lower_trunk_angle_deg"]),
            rules.classify_trunk(v["upper_trunk_angle_deg"]),
            rules.classify_lean(v["lean_toward_deg"], v["lean_side_deg"]),
            rules.classify_arms(v["arms_offset_m"]),
        )
        level, _ = rules.level_of(*classes)
        assert sharp[level] > 0.999, (v, sharp)
        checked += 1
    assert checked >= 50


def test_class_probabilities_of_a_trunk_and_the_arms():
    p = rules.trunk_class_probabilities(9.0, 2.0)  # 3 sigma inside N on both sides
    assert p["N"] == pytest.approx(rules.normal_cdf(3.0) - rules.normal_cdf(-3.0), abs=1e-6)
    assert sum(p.values()) == pytest.approx(1.0, abs=1e-12)
    q = rules.arms_class_probabilities(rules.ARMS_MARGIN_M, 0.01)  # on the A threshold
    assert q["A"] == pytest.approx(0.5, abs=1e-12)
    assert q["T"] < 1e-12


# --- one list of names ----------------------------------------------------------------------


def _fields(cls) -> list[str]:
    if dataclasses.is_dataclass(cls):
        return [f.name for f in dataclasses.fields(cls)]
    return list(cls.model_fields)


def test_every_shape_of_the_names_reads_the_one_list():
    from services.geometry.measures import PoseComponents
    from services.geometry.uncertainty import margins
    from services.nisa.eval_components import COMPONENTS, TRUTH_VALUES
    from services.perception.hold_spread import HoldSpread
    from services.sensor.session_format import TRUTH_HEADER
    from services.sensor.world.truth import PoseTruth

    names = [*rules.COMPONENTS, *rules.MEASURES]
    assert _fields(PoseComponents) == names
    wire = _fields(schemas.PoseComponents)
    assert wire[: len(names)] == names
    units = [m.rsplit("_", 1) for m in rules.MARGINS]
    assert [f for f in wire if "_margin_" in f] == [f"{c}_margin_{u}" for c, u in units]
    assert [c for c, _ in units] == list(rules.COMPONENTS)
    for spread in (HoldSpread, schemas.HoldSpread):
        assert _fields(spread) == [*rules.SPREADS, "n_frames"]
    assert dict(rules.SPREAD_OF) == dict(zip(rules.MEASURES, rules.SPREADS, strict=True))
    assert (COMPONENTS, TRUTH_VALUES) == (rules.COMPONENTS, rules.MEASURES)
    assert [h for h in TRUTH_HEADER if h in names] == names
    assert [f for f in _fields(PoseTruth) if f in names] == names
    assert list(margins(dict.fromkeys(rules.MEASURES, 0.0))) == list(rules.MARGINS)


# --- layers ---------------------------------------------------------------------------------


def _imports(path: Path) -> set[str]:
    """Absolute module names a file imports (relative imports resolved inside its package)."""
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                out.add(f"{base}.{node.module}" if node.module else base)
            else:
                out.add(node.module)
    return out


def test_rules_are_pure_python_over_the_vocabulary():
    allowed = {"__future__", "math", "collections.abc", "types", "schemas.vocab"}
    assert _imports(ROOT / "schemas" / "rules.py") <= allowed


def test_geometry_imports_nothing_of_services_but_itself():
    for path in sorted((ROOT / "services" / "geometry").glob("*.py")):
        for name in _imports(path):
            top = name.split(".")[0]
            assert top != "services" or name.startswith("services.geometry"), (path.name, name)
            assert top not in ("scipy", "cv2", "zenoh"), (path.name, name)


@pytest.mark.parametrize("service", ["perception", "sensor"])
def test_perception_and_sensor_never_import_nisa(service):
    for path in sorted((ROOT / "services" / service).rglob("*.py")):
        bad = [n for n in _imports(path) if n == "services.nisa" or n.startswith("services.nisa.")]
        assert not bad, f"{path.relative_to(ROOT)} imports {bad}"


# --- the docs say what the rules do ---------------------------------------------------------


def _doc_tables(text: str) -> list[list[list[str]]]:
    """Every markdown table of `text` as rows of stripped cells (the header row first)."""
    tables, rows = [], []
    for line in [*text.splitlines(), ""]:
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            if not all(re.fullmatch(r":?-+:?", c) for c in cells):
                rows.append(cells)
        elif rows:
            tables.append(rows)
            rows = []
    return tables


def _table(header0: str) -> list[list[str]]:
    found = [t for t in _doc_tables(NISA_DOC.read_text()) if t[0][0] == header0]
    assert len(found) == 1, f"docs/nisa.md: one table headed {header0!r}, found {len(found)}"
    return found[0]


def _number(pattern: str, text: str) -> float:
    m = re.search(pattern, text)
    assert m, f"docs/nisa.md: {pattern!r} not found in {text!r}"
    return float(m.group(1))


def test_docs_table_i_thresholds_are_the_rules():
    rows = {r[0]: r[-1] for r in _table("component")[1:]}
    trunk, lean, arms = rows["lower / upper trunk"], rows["lean"], rows["arms"]
    assert _number(r"T < (\d+(?:\.\d+)?) deg", trunk) == rules.TOWARD_MAX_DEG
    assert _number(r"N (\d+(?:\.\d+)?)\.\.", trunk) == rules.TOWARD_MAX_DEG
    assert _number(r"\.\.(\d+(?:\.\d+)?) deg", trunk) == rules.NEUTRAL_MAX_DEG
    assert _number(r"A > (\d+(?:\.\d+)?) deg", trunk) == rules.NEUTRAL_MAX_DEG
    assert _number(r"exceeds (\d+(?:\.\d+)?) deg", lean) == rules.LEAN_MIN_DEG
    assert _number(r"T < -(\d+(?:\.\d+)?) m", arms) == rules.ARMS_MARGIN_M
    assert _number(r"A > \+(\d+(?:\.\d+)?) m", arms) == rules.ARMS_MARGIN_M


def test_docs_table_iii_is_the_rules():
    header, *rows = _table("lower / upper trunk")
    groups = [set(re.findall(r"\b(?:%s)\b" % "|".join(LEANS), h)) for h in header[1:]]
    assert groups[0] == set(rules.OPEN_LEANS)
    assert groups[0] | groups[1] == set(LEANS) and not groups[0] & groups[1]
    seen = []
    for pairs, open_level, closed_level in rows:
        for pair in pairs.split(", "):
            lower, upper = pair.split("/")
            seen.append((lower, upper))
            for lean in LEANS:
                want = open_level if lean in groups[0] else closed_level
                got, _ = rules.level_of(lower, upper, lean, "N")
                assert got == want, f"docs/nisa.md: {pair} with {lean} is {want}, rules: {got}"
    assert sorted(seen) == sorted(itertools.product(ORIENTATIONS, ORIENTATIONS))


def test_docs_finer_table_is_the_rules():
    header, *rows = _table("level")
    arms = [h.removeprefix("arms ") for h in header[1:]]
    assert sorted(arms) == sorted(ORIENTATIONS)
    assert sorted(r[0] for r in rows) == sorted(LEVELS)
    for level, *points in rows:
        for a, point in zip(arms, points, strict=True):
            assert rules.FINER[(level, a)] == int(point), f"docs/nisa.md: {level} arms {a}"


def test_docs_prose_quotes_the_rules_thresholds():
    text = " ".join(NISA_DOC.read_text().split())
    m = re.search(r"trunks to (\S+) or (\S+) deg, lean to the (\S+) deg tilt", text)
    assert m, "docs/nisa.md: the margins' sentence is gone"
    assert tuple(map(float, m.groups())) == (
        rules.TOWARD_MAX_DEG,
        rules.NEUTRAL_MAX_DEG,
        rules.LEAN_MIN_DEG,
    )
    assert _number(r"arms to \+-(\d+(?:\.\d+)?) m", text) == rules.ARMS_MARGIN_M
    m = re.search(
        r"deg from (\S+) and \S+ deg from (\S+), each lean tilt \S+ deg from (\S+) ", text
    )
    assert m, "docs/nisa.md: the coder margins' sentence is gone"
    assert tuple(map(float, m.groups())) == (
        rules.TOWARD_MAX_DEG,
        rules.NEUTRAL_MAX_DEG,
        rules.LEAN_MIN_DEG,
    )
