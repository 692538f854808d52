"""The Examples sections of compliantctl.synthesis run (numpydoc examples are tested artefacts)."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["discretize", "lqr", "kalman", "assemble", "checks", "weights"]


@pytest.mark.parametrize("name", MODULES)
def test_examples_run(name, repo, monkeypatch):
    monkeypatch.chdir(repo)  # examples load plants/... relative to the repository
    module = importlib.import_module(f"compliantctl.synthesis.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.attempted > 0, f"{name} has no examples"
    assert result.failed == 0, f"{result.failed} example(s) of compliantctl.synthesis.{name} failed"
