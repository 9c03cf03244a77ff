"""The servo's limit box in one compiled call (optional: needs numba).

The box of :meth:`Servo._box <filtered_ik.servo.servo.Servo>` — position ∩ braking ∩ velocity,
then the acceleration window clipped into it — is ~18 small numpy operations per tick (tens of
µs, nearly all call overhead); compiled it is a loop over the joints well under 1 µs.
:func:`servo_box` returns the kernel, or ``None`` (no numba, ``FILTERED_IK_JIT=0``, or it cannot
compile here): the servo then keeps the numpy path, which gives the same box (tested).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np

from ..estimator import compiled as jit
from ..estimator.jit_cache import njit_cached


def _servo_box(
    q: np.ndarray,
    u_prev: np.ndarray,
    u: np.ndarray,
    bound: np.ndarray,
    c: float,
    a: np.ndarray,
    d: np.ndarray,
    xg: np.ndarray,
    cap: np.ndarray,
    vmax: np.ndarray,
    step: np.ndarray,
    out: np.ndarray,
) -> int:
    """Write u clipped into the box to ``out``; return 1 when a position or braking bound cut u.
    ``bound``, ``a``, ``d``, ``xg``, ``cap`` are (2n,): the upper side first, then the lower."""
    n = q.shape[0]
    limited = 0
    hi = lo = 0.0
    for i in range(n):
        for side in range(2):  # the room to the upper bound, then to the lower one
            k = i + side * n
            x = bound[k] - q[i] if side == 0 else bound[k] + q[i]
            cx = c * x if x > 0.0 else 0.0
            xb = x - xg[k] if x > xg[k] else 0.0
            brake = math.sqrt(0.25 * d[k] * d[k] + 2.0 * a[k] * xb) - 0.5 * d[k]
            geo = cx if cx < cap[k] else cap[k]
            r = brake if brake > geo else geo
            r = cx if cx < r else r
            if side == 0:
                hi = r
            else:
                lo = -r
        if u[i] > hi + 1e-12 or u[i] < lo - 1e-12:
            limited = 1
        if hi > vmax[i]:
            hi = vmax[i]
        if lo < -vmax[i]:
            lo = -vmax[i]
        ah = u_prev[i] + step[i]
        al = u_prev[i] - step[i]
        ah = hi if ah > hi else (lo if ah < lo else ah)
        al = hi if al > hi else (lo if al < lo else al)
        v = u[i]
        out[i] = ah if v > ah else (al if v < al else v)
    return limited


_kernel = njit_cached(_servo_box) if jit.AVAILABLE else None


def servo_box(n: int) -> Callable[..., int] | None:
    """The compiled kernel, loaded/compiled now for n joints, or ``None``."""
    if _kernel is None:
        return None
    kernel: Any = _kernel
    z, z2 = np.zeros(n), np.ones(2 * n)

    def box(*args: Any) -> int:
        try:
            return int(kernel(*args))
        except SystemError as exc:  # Ctrl-C inside numba arrives wrapped
            jit.reraise_interrupt(exc)
            raise

    try:
        box(z, z, z, z2, 1.0, z2, z2, z2, z2, np.ones(n), np.ones(n), np.zeros(n))
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        import warnings

        from ..errors import CompiledPathWarning

        warnings.warn(
            f"compiled servo box unavailable ({type(exc).__name__}); using numpy", CompiledPathWarning, 2
        )
        return None
    return box
