"""The docstring examples of the analysis package run and are true."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = [
    "analysis",
    "analysis.anova",
    "analysis.effects",
    "analysis.multiplicity",
    "analysis.nonparametric",
    "analysis.power",
    "analysis.simulate",
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
    assert result.attempted > 0
