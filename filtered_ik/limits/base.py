"""What a joint limit is: a rule turning the robot state into box bounds on the next command.

A controller commands a joint velocity u [rad/s or m/s] held for one control period dt [s].
Every limit kind (position, velocity, acceleration, and any new kind a user writes) answers one
question: given the configuration q, the previous command u_prev and dt, which box
``lo ≤ u ≤ hi`` keeps the limit over the next tick? A new kind of limit is one subclass of
:class:`Limit` implementing :meth:`Limit.bounds`; :func:`combine_bounds` intersects the boxes
of a list of limits and :func:`~filtered_ik.limits.enforce` finds the command inside the box
that keeps the task (see :mod:`filtered_ik.limits.enforcement`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import ClassVar, Literal

import numpy as np

from ..errors import InvalidParameterError


class Limit(ABC):
    """A joint limit, seen by the controller as a constraint on the next command u: a box
    lo ≤ u ≤ hi (:meth:`bounds`) and, for kinds that need it, linear rows G u ≤ h
    (:meth:`constraint`, e.g. a limit on a sum of joint speeds or on the tip's speed).

    Subclasses implement :meth:`bounds` (return ±inf where a joint is unlimited) and, where
    needed, :meth:`constraint`. Every controller, the CLI (``--limit``) and the benchmark take
    a list of them; the controller enforces them with the task-keeping QP
    (:func:`~filtered_ik.limits.enforce`).
    """

    name: ClassVar[str] = "limit"
    logged_as: ClassVar[Literal["position", "velocity", "other"]] = "other"
    """Which flag of the log a tick this limit changed sets (:class:`~filtered_ik.controllers.base.StepReport`,
    the log's ``position_limited`` / ``velocity_limited`` / ``other_limited`` columns):
    ``"position"`` for a limit that keeps the joint positions in bounds, ``"velocity"`` for one
    that bounds the joint speeds, ``"other"`` (the default) for any other kind (acceleration,
    a sum of speeds, the tip's speed, ...). One of :data:`LOGGED_AS`."""

    @abstractmethod
    def bounds(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) on the command u over the next ``dt`` [rad/s or m/s].

        Args:
            q: Current configuration (n,) [rad or m].
            u_prev: Command of the previous tick (n,) [rad/s or m/s] (zeros after a reset).
            dt: Control period [s].
        """

    def constraint(self, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray] | None:
        """Linear rows (G, h) with G u ≤ h on the next command, G (k, n), h (k,) [units of
        G·u]; ``None`` (the default) for a limit that is only a box. Same arguments as
        :meth:`bounds`."""
        return None

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


LOGGED_AS = ("position", "velocity", "other")
"""The values of :attr:`Limit.logged_as`: the log's three limit flags."""


def limit_box(limit: Limit, q: np.ndarray, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``limit.bounds(q, u_prev, dt)`` checked: lo and hi (n,) without NaN, lo ≤ hi, a finite
    point inside (no lo = +inf, no hi = −inf), else one
    :class:`~filtered_ik.errors.InvalidParameterError` naming the limit (a wrong box must not
    become a broadcasting error, a silently ignored NaN or an infinite command)."""
    n = q.shape[0]
    box = limit.bounds(q, u_prev, dt)
    try:
        lo, hi = (np.asarray(b, dtype=float) for b in box)
    except (TypeError, ValueError):
        lo = hi = np.full(0, np.nan)
    if (
        lo.shape != (n,)
        or hi.shape != (n,)
        or not (lo <= hi).all()  # also False where either is NaN
        or (lo == np.inf).any()
        or (hi == -np.inf).any()
    ):
        raise InvalidParameterError(
            f"limit {limit.name!r} ({type(limit).__name__}): bounds() must give (lo, hi), each of shape ({n},), "
            f"no NaN, lo ≤ hi, lo < +inf and hi > −inf (−inf/+inf where a joint is free); got {_describe(box)}"
        )
    return lo, hi


def _describe(box: object) -> str:
    try:
        lo, hi = (np.asarray(b, dtype=float) for b in box)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        return repr(box)[:80]
    return f"lo {lo.tolist()!r:.60}, hi {hi.tolist()!r:.60}"


def combine_bounds(
    limits: Sequence[Limit], q: np.ndarray, u_prev: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Intersection of the boxes of ``limits`` [rad/s or m/s]; earlier limits take priority.

    Where a later limit's box does not meet the box of the earlier ones on some joint (e.g. an
    acceleration limit that cannot stop the joint before its position limit), that joint is
    set to the point of the earlier box nearest to the later one: the earlier limit is kept,
    the later one is violated as little as possible. Put the safety-critical limit first.
    """
    n = q.shape[0]
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    for limit in limits:
        l_k, h_k = limit_box(limit, q, u_prev, dt)
        new_lo = np.maximum(lo, l_k)
        new_hi = np.minimum(hi, h_k)
        empty = new_lo > new_hi
        if empty.any():
            # nearest point of the earlier box [lo, hi] to the later box [l_k, h_k]
            point = np.clip(np.where(l_k > hi, hi, lo), lo, hi)
            point = np.where(h_k < lo, lo, point)
            point = np.where(l_k > hi, hi, point)
            new_lo = np.where(empty, point, new_lo)
            new_hi = np.where(empty, point, new_hi)
        lo, hi = new_lo, new_hi
    return lo, hi


def combine_constraints(
    limits: Sequence[Limit], q: np.ndarray, u_prev: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray] | None:
    """The stacked linear rows (G, h), G u ≤ h, of every limit that has some
    (:meth:`Limit.constraint`), or ``None`` when none has."""
    rows = [c for c in (lim.constraint(q, u_prev, dt) for lim in limits) if c is not None]
    if not rows:
        return None
    n = q.shape[0]
    Gs, hs = [], []
    for g, hh in rows:
        G = np.atleast_2d(np.asarray(g, dtype=float))
        h = np.atleast_1d(np.asarray(hh, dtype=float))
        if G.ndim != 2 or G.shape[1] != n or h.shape != (G.shape[0],):
            raise InvalidParameterError(
                f"a limit's constraint() must give G (k, {n}) and h (k,) for G u ≤ h; got G {G.shape}, h {h.shape}"
            )
        if not np.isfinite(G).all() or np.isnan(h).any() or (h == -np.inf).any():
            raise InvalidParameterError(
                "a limit's constraint() gave a non-finite G, a NaN h or h = −inf (no u meets G u ≤ −inf); "
                "give finite G and h > −inf (+inf for a row that does not bind)"
            )
        Gs.append(G)
        hs.append(h)
    return np.vstack(Gs), np.concatenate(hs)
