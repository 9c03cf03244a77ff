"""Kinematic controllers: joint-velocity commands u = q̇ that make the tip track a target (Eq. 3)."""

from .base import Controller
from .dls import DLSController
from .filtered import FilteredInverseController
from .pinv import PseudoInverseController

CONTROLLERS: dict[str, type[Controller]] = {
    "filtered": FilteredInverseController,
    "dls": DLSController,
    "pinv": PseudoInverseController,
}

__all__ = [
    "CONTROLLERS",
    "Controller",
    "DLSController",
    "FilteredInverseController",
    "PseudoInverseController",
]
