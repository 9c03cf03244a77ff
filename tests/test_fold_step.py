"""The fold-step bound (``fold_step`` η, docs/method.md §16): no tick carries a mode more than
η of its way to the reach map's fold, on the second-order model along the mode."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from floor_kernels import compiled_numpy_and_off

from filtered_ik.controllers.filtered import FilteredInverseController
from filtered_ik.estimator import compiled as kernels
from filtered_ik.robot.bundled import BUNDLED_ARMS, load_robot

ELBOW_3R = Path(__file__).resolve().parents[1] / "scripts" / "urdf" / "elbow_3r.urdf"


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(np.asarray(b)).max(), 1e-300))


def _curvature(robot, data, q: np.ndarray, uj: np.ndarray, w: np.ndarray, vj: np.ndarray) -> float:
    """c_j = u_jᵀ diag(w) H[v_j, v_j] from a central difference (ε = 1e-6) of Pinocchio's frame
    Jacobian: the independent oracle of the kernel's frame Hessian."""
    eps = 1e-6
    step = robot.frame_jacobian(data, q + eps * vj) - robot.frame_jacobian(data, q - eps * vj)
    return float(uj @ (w * (step @ vj)[: uj.size])) / (2 * eps)


@pytest.mark.parametrize("arm", sorted(BUNDLED_ARMS))
def test_fold_step_slows_each_mode_toward_its_fold_and_nothing_else(arm):
    """The kernel on generated configurations and commands of every bundled arm (position and
    pose rows, K̃ wide or tall), c_j from a central difference of Pinocchio's frame Jacobian
    (an independent oracle): each mode moving toward its fold (v_jᵀu c_j < 0) faster than
    η σ_j/(|c_j| dt) ends exactly at that speed, every other mode is unchanged, and the
    command moves only along the slowed v_j."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        robot = load_robot(arm)
    rng = np.random.default_rng(len(arm) + 7)
    data = robot.create_data()
    n, dt = robot.dof, 1e-3
    kinds = set()
    for m in (3, 6):
        for _ in range(8):
            q = robot.default_q0 + 0.7 * rng.normal(size=n)
            J = np.ascontiguousarray(robot.frame_jacobian(data, q))
            w = rng.uniform(0.5, 2.0, size=m)
            K = w[:, None] * J[:m]
            U, s, Vt = np.linalg.svd(K, full_matrices=False)
            keep = s > 1e-9 * s[0]
            U, s, Vt = U[:, keep], s[keep], Vt[keep]
            B = K.T @ U  # the kernels' W = K̃ᵀU: v_j = W_j / σ_j
            c = np.array([_curvature(robot, data, q, U[:, j], w, vj) for j, vj in enumerate(Vt)])
            eta = rng.uniform(0.05, 1.0)
            caps = eta * s / (np.abs(c) * dt)
            # each mode's speed 0-3 times its cap, either sign, plus a part off the modes
            u = Vt.T @ (caps * rng.uniform(-3.0, 3.0, size=s.size)) + rng.normal(size=n)
            got = u.copy()
            kernels.fold_step(U, np.ascontiguousarray(B), s * s, J, w, eta / dt, got)
            tol = 1e-9 * np.abs(u).max()
            slowed = []
            for j, vj in enumerate(Vt):
                cap = caps[j]
                toward = (vj @ u) * c[j] < 0.0
                if toward and abs(vj @ u) > cap * (1 + 1e-5):  # clear of the oracle's O(ε²) error
                    slowed.append(j)
                    assert abs(vj @ got - math.copysign(cap, vj @ u)) <= 1e-5 * cap + tol
                elif not toward or abs(vj @ u) < cap * (1 - 1e-5):
                    assert abs(vj @ got - vj @ u) <= tol
                kinds.add((bool(toward), j in slowed))
            rest = got - u - sum(((got - u) @ Vt[j]) * Vt[j] for j in slowed)
            assert np.abs(rest).max() <= tol
    assert {(True, True), (True, False), (False, False)} <= kinds


def _step_out(fold_step: float | None, jit: bool | None = None):
    """The 3R elbow arm's step out of reach with the limits off (the target leaves reach within
    0.1 s): the run's trace and the controller."""
    from filtered_ik.experiments.benchmark import scenarios
    from filtered_ik.experiments.benchmark.loop import run_loop

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sc = scenarios.build(f"{ELBOW_3R}:out-of-reach", None, (("move", 0.1),))
        kw = {} if fold_step is None else {"fold_step": fold_step}
        ctrl = FilteredInverseController(sc.robot, 1e-3, task=sc.task, limits=[], jit=jit, **kw)
        return run_loop(ctrl, sc, 0.0, 0, 0), sc, ctrl


def test_fold_step_keeps_a_step_out_of_reach_from_jumping_across_the_fold():
    """The 3R step-out (docs/method.md §16), limits off: without the bound the arm jumps across
    the elbow's fold and back on consecutive ticks (≥ 3 sign flips of the elbow's command at
    ≥ 50 rad/s within 5 ms as the target leaves reach; measured 324 rad/s, 1.73 flips/s); with
    the default η = 0.5 no such alternation, no more sign flips over the run than half of
    those without it, and no worse accuracy while the target is reachable."""
    from filtered_ik.experiments.benchmark import metrics

    def fast_flips(u: np.ndarray) -> int:
        a, b = u[:-1], u[1:]
        return int(((np.sign(a) != np.sign(b)) & (np.abs(a) > 50.0) & (np.abs(b) > 50.0)).sum())

    runs = {}
    for eta in (None, 0.0):
        tr, sc, ctrl = _step_out(eta)
        runs[eta] = (np.asarray(tr.u), metrics.compute(tr, sc, 1e-3))
        assert ctrl.fold_step == (0.5 if eta is None else None)
    (u_on, m_on), (u_off, m_off) = runs[None], runs[0.0]
    assert fast_flips(u_off) >= 3 and fast_flips(u_on) == 0
    assert m_on["chatter_hz"] <= 0.5 * m_off["chatter_hz"]
    assert m_on["rms_error_m"] <= m_off["rms_error_m"]


def test_fold_step_is_the_same_in_the_fused_tick_and_numpy():
    """The 3R step-out, limits off: the fused tick's command equals the numpy path's to 1e-9
    relative on every tick (of the run's largest, where a tick's own is at rounding level)."""
    (tr_fast, _, fast), (tr_slow, _, slow) = _step_out(None), _step_out(None, jit=False)
    assert fast.backend == "compiled" and slow.backend == "numpy"
    a, b = np.asarray(tr_fast.u), np.asarray(tr_slow.u)
    scale = np.abs(b).max(axis=1) + 1e-9 * np.abs(b).max()
    assert (np.abs(a - b).max(axis=1) <= 1e-9 * scale).all()


@pytest.mark.parametrize("m, n", [(6, 6), (3, 7), (6, 5), (6, 3)])
def test_fold_step_is_the_same_in_the_estimators_compiled_call_and_numpy(m, n):
    """The estimator's own compiled call (a tall K's path, and a wide K outside the controller's
    tick) and its numpy step bound alike: 20 generated ticks with a small η (the bound acts on
    every mode moving toward its fold), commands equal to 1e-9 relative, and the bound moved
    them (they differ from the commands with η = 0)."""
    rng = np.random.default_rng(m * 10 + n)
    dt = 1e-3
    fast, ref, off = compiled_numpy_and_off(m, n, dt)
    moved = 0.0
    for _ in range(20):
        J = rng.normal(size=(6, n))
        w = rng.uniform(0.5, 2.0, size=m)
        K = w[:, None] * J[:m]
        v = rng.normal(size=m)
        fold = (np.ascontiguousarray(J), w, 5.0, False, 0.0, 0.0, np.zeros(n), 1e-4)
        u_fast = fast.update_and_command(K, dt, v, None, fold=fold)
        u_ref = ref.update_and_command(K, dt, v, None, fold=fold)
        u_off = off.update_and_command(K, dt, v, None, fold=(*fold[:7], 0.0))
        assert _relative(u_fast, u_ref) <= 1e-9
        moved = max(moved, _relative(u_ref, u_off))
    assert moved > 1e-3
