"""The examples in the sim modules' docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib

import pytest


@pytest.mark.parametrize("name", ["sim.frames", "sim.trajectory", "sim.resources", "sim.robot", "sim.scene",
                                  "sim.tracker", "sim.skills", "sim.ik"])
def test_docstring_examples_run(name):
    result = doctest.testmod(importlib.import_module(name))
    assert result.attempted > 0 and result.failed == 0
