"""Fixtures of the behaviour tests."""

from __future__ import annotations

import pytest
from behaviour_helpers import Driver, make_controller


@pytest.fixture
def controller(tmp_path):
    c = make_controller(tmp_path)
    yield c
    c.close()


@pytest.fixture
def driver(controller):
    return Driver(controller)
