"""The examples in the sim modules' docstrings run and give what they show."""

from __future__ import annotations

import doctest
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Every sim module whose docstrings hold an example (``>>>``).
MODULES = sorted(".".join(p.relative_to(ROOT).with_suffix("").parts).removesuffix(".__init__")
                 for p in (ROOT / "sim").rglob("*.py") if ">>>" in p.read_text(encoding="utf-8"))


def test_the_examples_are_found():
    assert {"sim.control.tracker", "sim.verdict.checks", "sim.jobs.planning", "sim.skills"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.attempted > 0 and result.failed == 0
