"""Every example in the core's docstrings runs and shows what it says (on embedded or synthetic data)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import mccb

MODULES = sorted(m.name for m in pkgutil.walk_packages(mccb.__path__, "mccb."))


def test_every_core_module_is_listed():
    assert {"mccb.model", "mccb.methods", "mccb.persistence", "mccb.evaluation.protocol"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_doctests(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.failed == 0, f"{result.failed} doctest(s) of {name} failed (run python -m doctest -v)"
