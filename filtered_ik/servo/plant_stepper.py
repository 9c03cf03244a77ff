"""A :class:`~filtered_ik.plant.base.Plant` stepped one period at a time, for as long as needed.

A plant records a trace of a fixed number of ticks (``reset(q0, steps)``); a servo runs open-ended.
:class:`PlantStepper` resets the plant with a trace of :data:`CHUNK` ticks and, when it is full,
resets it again at its current state (MuJoCo: positions, velocities and servo references
restored through the plant's public ``data``), so memory stays flat and the motion continues
without a seam.
"""

from __future__ import annotations

import numpy as np

from ..plant.base import Plant

CHUNK = 10_000
"""Ticks of plant trace kept between two rewinds."""


class PlantStepper:
    """Step ``plant`` forever from ``q0`` [rad or m]: :meth:`step` applies u [rad/s] over one
    period; :attr:`q` and :attr:`dq` are the plant's true state now."""

    def __init__(self, plant: Plant, q0: np.ndarray) -> None:
        self.plant = plant
        self.n = plant.robot.dof
        self._k = 0
        self._dq = np.zeros(self.n)
        plant.reset(np.asarray(q0, dtype=float), CHUNK)

    @property
    def q(self) -> np.ndarray:
        """True configuration now (a copy) [rad or m]."""
        return np.array(self.plant.true_q(), dtype=float)

    @property
    def dq(self) -> np.ndarray:
        """True joint velocity now (a copy) [rad/s]: MuJoCo's, or the last command on the ideal plant."""
        data = getattr(self.plant, "data", None)
        if data is not None:
            return np.array(data.qvel[: self.n], dtype=float)
        return self._dq.copy()

    def step(self, u: np.ndarray) -> None:
        """Apply ``u`` [rad/s] for one period (the plant may raise if it diverges)."""
        if self._k >= CHUNK:
            self._rewind()
        self.plant.apply(u)
        self._dq[:] = u
        self._k += 1

    def _rewind(self) -> None:
        plant = self.plant
        data = getattr(plant, "data", None)
        q = self.q
        if data is None:
            plant.reset(q, CHUNK)
        else:
            import mujoco

            qvel, act = np.array(data.qvel), np.array(data.act)
            plant.reset(q, CHUNK)
            data.qvel[:] = qvel
            data.act[:] = act
            mujoco.mj_forward(plant.model, data)  # type: ignore[attr-defined]
        self._k = 0
