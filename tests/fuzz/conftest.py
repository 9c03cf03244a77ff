"""Property-based fuzzing (hypothesis): a quick, reproducible profile in the default run, a
long one behind the ``fuzz`` marker (see :mod:`fuzz_profile`)."""

from __future__ import annotations

import os

import fuzz_profile
import pytest


def pytest_configure(config: pytest.Config) -> None:
    fuzz_profile.choose(config.getoption("markexpr", "") or "")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    here = os.path.dirname(os.path.abspath(__file__))
    for item in items:
        if str(item.path).startswith(here):
            item.add_marker(pytest.mark.fuzz)
