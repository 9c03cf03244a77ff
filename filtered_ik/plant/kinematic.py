"""The ideal kinematic plant q̇ = u (Eq. 3), integrated exactly as ``simulate`` does: q_{k+1} = q_k + dt·u_k."""

from __future__ import annotations

from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import DivergedError
from ..validation import positive
from .base import Plant, PlantTrace


class KinematicPlant(Plant):
    """Joints that follow the command exactly: q_{k+1} = q_k + dt·u_k, no dynamics, no torque.

    With ``noise=0`` and ``latency=0`` a run on it is bit-identical to ``simulate(...)`` without
    a plant; noise and latency (see :class:`~filtered_ik.plant.base.Plant`) isolate the effect of
    the sensor and of the delay from that of the dynamics.
    """

    name = "kinematic"

    def _reset(self, q0: np.ndarray) -> None:
        self._q = q0.copy()

    def true_q(self) -> np.ndarray:
        return self._q

    def __init__(self, robot: Any, dt: float, *, diverged_at: float | None = None, **kwargs: Any) -> None:
        super().__init__(robot, dt, **kwargs)
        self.diverged_at = None if diverged_at is None else positive(diverged_at, "diverged_at", "rad or m")
        """|q| bound [rad or m] beyond which the plant stops the run as diverged (None: never)."""

    def settings(self) -> dict[str, Any]:
        return {**super().settings(), "diverged_at": self.diverged_at}

    def _advance(self, u: np.ndarray, k: int) -> None:
        if self.records:
            tr = self.trace
            assert tr is not None
            tr.q[k] = self._q
            tr.qd[k] = u
            tr.u[k] = u
        self._q += self.dt * u
        if self.diverged_at is not None and not float(np.abs(self._q).max()) <= self.diverged_at:
            raise DivergedError(f"diverged (|q| > {self.diverged_at:g} rad)")

    def _finish(self, trace: PlantTrace) -> None:
        """The tip pose of every logged true q, by Pinocchio forward kinematics."""
        robot = self.robot
        data = robot.create_data()
        fid = robot.tip_frame_id
        for k in range(len(trace)):
            pin.framesForwardKinematics(robot.model, data, robot.to_pinocchio(trace.q[k]))
            trace.tip[k] = data.oMf[fid].translation
            trace.tip_rotation[k] = data.oMf[fid].rotation
