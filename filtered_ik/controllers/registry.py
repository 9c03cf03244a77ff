"""The controller registry: one entry per controller, read by the CLI, the figures and the viewer.

Adding a controller is one new module under ``controllers/`` plus one line in
:data:`REGISTRY` (see the docs' "Adding a controller" page). Each entry names the class, the
label and colour that figures and replays use, and the constructor options the CLI exposes
(``--set NAME=VALUE`` style options are derived from :attr:`ControllerSpec.options`).
"""

from __future__ import annotations

from dataclasses import dataclass

from ..plugins import load_class
from .base import Controller, controller_options
from .dls import DLSController
from .dls_constant import ConstantDLSController
from .drake_diffik import DrakeController
from .filtered import FilteredInverseController
from .jparse import JParseController
from .mink_ik import MinkController
from .pink_qp import PinkController
from .pinv import PseudoInverseController
from .sdls import SDLSController
from .selective_damping import SelectiveDampingController
from .servo_scaling import ServoScalingController
from .svf import SingularValueFilterController
from .transpose import JacobianTransposeController


@dataclass(frozen=True)
class ControllerSpec:
    """How a controller is presented and configured.

    Attributes:
        name: Key used on the command line and in logs (``log.meta["controller"]``).
        cls: The :class:`~filtered_ik.controllers.base.Controller` subclass.
        label: Human-readable name for legends.
        colour: RGB colour as ``"#rrggbb"`` for figures and the viewer.
        line_style: matplotlib line style.
        options: Constructor keyword arguments the CLI may set (beyond the common task, λ,
            posture and limit options of :class:`Controller`).
    """

    name: str
    cls: type[Controller]
    label: str
    colour: str
    line_style: str = "-"
    options: tuple[str, ...] = ()


REGISTRY: dict[str, ControllerSpec] = {
    spec.name: spec
    for spec in (
        ControllerSpec(
            "filtered",
            FilteredInverseController,
            "filtered inverse",
            "#2659ff",
            "-",
            (
                "gamma",
                "law",
                "integrator",
                "modified",
                "sigma_floor",
                "floor_rate",
                "length",
                "leak",
                "demand",
                "mode_speed",
                "escape",
                "curvature_escape",
                "curvature_floor",
                "crossing_hold",
                "fold_step",
                "limit_demand",
                "limit_gate",
            ),
        ),
        ControllerSpec("dls", DLSController, "DLS", "#ff2619", "--", ("alpha0", "w0")),
        ControllerSpec("pinv", PseudoInverseController, "pseudoinverse", "#1ad933", ":", ("rcond",)),
        ControllerSpec("dls-const", ConstantDLSController, "DLS (constant λ²)", "#e69919", "--", ("damping",)),
        ControllerSpec(
            "nf", SelectiveDampingController, "numerical filtering", "#b333e6", "-.", ("epsilon", "lam_max")
        ),
        ControllerSpec("sdls", SDLSController, "SDLS", "#19cccc", "-", ("gamma_max",)),
        ControllerSpec(
            "svf", SingularValueFilterController, "SV filter (Colomé–Torras)", "#8c564b", "-.", ("nu", "sigma0")
        ),
        ControllerSpec("jt", JacobianTransposeController, "Jacobian transpose", "#7f7f7f", ":", ("alpha",)),
        ControllerSpec(
            "pink", PinkController, "Pink QP", "#e377c2", "--", ("damping", "lm_damping", "pink_limits")
        ),
        ControllerSpec("jparse", JParseController, "J-PARSE", "#17becf", "-.", ("gamma", "singular_gain")),
        ControllerSpec("drake", DrakeController, "Drake DiffIK", "#98df8a", "-."),
        ControllerSpec("mink", MinkController, "mink (daqp)", "#aec7e8", ":", ("damping", "lm_damping", "solver")),
        ControllerSpec(
            "servo-scaling",
            ServoScalingController,
            "MoveIt Servo scaling",
            "#bcbd22",
            "--",
            ("lower_threshold", "hard_stop_threshold", "leaving_multiplier", "step_scale"),
        ),
    )
}

#: Colours for runs whose controller is not registered, or for repeated controllers.
FALLBACK_COLOURS: tuple[str, ...] = ("#e69919", "#b333e6", "#19cccc", "#8c564b", "#e377c2", "#7f7f7f")


def spec(name: str) -> ControllerSpec:
    """The registry entry of controller ``name``; for a name not registered, a user's
    :class:`~filtered_ik.controllers.base.Controller` subclass — a dotted path
    ``pkg.module.Class`` or an entry point of ``filtered_ik.controllers`` — with its
    constructor's keyword options (:func:`~filtered_ik.controllers.base.controller_options`);
    else an error listing the registered ones."""
    entry = REGISTRY.get(name)
    if entry is not None:
        return entry
    cls = load_class(name, "filtered_ik.controllers", Controller, "controller", tuple(REGISTRY))
    colour = FALLBACK_COLOURS[sum(map(ord, name)) % len(FALLBACK_COLOURS)]
    return ControllerSpec(name, cls, name.rpartition(".")[2], colour, "-", controller_options(cls))


def run_style(name: str, index: int, seen: int = 0) -> tuple[str, str, str]:
    """(label, colour, line style) of run ``index`` whose controller is ``name``.

    ``seen``: how many earlier runs in the same figure/scene used the same controller; the
    second and later ones get a fallback colour so that runs stay distinguishable.
    """
    entry = REGISTRY.get(name)
    if entry is None:
        return name, FALLBACK_COLOURS[index % len(FALLBACK_COLOURS)], "-"
    if seen:
        return entry.label, FALLBACK_COLOURS[(index + seen) % len(FALLBACK_COLOURS)], entry.line_style
    return entry.label, entry.colour, entry.line_style
