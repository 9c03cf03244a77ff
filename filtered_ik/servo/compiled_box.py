"""The servo's per-tick small-vector work in compiled calls (optional: needs numba).

A servo tick around the controller's own tick is a few dozen operations on 3-, 6- and n-vectors:
the twist integrated into the target, the target held within the lead of the tip, the limit box
— position ∩ braking ∩ velocity, then the acceleration window clipped into it — σ_min, the
status and the tick's rows in the log. As numpy calls they cost about as much as the controller
tick itself (each call ~1 µs of overhead); here they are two compiled calls:

* :func:`cartesian_pre` — the command into the target and the feed-forward twist, the
  position lead clamp (the rare orientation clamp is left to the caller: it needs log₃);
* :func:`cartesian_post` — the box, σ_min, the status, the log row and the snapshot row;

and :func:`servo_box` (the box alone, for joint jogs); and, where the controller's own tick is
a compiled kernel (:meth:`~filtered_ik.controllers.base.Controller.compiled_tick`), the whole
tick in one: :func:`servo_tick` — the target update and clamp, the controller's kernel and its
limits' box (called from inside, so numba compiles them in), then the rest of
:func:`cartesian_post`'s work. :func:`kernels` returns them, or
``None`` (no numba, ``FILTERED_IK_JIT=0``, or they cannot compile here): the servo then runs its
numpy path, which gives the same numbers (tests/test_servo_compiled.py).

Row layouts (log: t, q, u, p, p_des, error, rot_error, w, position_limited, velocity_limited,
status — 2n + 13 values; snapshot: the log row, then the tip rotation (9), the target (12), σ_min
whether there is a target and the applied command's seq — 2n + 37) are :mod:`~filtered_ik.servo.session_log`'s.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np

from ..controllers import compiled as controller_kernels
from ..estimator import compiled as jit
from ..estimator.jit_cache import njit_cached
from ..limits.compiled import box_kernel

# -- kernel parameters (the P vector of cartesian_pre) ------------------------------------------
P_DT, P_LEAD, P_LEAD_ANGLE, P_COS_LEAD, P_POSE, P_SKIP = range(6)
P_SIZE = 6
KIND_BASE, KIND_TOOL, KIND_POSE, KIND_CLAMP = 0, 1, 2, 3
"""Command kinds of :func:`cartesian_pre`: a base-frame twist, a tool-frame twist, a pose; and
"clamp only" (the target was already moved, the tip pose is now known)."""
PRE_CLAMPED, PRE_ANGLE, PRE_BAD_Q, PRE_NEED_TIP = 1, 2, 4, 8
"""Bits of :func:`cartesian_pre`'s result: the position was clamped; the orientation lead must
be checked (log₃) by the caller; q is not finite (nothing was done); the lead cannot be
bounded from the previous tick: compute the tip pose and call again with :data:`KIND_CLAMP`."""
STATUS_CODES = 7
"""Status codes counted in the workspace (:class:`~filtered_ik.servo.status.ServoStatus` values)."""
SKIP_MARGIN, SKIP_MARGIN_ANGLE = 1e-9, 1e-6
"""How far inside the lead [m, rad] the bound must keep the target to skip the tip pose."""


def prev_size(n: int) -> int:
    """Values of the previous-tick record of :func:`cartesian_pre`: valid flag, tip position
    (3), tip rotation (9), q (n), reach r (n)."""
    return 13 + 2 * n


class Layout(NamedTuple):
    """Offsets into the servo's one workspace vector W (one argument per kernel call instead of
    eight: numba's per-argument dispatch cost is most of a sub-µs kernel's)."""

    P: int
    target: int
    ff: int
    prev: int
    u: int
    B: int
    sigma: int
    counts: int
    clamped: int
    snaps: int
    box: int
    arena: int
    size: int


BOX_LIMITS = 8
"""Limits of a controller whose box :func:`servo_tick` holds in W (more: the servo keeps the
controller's own tick)."""


def layout(n: int) -> Layout:
    """W for n joints: P (:data:`P_SIZE`), target (12), ff (6), prev (:func:`prev_size`), the
    last command u (n), the box constants B (7 × 2n), the NEAR_SINGULAR threshold (1), the
    ticks spent in each status (:data:`STATUS_CODES`, by code), whether the tick's target
    was clamped (1), the four snapshot rows (4 × (2n + 37), :func:`~filtered_ik.servo.session_log.snap_width`),
    the controller's limits' box for :func:`servo_tick` (1 + :data:`BOX_LIMITS` × (2 + 2n):
    their count L, then codes (L), gains (L), params (L × 2 × n), as
    :class:`~filtered_ik.limits.compiled.FusedBox` holds them) and the sizes of ``const`` and
    ``out`` in the controller's arena (2; :class:`~filtered_ik.controllers.base.CompiledTick`)."""
    P, target, ff, prev = 0, P_SIZE, P_SIZE + 12, P_SIZE + 18
    u = prev + prev_size(n)
    B = u + n
    sigma = B + 14 * n
    counts = sigma + 1
    clamped = counts + STATUS_CODES
    snaps = clamped + 1
    box = snaps + 4 * (2 * n + 37)
    arena = box + 1 + BOX_LIMITS * (2 + 2 * n)
    assert (clamped, snaps, box, arena) == fused_slots(n)  # the kernels' copy of the offsets
    return Layout(P, target, ff, prev, u, B, sigma, counts, clamped, snaps, box, arena, arena + 2)


def fused_slots(n: int) -> tuple[int, int, int, int]:
    """Where W holds the tick's clamped flag, the snapshot rows, the limits' box and the sizes
    of the controller's arena (:func:`layout`'s ``clamped``, ``snaps``, ``box``, ``arena``;
    compiled for the kernels: ``13 + 2n`` is :func:`prev_size`, ``2n + 37`` the snapshot width)."""
    clamped = P_SIZE + 18 + (13 + 2 * n) + n + 14 * n + 1 + STATUS_CODES
    box = clamped + 1 + 4 * (2 * n + 37)
    return clamped, clamped + 1, box, box + 1 + BOX_LIMITS * (2 + 2 * n)


def write_box(W: np.ndarray, n: int, codes: np.ndarray, gains: np.ndarray, params: np.ndarray) -> bool:
    """Copy a :class:`~filtered_ik.limits.compiled.FusedBox`'s arrays into W's box region
    (:func:`layout`); False (nothing written) for more than :data:`BOX_LIMITS` limits."""
    count = codes.shape[0]
    if count > BOX_LIMITS:
        return False
    b = layout(n).box
    W[b] = count
    W[b + 1 : b + 1 + count] = codes
    W[b + 1 + count : b + 1 + 2 * count] = gains
    W[b + 1 + 2 * count : b + 1 + 2 * count + 2 * n * count] = params.ravel()
    return True


REVOLUTE = frozenset(
    ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ",
     "JointModelRevoluteUnaligned", "JointModelRevoluteUnboundedUnaligned")
)  # fmt: skip
"""Pinocchio joint kinds that turn about an axis (the bound of :func:`cartesian_pre` holds)."""


def joint_reach(robot: Any) -> np.ndarray | None:
    """rᵢ [m]: an upper bound of the distance from each joint's axis to the tip, any
    configuration (the lengths of the joint placements after it on the way to the tip, and
    the tip frame's offset: the triangle inequality); 0 for joints off that path. ``None``
    when a joint is not revolute (a prismatic joint changes the distances)."""
    model = robot.model
    n = robot.dof
    if model.nv != n:
        return None
    for j in range(1, model.njoints):
        if model.joints[j].shortname() not in REVOLUTE or model.joints[j].nv != 1:
            return None
    frame = model.frames[robot.tip_frame_id]
    parent = int(frame.parentJoint)
    reach = np.zeros(n)
    below = float(np.linalg.norm(frame.placement.translation))  # tip to the frame's joint
    j = parent
    while j > 0:
        reach[model.joints[j].idx_v] = below
        below += float(np.linalg.norm(model.jointPlacements[j].translation))
        j = int(model.parents[j])
    return reach * (1.0 + 1e-9) + 1e-12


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


_fused_slots = fused_slots
if jit.AVAILABLE:  # pragma: no cover - helpers are compiled before the kernels that call them
    _servo_box = njit_cached(_servo_box, nogil=False)
    _fused_slots = njit_cached(fused_slots, nogil=False)


def cartesian_pre(q: np.ndarray, H: np.ndarray, cmd: np.ndarray, kind: int, W: np.ndarray) -> int:
    """On the workspace W (:func:`layout`): move the target (12,: p then R row-major) by the
    command and write the feed-forward twist (6,, world axes) to ff; hold the target position
    within the lead of the tip ``H`` (4×4), dropping the outward part of the feed-forward.
    ``cmd``: the twist (6,) or the pose (16,). A non-finite measured ``q`` returns
    :data:`PRE_BAD_Q` at once.

    With ``P[P_SKIP]`` and a valid ``prev`` (the tip pose at the previous tick's q, from the
    controller's report; :func:`prev_size`) ``H`` is not read: the tip moved at most
    Σ rᵢ|Δqᵢ| [m] and turned at most Σ|Δqᵢ| [rad] since (revolute joints; rᵢ an upper bound of
    the distance from joint i to the tip), so when the target is that much inside the lead of
    the previous tip it is inside the lead of this one and nothing is clamped — the same result
    as clamping against the tip. Otherwise :data:`PRE_NEED_TIP`."""
    n = q.shape[0]
    P, target, ff, prev = W[:P_SIZE], W[P_SIZE : P_SIZE + 12], W[P_SIZE + 12 : P_SIZE + 18], W[P_SIZE + 18 :]
    for i in range(n):
        if not math.isfinite(q[i]):
            return PRE_BAD_Q
    if kind == KIND_CLAMP:
        pass
    elif kind == KIND_POSE:
        for i in range(3):
            target[i] = cmd[4 * i + 3]
            for j in range(3):
                target[3 + 3 * i + j] = cmd[4 * i + j]
        for i in range(6):
            ff[i] = 0.0
    else:
        if kind == KIND_TOOL:  # rotate both parts into the base axes
            for part in range(2):
                o = 3 * part
                x, y, z = cmd[o], cmd[o + 1], cmd[o + 2]
                for i in range(3):
                    ff[o + i] = H[i, 0] * x + H[i, 1] * y + H[i, 2] * z
        else:
            for i in range(6):
                ff[i] = cmd[i]
        dt = P[P_DT]
        for i in range(3):
            target[i] += dt * ff[i]
        wx, wy, wz = dt * ff[3], dt * ff[4], dt * ff[5]
        if P[P_POSE] != 0.0 and (ff[3] != 0.0 or ff[4] != 0.0 or ff[5] != 0.0):
            # R ← exp₃(dt ω) R (Rodrigues; series below 1e-4 rad)
            th2 = wx * wx + wy * wy + wz * wz
            th = math.sqrt(th2)
            if th < 1e-4:
                sa = 1.0 - th2 / 6.0
                sb = 0.5 - th2 / 24.0
            else:
                sa = math.sin(th) / th
                sb = (1.0 - math.cos(th)) / th2
            E = np.empty((3, 3))
            E[0, 0] = 1.0 - sb * (wy * wy + wz * wz)
            E[1, 1] = 1.0 - sb * (wx * wx + wz * wz)
            E[2, 2] = 1.0 - sb * (wx * wx + wy * wy)
            E[0, 1] = -sa * wz + sb * wx * wy
            E[1, 0] = sa * wz + sb * wx * wy
            E[0, 2] = sa * wy + sb * wx * wz
            E[2, 0] = -sa * wy + sb * wx * wz
            E[1, 2] = -sa * wx + sb * wy * wz
            E[2, 1] = sa * wx + sb * wy * wz
            R = np.empty((3, 3))
            for i in range(3):
                for j in range(3):
                    R[i, j] = target[3 + 3 * i + j]
            for i in range(3):
                for j in range(3):
                    target[3 + 3 * i + j] = E[i, 0] * R[0, j] + E[i, 1] * R[1, j] + E[i, 2] * R[2, j]
    lead = P[P_LEAD]
    if kind != KIND_CLAMP and kind != KIND_TOOL and P[P_SKIP] != 0.0 and prev[0] != 0.0:
        moved = turned = 0.0
        for i in range(n):
            dq = abs(q[i] - prev[13 + i])
            moved += prev[13 + n + i] * dq
            turned += dq
        d0, d1, d2 = target[0] - prev[1], target[1] - prev[2], target[2] - prev[3]
        if math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) + moved > lead - SKIP_MARGIN:
            return PRE_NEED_TIP
        if P[P_POSE] != 0.0:
            tr = 0.0
            for i in range(3):
                for j in range(3):
                    tr += target[3 + 3 * i + j] * prev[4 + 3 * i + j]
            c = 0.5 * (tr - 1.0)
            c = 1.0 if c > 1.0 else (-1.0 if c < -1.0 else c)
            if math.acos(c) + turned > P[P_LEAD_ANGLE] - SKIP_MARGIN_ANGLE:
                return PRE_NEED_TIP
        return 0
    out = 0
    d0, d1, d2 = target[0] - H[0, 3], target[1] - H[1, 3], target[2] - H[2, 3]
    dist = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if dist > lead:
        out |= PRE_CLAMPED
        s = lead / dist
        d0, d1, d2 = d0 * s, d1 * s, d2 * s
        target[0], target[1], target[2] = H[0, 3] + d0, H[1, 3] + d1, H[2, 3] + d2
        outward = (ff[0] * d0 + ff[1] * d1 + ff[2] * d2) / lead
        if outward > 0.0:
            ff[0] -= outward * d0 / lead
            ff[1] -= outward * d1 / lead
            ff[2] -= outward * d2 / lead
    if P[P_POSE] != 0.0:  # tr(R_t R_tipᵀ) = Σ R_t ⊙ R_tip = 1 + 2 cos θ
        tr = 0.0
        for i in range(3):
            for j in range(3):
                tr += target[3 + 3 * i + j] * H[i, j]
        if tr < P[P_COS_LEAD]:
            out |= PRE_ANGLE
    return out


def cartesian_post(
    q: np.ndarray,
    u_ctrl: np.ndarray,
    sv: np.ndarray,
    W: np.ndarray,
    S: np.ndarray,
    slot: int,
    log: np.ndarray,
    row: int,
    tp: np.ndarray,
    tR: np.ndarray,
    t: float,
    error: float,
    rot_error: float,
    w: float,
    report_pl: int,
    report_vl: int,
    clamped: int,
    seq: float,
) -> int:
    """On the workspace W (:func:`layout`): the controller's command ``u_ctrl`` into the box
    (written to W's u, which holds the last command on entry), σ_min of ``sv``, the status
    code, the log row ``row`` of ``log`` (skipped when < 0) and the snapshot row ``S[slot]``
    (with ``seq``, the applied command's, NaN for none); the tip pose (``tp``, ``tR``) and q go
    to W's prev for the next :func:`cartesian_pre`. W's B (7, 2n): bound, a, d, xg, cap,
    [vmax, step], [c]."""
    n = q.shape[0]
    prev0 = P_SIZE + 18
    u0 = prev0 + 13 + 2 * n
    b0 = u0 + n
    target, prev, u = W[P_SIZE : P_SIZE + 12], W[prev0:u0], W[u0:b0]
    B = W[b0 : b0 + 14 * n].reshape((7, 2 * n))
    singular_sigma = W[b0 + 14 * n]
    snap = S[slot]
    u_last = np.empty(n)
    for i in range(n):
        u_last[i] = u[i]
    pl = _servo_box(q, u_last, u_ctrl, B[0], B[6, 0], B[1], B[2], B[3], B[4], B[5, :n], B[5, n:], u)
    pl = 1 if (pl or report_pl) else 0
    sigma = math.inf
    for i in range(sv.shape[0]):
        if sv[i] < sigma:
            sigma = sv[i]
    if pl:
        status = 2  # JOINT_LIMITED
    elif sigma < singular_sigma:
        status = 1  # NEAR_SINGULAR
    elif clamped:
        status = 3  # TARGET_CLAMPED
    else:
        status = 0  # TRACKING
    _fill(snap, t, q, u, tp, tR, target, error, rot_error, w, pl, report_vl, status)
    prev[0] = 1.0
    for i in range(3):
        prev[1 + i] = tp[i]
        for j in range(3):
            prev[4 + 3 * i + j] = tR[i, j]
    for i in range(n):
        prev[13 + i] = q[i]
    snap[2 * n + 34] = sigma
    snap[2 * n + 35] = 1.0
    snap[2 * n + 36] = seq
    W[b0 + 14 * n + 1 + status] += 1.0
    if row >= 0:
        for k in range(2 * n + 13):
            log[row, k] = snap[k]
    return status


def _fill(
    r: np.ndarray,
    t: float,
    q: np.ndarray,
    u: np.ndarray,
    tp: np.ndarray,
    tR: np.ndarray,
    target: np.ndarray,
    error: float,
    rot_error: float,
    w: float,
    pl: int,
    vl: int,
    status: int,
) -> None:
    n = q.shape[0]
    r[0] = t
    for i in range(n):
        r[1 + i] = q[i]
        r[1 + n + i] = u[i]
    o = 1 + 2 * n
    for i in range(3):
        r[o + i] = tp[i]
        r[o + 3 + i] = target[i]
    o += 6
    r[o] = error
    r[o + 1] = rot_error
    r[o + 2] = w
    r[o + 3] = pl
    r[o + 4] = vl
    r[o + 5] = status
    o += 6
    for i in range(3):
        for j in range(3):
            r[o + 3 * i + j] = tR[i, j]
    o += 9
    for k in range(12):
        r[o + k] = target[k]


if jit.AVAILABLE:  # pragma: no cover
    # the servo's kernels keep the GIL (sub-µs work; releasing it would let another thread take
    # it in the middle of a real-time tick, which then waits for that thread)
    _fill = njit_cached(_fill, nogil=False)
    _pre_kernel: Any = njit_cached(cartesian_pre, nogil=False)
    _post_kernel: Any = njit_cached(cartesian_post, nogil=False)
    _box_kernel: Any = _servo_box
else:  # pragma: no cover
    _pre_kernel = _post_kernel = _box_kernel = None


FUSED_BAD_Q, FUSED_ANGLE, FUSED_CONTROLLER, FUSED_LIMITS = -1, -2, -3, -4
"""Results of :func:`servo_tick` other than a status code: q is not finite (nothing done); the
orientation lead must be clamped by the caller (log₃), then the call repeated with the
"target ready" flag; the controller's kernel refused the tick (its Python path says why); the
command left the controller's limits' box (its QP, then :func:`cartesian_post`)."""
FLAG_READY, FLAG_KEEP = 4, 8
"""Bits of :func:`servo_tick`'s ``flags`` above the command kind: the target is already moved
and clamped (W's clamped slot says whether it was); the controller's limits keep the last
command (``u_prev`` is written)."""


def servo_tick(
    J: np.ndarray,
    H: np.ndarray,
    q: np.ndarray,
    cmd: np.ndarray,
    flags: int,
    slot: int,
    row: int,
    t: float,
    seq: float,
    W: np.ndarray,
    state: np.ndarray,
    arena: np.ndarray,
    log: np.ndarray,
) -> int:
    """A whole cartesian servo tick after the controller's forward pass (J, and H the tip pose
    at q, 4×4), as one compiled call: :func:`cartesian_pre` (the command kind is ``flags & 3``),
    the controller's own compiled tick (:data:`filtered_ik.controllers.compiled.tick` on its
    ``state`` and its arena's ``const`` and ``out``, the target and feed-forward of W), its limits' box
    (:data:`filtered_ik.limits.compiled.box_kernel` on W's copy of them, :func:`write_box`; no
    limits: none; the arena's ``u_prev`` and ``adopted`` record written as the controller's own
    tick would) and :func:`cartesian_post` (σ_min from the controller's σ; the snapshot rows are
    W's). Every array is one argument: numba's dispatch costs ~0.2 µs per array.
    Returns the status code, or one of the ``FUSED_*`` results (then the caller finishes the
    tick on the Python path; nothing of the servo's is written but the target). The per-tick
    arguments come first, the arrays fixed for a controller last (the caller keeps them as
    one tuple: :func:`fused_arguments`)."""
    n = q.shape[0]
    lay_clamped, lay_snaps, lay_box, lay_arena = _fused_slots(n)
    c, o = int(W[lay_arena]), int(W[lay_arena + 1])  # the controller's arena: const, out, u_prev, adopted
    const, out = arena[:c], arena[c : c + o]
    u_prev, adopted = arena[c + o : c + o + n], arena[c + o + n : c + o + n + 17]
    if not flags & FLAG_READY:
        code = _pre_kernel(q, H, cmd, flags & 3, W)
        if code & PRE_BAD_Q:
            return FUSED_BAD_Q
        W[lay_clamped] = 1.0 if code & PRE_CLAMPED else 0.0
        if code & PRE_ANGLE:
            return FUSED_ANGLE
    m = int(const[controller_kernels.C_M])
    tp = np.empty(3)
    T = np.empty((3, 3))
    v = np.empty(m)
    for i in range(3):
        tp[i] = W[P_SIZE + i]
        for j in range(3):
            T[i, j] = W[P_SIZE + 3 + 3 * i + j]
    for i in range(m):
        v[i] = W[P_SIZE + 12 + i]
    if controller_kernels.tick(J, H, q, tp, T, v, state, const, out) != controller_kernels.OK:
        return FUSED_CONTROLLER
    u = out[:n]
    count = int(W[lay_box])
    if count > 0:
        b = lay_box + 1
        codes = W[b : b + count]
        gains = W[b + count : b + 2 * count]
        params = W[b + 2 * count : b + 2 * count + 2 * n * count].reshape((count, 2, n))
        lo = np.empty(n)
        hi = np.empty(n)
        if box_kernel(q, u_prev, W[P_DT], u, codes, params, gains, lo, hi) != 0:
            return FUSED_LIMITS
        if flags & FLAG_KEEP:
            for i in range(n):
                u_prev[i] = u[i]
    adopted[0] = 1.0  # the controller's report: this tick, made from out when read
    for i in range(4):
        for j in range(4):
            adopted[1 + 4 * i + j] = H[i, j]
    at_sigma = controller_kernels.kernel_layout(m, n)[2]
    sv = out[at_sigma : at_sigma + min(m, n)]
    clamped = 1 if W[lay_clamped] != 0.0 else 0
    S = W[lay_snaps : lay_snaps + 4 * (2 * n + 37)].reshape((4, 2 * n + 37))
    return _post_kernel(
        q, u, sv, W, S, slot, log, row, H[:3, 3], H[:3, :3], t, out[n], out[n + 1], out[n + 2], False, False,
        clamped, seq,
    )  # fmt: skip


def fused_arguments(W: np.ndarray, ctick: Any, log: np.ndarray) -> tuple[np.ndarray, ...]:
    """The arguments of :func:`servo_tick` fixed for one controller (``ctick``: its
    :class:`~filtered_ik.controllers.base.CompiledTick`), in order; writes the sizes of its
    arena into W."""
    at = layout(ctick.u_prev.shape[0]).arena
    W[at : at + 2] = ctick.sizes
    return (W, ctick.state, ctick.arena, log)


if jit.AVAILABLE and controller_kernels.tick is not None and box_kernel is not None:  # pragma: no cover
    _fused_kernel: Any = njit_cached(servo_tick, nogil=False)  # the GIL stays with the real-time thread
else:  # pragma: no cover
    _fused_kernel = None


def _hold_and_step(q: np.ndarray, held: np.ndarray, u: np.ndarray, dt: float) -> None:
    """The ideal arm's lock-step period: held ← u, q ← q + dt·u."""
    for i in range(q.shape[0]):
        held[i] = u[i]
        q[i] += dt * u[i]


def _hold_and_step_numpy(q: np.ndarray, held: np.ndarray, u: np.ndarray, dt: float) -> None:
    held[:] = u
    q += dt * held


def entry_point(dispatcher: Any, args: tuple[Any, ...]) -> Callable[..., int] | None:
    """The compiled entry of a numba ``dispatcher`` for exactly the types of ``args`` (already
    compiled), or None. Calling it skips the dispatcher's per-call typing of every argument
    (1.7 of the fused tick's 3.5 µs call overhead for its 13 arguments, measured idle); the
    caller must pass arguments of those types only (the fused tick checks the two vectors'
    contiguity, the only thing about them that can change)."""
    try:
        sig = tuple(dispatcher.typeof_pyval(a) for a in args)
        compiled = dispatcher.overloads.get(sig)
    except Exception:  # not a numba dispatcher, or an API that moved: the dispatcher itself
        return None
    entry = getattr(compiled, "entry_point", None)
    return entry if callable(entry) else None


hold_and_step: Callable[[np.ndarray, np.ndarray, np.ndarray, float], None] = _hold_and_step_numpy
"""The ideal arm's lock-step period (compiled where numba is, else numpy: the same numbers)."""
if jit.AVAILABLE:  # pragma: no cover
    try:
        _compiled_step = njit_cached(_hold_and_step, nogil=False)  # sub-µs: keep the GIL
        _compiled_step(np.zeros(2), np.zeros(2), np.zeros(2), 1.0)
        hold_and_step = _compiled_step
    except Exception:
        pass


class Kernels(NamedTuple):
    """The compiled calls (see the module docstring)."""

    pre: Callable[..., int]
    post: Callable[..., int]
    box: Callable[..., int]
    fused: Callable[..., int] | None = None
    """:func:`servo_tick` (compiled at its first call, for the controller's argument types)."""


def kernels(n: int) -> Kernels | None:
    """The compiled kernels, loaded/compiled now for n joints, or ``None``. (Called directly:
    a Ctrl-C inside these sub-µs calls is left to arrive after them.)"""
    if _pre_kernel is None or _post_kernel is None or _box_kernel is None:
        return None
    z, z2 = np.zeros(n), np.ones(2 * n)
    H, W = np.eye(4), np.zeros(layout(n).size)
    try:
        _box_kernel(z, z, z, z2, 1.0, z2, z2, z2, z2, np.ones(n), np.ones(n), np.zeros(n))
        _pre_kernel(z, H, np.zeros(6), KIND_BASE, W)
        _pre_kernel(z, H, np.eye(4).ravel(), KIND_POSE, W)
        _post_kernel(
            z, z, np.ones(3), W, np.zeros((4, 2 * n + 37)), 0, np.zeros((2, 2 * n + 13)), 0, H[:3, 3], H[:3, :3],
            0.0, 0.0, 0.0, 0.0, False, False, 0, 0.0,
        )  # fmt: skip
    except KeyboardInterrupt:
        raise
    except Exception as exc:
        import warnings

        from ..errors import CompiledPathWarning

        warnings.warn(
            f"compiled servo kernels unavailable ({type(exc).__name__}); using numpy", CompiledPathWarning, 2
        )
        return None
    return Kernels(_pre_kernel, _post_kernel, _box_kernel, _fused_kernel)


def servo_box(n: int) -> Callable[..., int] | None:
    """The compiled box kernel alone, loaded/compiled now for n joints, or ``None``."""
    k = kernels(n)
    return None if k is None else k.box
