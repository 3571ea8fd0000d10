"""Table III, all 135 (lower, upper, lean) x arms combinations, against the spec's prose."""

import itertools

import pytest

from services.nisa.scale import LEVEL_OF_FINER, check_level, nisa_level

ORIENT = ("A", "N", "T")
LEANS = ("upright", "forward", "back", "left", "right")


def expected_from_spec(lower: str, upper: str, lean: str, arms: str) -> tuple[str, int]:
    """An independent reading of the spec text (the "Level and finer scale" table, docs/nisa.md).

    IV: N/T or T/N with forward or upright lean, or T/T with any lean;  finer T12 N11 A10
    III: N/T or T/N with back, left or right lean;                      finer T9 N8 A7
    II: N/N, N/A, A/N, A/T, T/A with any lean;                          finer T6 N5 A4
    I: A/A with any lean;                                               finer T3 N2 A1
    """
    pair = lower + "/" + upper
    if pair == "T/T" or (pair in ("N/T", "T/N") and lean in ("forward", "upright")):
        level, finers = "IV", {"T": 12, "N": 11, "A": 10}
    elif pair in ("N/T", "T/N") and lean in ("back", "left", "right"):
        level, finers = "III", {"T": 9, "N": 8, "A": 7}
    elif pair in ("N/N", "N/A", "A/N", "A/T", "T/A"):
        level, finers = "II", {"T": 6, "N": 5, "A": 4}
    elif pair == "A/A":
        level, finers = "I", {"T": 3, "N": 2, "A": 1}
    else:  # pragma: no cover - the spec covers all nine pairs
        raise AssertionError(pair)
    return level, finers[arms]


COMBOS = list(itertools.product(ORIENT, ORIENT, LEANS, ORIENT))


def test_all_135_combinations_are_covered():
    assert len(COMBOS) == 135


@pytest.mark.parametrize("lower,upper,lean,arms", COMBOS)
def test_level_matches_spec(lower, upper, lean, arms):
    assert nisa_level(lower, upper, lean, arms) == expected_from_spec(lower, upper, lean, arms)


def test_every_finer_point_is_reached_and_belongs_to_its_level():
    seen = {nisa_level(*c) for c in COMBOS}
    assert {f for _, f in seen} == set(range(1, 13))
    for level, finer in seen:
        assert LEVEL_OF_FINER[finer] == level
        check_level(level, finer)


@pytest.mark.parametrize(
    "args,name",
    [
        (("X", "T", "upright", "T"), "lower"),
        (("T", "t", "upright", "T"), "upper"),
        (("T", "T", "sideways", "T"), "lean"),
        (("T", "T", "upright", None), "arms"),
    ],
)
def test_bad_argument_is_named(args, name):
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        nisa_level(*args)


def test_check_level_rejects_finer_outside_level():
    with pytest.raises(ValueError, match="finer 9 does not belong to level IV"):
        check_level("IV", 9)
    with pytest.raises(ValueError, match="level must be"):
        check_level("V", 12)
