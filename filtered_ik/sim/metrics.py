"""Chatter and effort metrics of a run, computed from the logged arrays after it (vectorised).

Conventions (``dq`` is the command u of each tick, held for dt):

* joint acceleration q̈_k = (u_k − u_{k−1}) / dt [rad/s² or m/s²], q̈_0 = 0 (no earlier
  command is logged; the start from rest is not counted);
* a sign flip of joint i is a change of sign between consecutive commands whose magnitude
  exceeds :data:`FLIP_DEADBAND` (a joint idling at ~0 does not count); the rate is flips per
  second of run, and the summary reports the largest rate over joints;
* the command change per tick is max_i |u_k,i − u_{k−1},i| [rad/s], averaged over ticks k ≥ 1;
* limit margins: min over joints of min(q − lower, upper − q) [rad or m] and of
  v_max − |u| [rad/s or m/s]; negative means the limit was violated at that step.
"""

from __future__ import annotations

import numpy as np

FLIP_DEADBAND = 1e-6
"""|u| [rad/s or m/s] at or below which a command counts as zero when counting sign flips."""


def joint_acceleration(dq: np.ndarray, dt: float) -> np.ndarray:
    """q̈ (N, n) [rad/s²]: Δu/dt between consecutive commands, 0 on the first row."""
    out = np.zeros_like(dq)
    if dq.shape[0] > 1:
        np.subtract(dq[1:], dq[:-1], out=out[1:])
        out[1:] /= dt
    return out


def sign_flips(dq: np.ndarray) -> np.ndarray:
    """Number of command sign flips per joint (n,), ignoring |u| ≤ :data:`FLIP_DEADBAND`."""
    sign = np.where(dq > FLIP_DEADBAND, 1, np.where(dq < -FLIP_DEADBAND, -1, 0)).astype(np.int8)
    flips = np.zeros(dq.shape[1], dtype=np.int64)
    for i in range(dq.shape[1]):
        s = sign[:, i][sign[:, i] != 0]
        flips[i] = int(np.count_nonzero(s[1:] != s[:-1]))
    return flips


def sign_flip_rate(dq: np.ndarray, dt: float) -> float:
    """The largest number of command sign flips per second over joints [1/s]."""
    if dq.shape[0] < 2:
        return 0.0
    return float(sign_flips(dq).max() / (dq.shape[0] * dt))


def mean_command_change(dq: np.ndarray) -> float:
    """Mean over ticks of max_i |Δu_i| [rad/s or m/s] (0 for fewer than two ticks)."""
    if dq.shape[0] < 2:
        return 0.0
    return float(np.abs(np.diff(dq, axis=0)).max(axis=1).mean())


def position_margin(q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per step, min over joints of the distance to the nearest position limit (N,) [rad or m]."""
    return np.minimum(q - lower, upper - q).min(axis=1)


def velocity_margin(dq: np.ndarray, velocity_limit: np.ndarray) -> np.ndarray:
    """Per step, min over joints of v_max − |u| (N,) [rad/s or m/s]."""
    return (velocity_limit - np.abs(dq)).min(axis=1)


def rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angle of Raᵀ Rb for stacks (N, 3, 3) of rotations [rad], accurate near 0 and π/2."""
    R = np.einsum("kji,kjl->kil", Ra, Rb)
    cos = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    vee = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    return np.arctan2(0.5 * np.linalg.norm(vee, axis=1), cos)
