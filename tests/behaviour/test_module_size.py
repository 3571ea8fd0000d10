"""One module, one idea: no Python module of the interaction side runs past 400 lines."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("behaviour", "wizard", "demo", "study")
LIMIT = 400


def test_no_module_of_the_interaction_side_exceeds_the_limit():
    modules = [p for pkg in PACKAGES for p in sorted((ROOT / "services" / pkg).rglob("*.py"))]
    assert len(modules) > 40  # the packages were found
    long = {
        str(p.relative_to(ROOT)): n
        for p in modules
        if (n := len(p.read_text(encoding="utf-8").splitlines())) > LIMIT
    }
    assert long == {}
