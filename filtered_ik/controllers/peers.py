"""What the controllers that stand for a peer's method share (Pink, mink, Drake, J-PARSE, MoveIt
Servo's velocity scaling).

* :func:`import_peer`: the peer's optional package, or one
  :class:`~filtered_ik.errors.InvalidParameterError` that names the extra to install;
* :class:`ConfigurationController`: a tick that keeps the measured configuration q for the
  inverse hook (the peers' QPs clip it into their limits, MoveIt Servo steps the kinematics
  from it), and the peer's command handed back with the projector inverse K⁺ of the
  null-space term (9);
* :class:`PeerQPController`: the QP peers (Pink, mink): the Tikhonov damping on Δq and the
  task's Levenberg–Marquardt damping, and a solver failure as one error.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError, NonFiniteError
from ..linalg import svd_thin
from ..robot.model import Robot
from ..validation import non_negative
from .base import Controller, StepReport
from .spectral import pseudo_inverse


def import_peer(controller: str, needs: str, extra: str, *modules: str) -> list[Any]:
    """The modules ``modules`` of a peer's optional package, imported; missing, one
    :class:`InvalidParameterError` "the ``controller`` controller needs ``needs``: pip install
    'filtered-ik[``extra``]'"."""
    try:
        return [importlib.import_module(module) for module in modules]
    except ImportError:
        raise InvalidParameterError(
            f"the {controller} controller needs {needs}: pip install 'filtered-ik[{extra}]'"
        ) from None


class ConfigurationController(Controller):
    """A :class:`Controller` whose inverse hook also reads the tick's measured configuration q
    [rad or m], kept in ``self._q`` (the robot's default q0 before the first tick)."""

    def __init__(self, robot: Robot, dt: float = 1e-3, **kwargs: Any) -> None:
        super().__init__(robot, dt, **kwargs)
        self._q = robot.default_q0.copy()

    def tick(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray
    ) -> StepReport:
        self._q = q  # the inverse hook gets K and v only
        return super().tick(q, position, rotation, v_des)

    def _with_pseudo_inverse(self, u: Any, K: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The inverse hook's result for a peer's command ``u`` [rad/s]: u, K⁺ (the projector
        I − K⁺K of Eq. 9 adds the posture term after the peer) and the manipulability w."""
        U, s, V = svd_thin(K)
        return np.asarray(u, dtype=float), pseudo_inverse(U, s, V), self._manipulability_from(s)


class PeerQPController(ConfigurationController):
    """A peer whose differential-IK QP (Pink, mink) weighs ½ ``damping``‖Δq‖² (Tikhonov, on
    Δq = u·dt) and scales its task by the Levenberg–Marquardt ``lm_damping``; ``damping_roles``
    names both in the refusal of a bad value."""

    damping_roles: ClassVar[tuple[str, str]] = ("Tikhonov", "Levenberg–Marquardt")

    def __init__(
        self, robot: Robot, dt: float = 1e-3, *, damping: float = 1e-12, lm_damping: float = 0.0, **kwargs: Any
    ) -> None:
        super().__init__(robot, dt, **kwargs)
        tikhonov, levenberg_marquardt = self.damping_roles
        self.damping = non_negative(damping, f"damping ({tikhonov})")
        self.lm_damping = non_negative(lm_damping, f"lm_damping ({levenberg_marquardt})")

    def _solved(self, solve: Callable[[], Any], K: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`_with_pseudo_inverse` of the command ``solve()`` returns; an exception of the
        peer's (no solution, a solver error) is one :class:`NonFiniteError`."""
        try:
            u = solve()
        except Exception as exc:  # the peers raise NoSolutionFound / their solvers' errors
            raise NonFiniteError(f"{self.name} found no solution: {exc}") from None
        return self._with_pseudo_inverse(u, K)
