"""filtered-ik: singularity-robust kinematic control with the filtered inverse (MED 2013)."""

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
from .version import __version__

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
