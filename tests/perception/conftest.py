"""Fixtures of the perception tests."""

from __future__ import annotations

import pytest

from services.perception import train_parts


@pytest.fixture
def grow_dies_on_second_tree(monkeypatch):
    """`train_parts.grow_tree` made to raise KeyboardInterrupt while it grows a run's second tree
    (an interrupted training run); calling the returned function puts the real one back."""
    grow = train_parts.grow_tree
    grown = []

    def interrupted(*args, **kw):
        if grown:
            raise KeyboardInterrupt
        grown.append(1)
        return grow(*args, **kw)

    monkeypatch.setattr(train_parts, "grow_tree", interrupted)
    return lambda: monkeypatch.setattr(train_parts, "grow_tree", grow)
