"""filtered-ik: singularity-robust kinematic control with the filtered inverse (MED 2013).

The names below are imported on first use (PEP 562), so ``import filtered_ik`` — and the
``filtered-ik`` command's start, which can then be interrupted cleanly — does not load
Pinocchio, numba and matplotlib until they are needed.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .version import __version__

if TYPE_CHECKING:
    from .controllers import (
        CONTROLLERS,
        Controller,
        DLSController,
        FilteredInverseController,
        PseudoInverseController,
    )
    from .errors import FilteredIKError
    from .estimator.filtered_inverse import FilteredInverse
    from .robot.bundled import BUNDLED_ARMS, load_robot
    from .robot.model import Robot
    from .sim.io import load_npz, save_csv, save_npz
    from .sim.log import SimulationLog
    from .sim.runner import simulate
    from .sim.summary import Summary
    from .trajectories.base import Harmonic, Line, Trajectory, circle, paper_trajectory

#: public name -> the module that defines it
_HOMES = {
    "CONTROLLERS": ".controllers",
    "Controller": ".controllers",
    "DLSController": ".controllers",
    "FilteredInverseController": ".controllers",
    "PseudoInverseController": ".controllers",
    "FilteredIKError": ".errors",
    "FilteredInverse": ".estimator.filtered_inverse",
    "BUNDLED_ARMS": ".robot.bundled",
    "load_robot": ".robot.bundled",
    "Robot": ".robot.model",
    "load_npz": ".sim.io",
    "save_csv": ".sim.io",
    "save_npz": ".sim.io",
    "SimulationLog": ".sim.log",
    "simulate": ".sim.runner",
    "Summary": ".sim.summary",
    "Harmonic": ".trajectories.base",
    "Line": ".trajectories.base",
    "Trajectory": ".trajectories.base",
    "circle": ".trajectories.base",
    "paper_trajectory": ".trajectories.base",
}

__all__ = [
    "BUNDLED_ARMS",
    "CONTROLLERS",
    "Controller",
    "DLSController",
    "FilteredIKError",
    "FilteredInverse",
    "FilteredInverseController",
    "Harmonic",
    "Line",
    "PseudoInverseController",
    "Robot",
    "SimulationLog",
    "Summary",
    "Trajectory",
    "__version__",
    "circle",
    "load_npz",
    "load_robot",
    "paper_trajectory",
    "save_csv",
    "save_npz",
    "simulate",
]


def __getattr__(name: str) -> Any:
    """A public name (imported from its module on first use) or a subpackage (``fi.servo``)."""
    home = _HOMES.get(name)
    if home is not None:
        value = getattr(importlib.import_module(home, __name__), name)
        globals()[name] = value
        return value
    try:
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
        raise AttributeError(f"module 'filtered_ik' has no attribute '{name}'") from None


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])
