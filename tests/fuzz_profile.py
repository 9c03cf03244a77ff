"""The fuzzing profiles, applied per test (never globally: other hypothesis tests keep theirs).

* default run (``pytest``, ``pytest tests/fuzz``): ``quick``: few examples per test,
  ``derandomize=True`` (the same examples on every machine, so CI is reproducible), no deadline;
  the whole folder stays under ~20 s.
* ``pytest -m fuzz tests/fuzz``: ``long``: many examples (every test here carries the
  ``fuzz`` marker), still derandomized. ``FILTERED_IK_FUZZ=random`` draws fresh examples
  instead (a hunting run; a failure prints the ``@reproduce_failure`` blob), and
  ``FILTERED_IK_FUZZ_SCALE=5`` multiplies the long example counts.
"""

from __future__ import annotations

import os
from typing import Any

from hypothesis import HealthCheck, settings

_PROFILE = ["quick"]
_SUPPRESS = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.filter_too_much]


def choose(markexpr: str) -> None:
    """Pick the profile from pytest's ``-m`` expression (``fuzz`` selects the long one)."""
    _PROFILE[0] = "long" if "fuzz" in markexpr and "not fuzz" not in markexpr else "quick"


def fuzz(quick: int = 10, long: int = 300) -> Any:
    """The ``@settings`` of one fuzz test: ``quick`` or ``long`` examples (see the module doc)."""
    is_long = _PROFILE[0] == "long"
    random = is_long and os.environ.get("FILTERED_IK_FUZZ") == "random"
    scale = float(os.environ.get("FILTERED_IK_FUZZ_SCALE", "1")) if is_long else 1.0
    return settings(
        max_examples=max(1, int((long * scale) if is_long else quick)),
        deadline=None,
        derandomize=not random,
        database=None,
        print_blob=True,
        suppress_health_check=_SUPPRESS,
    )
