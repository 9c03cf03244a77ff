import math

import numpy as np
import pytest

import filtered_ik as fi

L1, L2 = 0.2794, 0.3936
PAPER_Q0 = np.array([0.0, math.pi / 2, -math.pi])


def eq49(q: np.ndarray) -> np.ndarray:
    """The paper's forward kinematics (49), in metres."""
    c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    a = L1 * c2 - L2 * s23
    return np.array([c1 * a, s1 * a, L1 * s2 + L2 * c23])


def eq49_jacobian(q: np.ndarray) -> np.ndarray:
    """The analytic derivative of (49)."""
    c1, s1, c2, s2 = math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    a = L1 * c2 - L2 * s23
    da2 = -L1 * s2 - L2 * c23
    da3 = -L2 * c23
    return np.array(
        [
            [-s1 * a, c1 * da2, c1 * da3],
            [c1 * a, s1 * da2, s1 * da3],
            [0.0, L1 * c2 - L2 * s23, -L2 * s23],
        ]
    )


@pytest.fixture(scope="session")
def zebra() -> fi.Robot:
    return fi.load_robot("zebra_zero")


@pytest.fixture(scope="session")
def panda() -> fi.Robot:
    return fi.load_robot("panda")


@pytest.fixture(scope="session")
def ur5() -> fi.Robot:
    return fi.load_robot("ur5")


# -- property-based fuzzing (tests/fuzz): a quick reproducible profile in the default run, the
# long one with -m fuzz (see fuzz_profile)
def pytest_configure(config: pytest.Config) -> None:
    import fuzz_profile

    fuzz_profile.choose(config.getoption("markexpr", "") or "")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    import os

    here = os.path.join(os.path.dirname(os.path.abspath(__file__)), "fuzz")
    for item in items:
        if str(item.path).startswith(here):
            item.add_marker(pytest.mark.fuzz)
