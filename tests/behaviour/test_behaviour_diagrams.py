"""Mermaid diagrams come from the live transition tables and the doc is up to date."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.behaviour import diagrams
from services.behaviour.scenarios import registry

SCENARIOS = registry.names()

DOC = Path(__file__).resolve().parents[2] / "docs" / "behaviour.md"


@pytest.mark.parametrize("name", SCENARIOS)
def test_mermaid_has_every_stage(name):
    text = diagrams.mermaid(name)
    sc = diagrams.scenario(name)
    assert text.splitlines()[3].startswith("stateDiagram-v2")
    for stage in sc.specs:
        assert f'state "{stage}"' in text
    assert "give_up" in text and "[*]" in text


def test_write_replaces_block(tmp_path):
    doc = tmp_path / "b.md"
    doc.write_text(f"# B\n\nbefore\n\n{diagrams.BEGIN}\nold\n{diagrams.END}\n\nafter\n")
    diagrams.write(doc, tmp_path / "img")
    text = doc.read_text()
    assert "old" not in text and "before" in text and "after" in text
    assert text.count(diagrams.BEGIN) == 1 and "```mermaid" in text
    assert sorted(p.name for p in (tmp_path / "img").iterdir()) == [
        f"{n}.mmd" for n in sorted(SCENARIOS)
    ]


def test_doc_is_up_to_date():
    if not DOC.exists():
        pytest.skip("docs/behaviour.md not written yet")
    assert diagrams.block() in DOC.read_text(), "run python -m services.behaviour.diagrams"
