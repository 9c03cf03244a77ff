"""What every controller shares: the Cartesian law (8), the null-space term (9) and joint limits.

A controller is built with a robot, a fixed control period ``dt``, a task
(:mod:`filtered_ik.tasks`) and gains, is reset with ``reset(q0)`` and then called once per
tick with ``step(q, p_des, v_des)``; it returns the joint-velocity command u [rad/s or m/s] to
apply over the next ``dt``. :meth:`Controller.tick` does the same on validated input and
returns a :class:`StepReport` (the command and what the tick measured). Subclasses supply the
generalised inverse (:meth:`Controller._inverse_and_command`).
"""

from __future__ import annotations

import math
import threading
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Generic, NamedTuple, TypeVar, overload

import numpy as np
import pinocchio as pin

from ..errors import ConcurrentUseError, InvalidParameterError, NonFiniteError, ShapeError
from ..limits import (
    LOGGED_AS,
    Limit,
    LimitStatus,
    PositionLimit,
    VelocityLimit,
    combine_bounds,
    combine_constraints,
    enforce,
)
from ..limits.compiled import FusedBox, fused_box, limit_bit
from ..limits.enforcement import warm_up_qp
from ..linalg import add_null_space
from ..robot.model import Robot
from ..settings import profile_for
from ..tasks import Task, as_task, builtin_kernel_applies
from ..validation import as_real_array, control_period, non_negative, positive

_T = TypeVar("_T")
_C = TypeVar("_C", bound=type)
_frame_jacobian = pin.computeFrameJacobian
_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class Forwarded(Generic[_T]):
    """A read-only attribute that reads the attribute of the same name of ``self.<owner>``
    (e.g. a controller's ``position`` is its ``report.position``)."""

    def __init__(self, owner: str, doc: str) -> None:
        self.owner = owner
        self.name = ""
        self.__doc__ = doc

    def __set_name__(self, cls: type, name: str) -> None:
        self.name = name

    @overload
    def __get__(self, obj: None, cls: type | None = None) -> Forwarded[_T]: ...
    @overload
    def __get__(self, obj: object, cls: type | None = None) -> _T: ...
    def __get__(self, obj: object, cls: type | None = None) -> Any:
        if obj is None:
            return self
        return getattr(getattr(obj, self.owner), self.name)

    def __set__(self, obj: object, value: object) -> None:
        raise AttributeError(f"{self.name} is read-only (it is {self.owner}.{self.name})")


def kernel_gain(name: str, slot: str, what: str, unit: str, doc: str) -> Any:
    """A property for a positive gain the compiled tick holds among its constants (``slot``: its
    index name in :mod:`~filtered_ik.controllers.compiled`): checked on every assignment and
    written into the constants too, so a gain set after building is the gain used on both code
    paths. Stored as ``_<name>``."""
    attr = "_" + name

    def get(self: Controller) -> float:
        return float(getattr(self, attr))

    def put(self: Controller, value: float) -> None:
        setattr(self, attr, positive(value, what, unit))
        self._set_kernel_constant(slot, getattr(self, attr))

    return property(get, put, doc=doc)


class FixedOnceBuilt:
    """A constructor option that the controller's tick holds from its construction on (the
    compiled tick's constants, the estimator's law): set once in ``__init__``, refused after, so
    that a later assignment never changes the command on one code path only."""

    def __set_name__(self, cls: type, name: str) -> None:
        self.name = name
        self.slot = "_" + name

    def __get__(self, obj: object, cls: type | None = None) -> Any:
        if obj is None:
            return self
        return getattr(obj, self.slot)

    def __set__(self, obj: object, value: object) -> None:
        if hasattr(obj, self.slot):
            raise InvalidParameterError(
                f"{self.name} is fixed once a {type(obj).__name__} is built (its tick holds it); "
                f"build a new {type(obj).__name__}(robot, ..., {self.name}={value!r}) instead"
            )
        setattr(obj, self.slot, value)


def fixed_once_built(*names: str) -> Callable[[_C], _C]:
    """Class decorator: each of ``names`` becomes a :class:`FixedOnceBuilt` option of the class
    (one line for a controller's list of them)."""

    def install(cls: _C) -> _C:
        for name in names:
            option = FixedOnceBuilt()
            option.__set_name__(cls, name)
            setattr(cls, name, option)
        return cls

    return install


class StepReport(NamedTuple):
    """What one control tick commanded and measured.

    Attributes:
        u: Joint-velocity command (n,) [rad/s or m/s] for the next dt.
        position: Tip position (3,) at the tick's q, world frame [m].
        position_error: ‖p_d − p‖ [m].
        rotation_error: Angle of log₃(R_d Rᵀ) [rad] (0 for position tasks).
        manipulability: w = sqrt(det(K Kᵀ)) = Π σ_i of the task Jacobian (Eq. 11).
        rotation: Tip orientation (3, 3) at the tick's q for pose tasks, else ``None``.
        position_limited: A position-type limit changed the command
            (:attr:`Limit.logged_as <filtered_ik.limits.Limit.logged_as>` ``"position"``:
            :class:`~filtered_ik.limits.PositionLimit` and a user's position-type kind).
        velocity_limited: A velocity-type limit changed the command (``"velocity"``:
            :class:`~filtered_ik.limits.VelocityLimit`, ...).
        other_limited: Any other limit changed the command (``"other"``: an
            :class:`~filtered_ik.limits.AccelerationLimit`, a user's kind by default).

    Immutable (a named tuple: cheaper to build than a frozen dataclass, which matters at one
    report per tick).
    """

    u: np.ndarray
    position: np.ndarray
    position_error: float
    rotation_error: float
    manipulability: float
    rotation: np.ndarray | None = None
    position_limited: bool = False
    velocity_limited: bool = False
    other_limited: bool = False


class CompiledTick(NamedTuple):
    """A controller's compiled tick as its parts (:meth:`Controller.compiled_tick`), for a caller
    that runs it inside a compiled call of its own (the servo,
    :mod:`filtered_ik.servo.compiled_box`): the kernel of :mod:`~filtered_ik.controllers.compiled`
    with the controller's own arrays (they persist across ticks and resets), its limits' compiled
    box, and the Pinocchio workspace its forward pass runs in.

    Attributes:
        kernel: :data:`filtered_ik.controllers.compiled.tick`.
        state, const, out: The kernel's per-controller arrays.
        sigma: σ of each tick's K, descending (a view of ``out``).
        box: The limits' :class:`~filtered_ik.limits.compiled.FusedBox` (``None``: no limits).
        u_prev: The last command, for the acceleration limit (written by the caller after a
            tick whose command the box left free, when ``keep_u_prev``).
        keep_u_prev: The limits need the last command.
        model, data, frame: ``pinocchio.computeFrameJacobian(model, data, q, frame,
            LOCAL_WORLD_ALIGNED)`` is the tick's Jacobian; it updates ``tip``.
        tip: The tip frame's placement in ``data`` (a reference: each forward pass updates it).
        adopted: [flag, H (16)]: the caller writes 1 and the tick's tip pose (4×4, row-major)
            after a tick whose command the box left free; :attr:`Controller.report` is then
            made from the kernel's buffer when read.
        arena: ``const``, ``out``, ``u_prev`` and ``adopted`` in that order, one array (they
            are views of it): one argument for a compiled caller.
        sizes: Lengths of ``const`` and ``out`` in the arena.
    """

    kernel: Any
    state: np.ndarray
    const: np.ndarray
    out: np.ndarray
    sigma: np.ndarray
    box: FusedBox | None
    u_prev: np.ndarray
    keep_u_prev: bool
    model: Any
    data: Any
    frame: int
    tip: Any
    adopted: np.ndarray
    arena: np.ndarray
    sizes: tuple[int, int]


class Controller(ABC):
    """Base class of the kinematic controllers.

    Args:
        robot: The arm.
        dt: Control period [s].
        task: ``"position"`` (m = 3, the paper's), ``"pose"`` (m = 6), or a
            :class:`~filtered_ik.tasks.Task`.
        lam: Cartesian gain λ of Eq. (8) [1/s]; default the robot's profile
            (:mod:`filtered_ik.settings`: 5).
        posture_gain: Gain k₀ of the null-space posture pull q̇₀ = k₀ (q_rest − q) used for
            redundant arms (n > m) in Eq. (9) [1/s]; 0 disables it; default the profile's (1).
        rest: Rest configuration of the posture pull [rad or m]; default ``robot.default_q0``.
        position_limits: Enforce the URDF position limits (:class:`~filtered_ik.limits.PositionLimit`);
            ``None`` (default): the robot's profile (:func:`~filtered_ik.settings.profile_for`:
            on for every arm but the paper's Zebra).
        velocity_limits: Enforce the URDF velocity limits (:class:`~filtered_ik.limits.VelocityLimit`);
            ``None``: as ``position_limits``.
        limits: The limit objects to enforce (:mod:`filtered_ik.limits`), instead of the two
            booleans; ``[]`` for none. Limits keep the task where they can, using the
            redundancy, and degrade it by least squares where they cannot
            (:func:`~filtered_ik.limits.enforce`).
        limit_damping: μ of the limit QP [SI, σ² units] (:func:`~filtered_ik.limits.enforce`):
            the task is kept in the least-squares sense with μ‖u − u_ref‖² added, so that
            directions with σ² ≲ μ are not re-inverted (exact task keeping re-inverts the
            Jacobian of the free joints and chatters near singularities); 0 keeps the task
            exactly where feasible and scales it along its direction where not.

    :attr:`report` is the :class:`StepReport` of the last tick; ``position``,
    ``position_error``, ``rotation_error`` and ``manipulability`` read from it.

    Not thread-safe: a controller holds per-tick state (Θ, these attributes, a Pinocchio
    workspace). Use one controller per thread; :meth:`step` raises
    :class:`~filtered_ik.errors.ConcurrentUseError` when it is entered from a second thread
    while running (a cheap non-blocking lock; :meth:`step_unchecked` does not check).
    """

    name: ClassVar[str] = "controller"

    def __init__(
        self,
        robot: Robot,
        dt: float = 1e-3,
        *,
        task: str | Task = "position",
        lam: float | None = None,
        posture_gain: float | None = None,
        rest: np.ndarray | None = None,
        position_limits: bool | None = None,
        velocity_limits: bool | None = None,
        limits: Sequence[Limit] | None = None,
        limit_damping: float | None = None,
    ) -> None:
        self.robot = robot
        self.profile = profile = profile_for(robot)
        """The default settings this controller started from (:mod:`filtered_ik.settings`)."""
        lam = profile.lam if lam is None else lam
        posture_gain = profile.posture_gain if posture_gain is None else posture_gain
        limit_damping = profile.limit_damping if limit_damping is None else limit_damping
        self._dt = control_period(dt)  # the one rule (1 µs … 1 s), as the CLI
        self.task_space = as_task(task)
        self.task = self.task_space.name
        self.m = self.task_space.m
        self.n = robot.dof
        robot.check_task(self.task_space, stacklevel=3)  # warns when m > n (e.g. a pose task on < 6 joints)
        if not builtin_kernel_applies(self.task_space):
            _check_task_rows(self.task_space, robot)
        self._kernel: Any = None  # the compiled tick, see _use_kernel
        self.lam = lam
        self.posture_gain = posture_gain
        self.rest = robot.default_q0.copy() if rest is None else rest
        self.limits = _resolve_limits(robot, limits, position_limits, velocity_limits, profile.limits)
        """The :class:`~filtered_ik.limits.Limit` objects enforced on every command."""
        self.position_limits = any(isinstance(lim, PositionLimit) for lim in self.limits)
        self.velocity_limits = any(isinstance(lim, VelocityLimit) for lim in self.limits)
        self.limit_status = LimitStatus.FREE
        """How the limits treated the last command (:class:`~filtered_ik.limits.LimitStatus`)."""
        self.task_scale = 1.0
        """Task scale s of the last command (< 1 where the limits could not keep the task)."""
        self.limited_by: tuple[str, ...] = ()
        """Names (:attr:`Limit.name`) of the limits that changed the last command."""
        self._u_prev = np.zeros(self.n)
        self._box = fused_box(self.limits, self.n)  # compiled box of built-in limits, or None
        if self.limits:  # the limits' QP compiled now, not inside the first tick that needs it
            warm_up_qp(self.n)
        # the previous command matters to acceleration limits and to user-defined kinds
        self._keep_u_prev = any(not isinstance(lim, (PositionLimit, VelocityLimit)) for lim in self.limits)
        self.limit_damping = non_negative(limit_damping, "limit_damping (μ)", "σ² units")
        self._data = robot.create_data()
        self._busy = threading.Lock()  # held during step(): concurrent use raises ConcurrentUseError
        self._has_continuous = bool(robot.continuous.any())
        self._any_limits = bool(self.limits)
        self._tip = robot.tip_frame_id
        self.error = np.zeros(self.m)
        """Task error e of the last tick (m,) [m, rad]: [p_d − p] or [p_d − p; log₃(R_d Rᵀ)]."""
        self._handed_out = False  # compiled_tick() gave the kernel's parts to a caller
        self._adopted = np.zeros(17)  # [a caller's compiled tick is the last one, its tip pose 4×4]
        self.report = StepReport(np.zeros(self.n), np.zeros(3), 0.0, 0.0, 0.0)

    @property
    def dt(self) -> float:
        """Control period [s], fixed once built (the filtered inverse's compiled step holds Γ·dt,
        the limits' boxes assume it): build a new controller for another period."""
        return self._dt

    @dt.setter
    def dt(self, value: float) -> None:
        raise InvalidParameterError(
            f"dt is fixed once a controller is built (it is {self._dt:g} s); build a new "
            f"{type(self).__name__}(robot, dt={value!r}, ...) for another control period"
        )

    # -- the common gains: set at any time, they take effect on both code paths ---------------
    lam = kernel_gain("lam", "C_LAM", "lam (Cartesian gain λ)", "1/s", "Cartesian gain λ of Eq. (8) [1/s].")

    @property
    def posture_gain(self) -> float:
        """Null-space posture gain k₀ of Eq. (9) [1/s] (0: no posture term)."""
        return self._posture_gain

    @posture_gain.setter
    def posture_gain(self, value: float) -> None:
        self._posture_gain = non_negative(value, "posture_gain (k₀)", "1/s")
        self._use_null_space = self.n > self.m and self._posture_gain > 0.0
        self._set_kernel_constant("C_K0", self._posture_gain)
        self._set_kernel_constant("C_USE_Z", float(self._use_null_space))

    @property
    def rest(self) -> np.ndarray:
        """Rest configuration q_rest of the posture pull [rad or m] (a copy: set it to change it)."""
        return self._rest.copy()

    @rest.setter
    def rest(self, value: np.ndarray) -> None:
        self._rest = self.robot.check_configuration(value, what="rest").copy()
        if self._kernel is not None:
            from . import compiled

            self._const[compiled.C_REST : compiled.C_REST + self.n] = self._rest

    def _set_kernel_constant(self, slot: str, value: float) -> None:
        """Write a gain into the compiled tick's constants (``slot``: its index name in
        :mod:`~filtered_ik.controllers.compiled`), so that both paths use the value set."""
        if self._kernel is not None:
            from . import compiled

            self._const[getattr(compiled, slot)] = value

    # -- compiled tick (filtered_ik.controllers.compiled) ---------------------------------------
    def _use_kernel(
        self,
        kernel: Any,
        state: np.ndarray,
        h: float,
        law: float,
        modified: float,
        kind: float = 0.0,
        extra: np.ndarray | None = None,
    ) -> bool:
        """Run :meth:`step` / :meth:`tick` through a compiled ``kernel`` of
        :mod:`~filtered_ik.controllers.compiled` (``state``: its per-controller array; ``h``,
        ``law``, ``modified``, ``kind``: its law constants; ``extra``: constants appended after
        the wrap flags). Loads or compiles it now; returns False (the Python path stays) where
        that fails."""
        from . import compiled

        if not builtin_kernel_applies(self.task_space):  # a user's task: its own rows and error
            return False
        n, m = self.n, self.m
        tail = np.zeros(0) if extra is None else np.asarray(extra, dtype=float)
        const = np.zeros(compiled.C_REST + 2 * n + tail.size)
        const[compiled.C_REST + 2 * n :] = tail
        const[: compiled.C_REST] = (
            self.lam,
            self.posture_gain,
            h,
            law,
            float(self._use_null_space),
            modified,
            m,
            kind,
        )
        const[compiled.C_REST : compiled.C_REST + n] = self.rest
        const[compiled.C_REST + n : compiled.C_REST + 2 * n] = self.robot.continuous
        buf = compiled.TickBuffer.allocate(m, n)
        J = self.robot.frame_jacobian(self.robot.create_data(), self.robot.default_q0)  # its layout
        if not compiled.load(kernel, m, J, state, kind, tail.size):
            return False
        # const, out, the last command and the adopted record in one arena (views of it): a caller
        # fusing this tick into its own compiled call passes one array (compiled_tick)
        sizes = (const.size, buf.out.size)
        arena = np.concatenate((const, buf.out, self._u_prev, self._adopted))
        self._kernel, self._kstate, self._arena, self._arena_sizes = kernel, state, arena, sizes
        self._bind_arena()
        self._buf.error[...] = self.error
        self.error = self._buf.error  # the kernel writes e here; the Python path too
        self._model = self.robot.model
        self._direct_q = self._model.nq == self._model.nv  # q is Pinocchio's q: call it directly
        self._tip_pose = self._data.oMf[self._tip]  # a reference into data: updated by each forward pass
        self._eye3 = np.eye(3)
        self._zero3 = np.zeros(3)
        return True

    # -- copies and pickles: the lock is per object, the buffers' views are re-made -----------
    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        if "_arena" in state:  # views of the arena: made again from it
            for name in ("_const", "_out", "_u_prev", "_adopted", "_buf"):
                state.pop(name, None)
        state.pop("_busy", None)
        state.pop("_tip_pose", None)  # a reference into the Pinocchio workspace
        state.pop("_box", None)  # a compiled closure: made again from the limits
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._busy = threading.Lock()
        self._box = fused_box(self.limits, self.n)
        if self._kernel is not None:
            self._rebind()

    def _rebind(self) -> None:
        """Re-make the views into the compiled tick's buffer (a copy has its own buffer)."""
        self._bind_arena()
        self.error = self._buf.error
        self._tip_pose = self._data.oMf[self._tip]

    def _bind_arena(self) -> None:
        """const, out (and its named views), the last command and the adopted record as views of
        the arena: [const, out, u_prev (n), adopted (17)]."""
        from . import compiled

        c, o = self._arena_sizes
        arena, n = self._arena, self.n
        self._const, self._out = arena[:c], arena[c : c + o]
        self._u_prev, self._adopted = arena[c + o : c + o + n], arena[c + o + n :]
        self._buf = compiled.TickBuffer.views(self._out, self.m, self.n)

    @property
    def backend(self) -> str:
        """``"compiled"`` where each tick after Pinocchio's forward pass is one numba call
        (:mod:`~filtered_ik.controllers.compiled`), else ``"numpy"``."""
        return "compiled" if self._kernel is not None else "numpy"

    def _fast_tick(self, q: Any, tp: Any, T: Any, v_des: Any) -> StepReport | None:
        """One compiled tick; ``None`` when the input needs the validated Python path (not
        float64 arrays, or a bad value: that path then raises the specific error)."""
        try:
            if self._direct_q:  # as Robot.frame_jacobian, without its Python frame
                J = _frame_jacobian(self._model, self._data, q, self._tip, _LWA)
            else:
                J = self.robot.frame_jacobian(self._data, q)
            H = self._tip_pose.homogeneous  # fresh 4×4: p and R are views of it
            status = self._kernel(J, H, q, tp, T, v_des, self._kstate, self._const, self._out)
        except SystemError as exc:  # Ctrl-C inside numba arrives wrapped
            from ..estimator.compiled import reraise_interrupt

            reraise_interrupt(exc)
        except (TypeError, ValueError, RuntimeError):  # other dtypes, layouts or shapes
            if type(q) is np.ndarray and q.ndim == 1 and not q.flags.c_contiguous:
                # a column slice: one copy here, not a second compiled specialisation of every
                # kernel (checked only when the kernel refused it: a flags lookup costs a tick)
                return self._fast_tick(np.ascontiguousarray(q), tp, T, v_des)
            return None
        if status:
            if status == 2:
                raise self._non_finite(q)
            return None
        # limit_compiled_tick's work, inline: the public step's hot path (a method call and
        # the report setter cost ~1 µs a tick in Python)
        buf = self._buf
        u = buf.u.copy()
        perr, rerr, w = buf.norms.tolist()
        R = H[:3, :3] if self.m == 6 else None
        if self._any_limits:
            u, pl, vl, ol = self._limited(q, u, J)
            report = StepReport(u, H[:3, 3], perr, rerr, w, R, pl, vl, ol)
        else:
            report = StepReport(u, H[:3, 3], perr, rerr, w, R)
        self._report = report
        if self._handed_out:  # a caller's fused tick may have marked its own record as the last
            self._adopted[0] = 0.0
        return report

    def limit_compiled_tick(self, q: np.ndarray, J: np.ndarray, H: np.ndarray) -> StepReport:
        """The end of a compiled tick that succeeded (the kernel's buffer holds its command):
        the limits (:meth:`_limited`), then the :class:`StepReport` (kept as :attr:`report`).
        ``J`` and ``H``: the tick's frame Jacobian and tip pose (4×4) at ``q``."""
        buf = self._buf
        u = buf.u.copy()
        perr, rerr, w = buf.norms.tolist()
        pl = vl = ol = False
        if self._any_limits:
            u, pl, vl, ol = self._limited(q, u, J)
        R = H[:3, :3] if self.m == 6 else None
        self.report = report = StepReport(u, H[:3, 3], perr, rerr, w, R, pl, vl, ol)
        return report

    def compiled_tick(self) -> CompiledTick | None:
        """This controller's compiled tick as its parts (:class:`CompiledTick`), or ``None``
        where a tick is not the compiled kernel plus the compiled box (the numpy path, a user's
        task or limit kind, or a Pinocchio q of another size than the joints'). A caller
        running them must end each tick by writing ``adopted`` (the box left the command free;
        after a tick that was limited, also :meth:`adopt_compiled_tick`) or with
        :meth:`limit_compiled_tick` (the box did not leave it free)."""
        if self._kernel is None or not self._direct_q or (self._any_limits and self._box is None):
            return None
        self._handed_out = True
        return CompiledTick(
            self._kernel, self._kstate, self._const, self._out, self._buf.sigma,
            self._box if self._any_limits else None, self._u_prev, self._keep_u_prev, self._model, self._data,
            self._tip, self._tip_pose, self._adopted, self._arena, self._arena_sizes,
        )  # fmt: skip

    def adopt_compiled_tick(self) -> None:
        """After a tick run through :meth:`compiled_tick`'s parts whose command the limits' box
        left free, where the tick before it was not (:meth:`limit_compiled_tick`): the limit
        status back to free."""
        self.limit_status, self.task_scale, self.limited_by = LimitStatus.FREE, 1.0, ()

    # -- public API ------------------------------------------------------------------------------
    #: Constructor options whose value lives under another attribute name (option → attribute).
    config_attributes: ClassVar[dict[str, str]] = {}

    def config(self) -> dict[str, Any]:
        """The settings that determine this controller's commands, JSON-safe (stored in every
        log's ``meta["config"]``): the common ones (dt [s], lam and posture_gain [1/s], task,
        limits, μ, which code path runs the tick) and every keyword option of the subclass's
        constructor, read from the attribute of the same name (or :attr:`config_attributes`).
        A subclass adds nothing by hand: a new gain is recorded by being an attribute."""
        out: dict[str, Any] = {
            "controller": self.name,
            "task": self.task,
            "dt": self.dt,
            "lam": self.lam,
            "posture_gain": self.posture_gain,
            "rest": self.rest.tolist(),
            "position_limits": self.position_limits,
            "velocity_limits": self.velocity_limits,
            "limits": [repr(lim) for lim in self.limits],
            "limit_damping": self.limit_damping,
            "path": self.backend,  # "compiled" (numba) or "numpy": recorded, decided in one place
        }
        missing = object()
        for option in controller_options(type(self)):
            attribute = self.config_attributes.get(option, option)
            value = getattr(self, attribute, missing)
            if value is missing:  # a contributor's gain that config() cannot read: say how to fix it
                raise InvalidParameterError(
                    f"{type(self).__name__}.config() cannot record the constructor option {option!r}: store it "
                    f"as self.{option} in __init__, or name its attribute in config_attributes"
                )
            out[option] = _json_value(value)
        return out

    def reset(self, q0: np.ndarray | None = None) -> None:
        """Reset internal state (e.g. Θ) before a new run starting at ``q0`` [rad or m]."""
        if q0 is not None:
            self.robot.check_configuration(q0, what="q0", check_limits=self.position_limits)
        if self._kernel is not None:  # the factorisation's warm start: runs repeat bit for bit
            self._buf.warm_start[...] = np.eye(self.m)
        self._u_prev[:] = 0.0  # in place: compiled_tick() hands out this array
        self._reset_state()

    def _reset_state(self) -> None:  # noqa: B027 - optional hook
        """Subclasses with internal state reset it here."""

    def _save_state(self) -> Any:
        """A copy of the state a tick changes (e.g. Θ), restored by :meth:`_restore_state` when
        the tick is refused (non-finite command), so that a refused call changes nothing;
        ``None`` for stateless controllers."""
        return None

    def _restore_state(self, saved: Any) -> None:  # noqa: B027 - optional hook
        """Put back what :meth:`_save_state` returned."""

    def step(self, q: np.ndarray, p_des: object, v_des: object) -> np.ndarray:
        """One control tick: the joint-velocity command u [rad/s] to apply over ``dt``.

        Args:
            q: Current joint configuration (n,) [rad or m].
            p_des: Desired tip position (3,) [m] for position tasks; for pose tasks a
                ``pinocchio.SE3`` or a 4×4 homogeneous matrix (world frame, [m]).
            v_des: Feed-forward velocity: ṗ_d (3,) [m/s], or the twist [ṗ_d; ω_d] (6,)
                [m/s, rad/s] in world axes for pose tasks.
        """
        if not self._busy.acquire(False):  # not thread-safe: detect, don't corrupt Θ
            raise ConcurrentUseError(
                f"{self.name} controller stepped from two threads at once; use one per thread"
            )
        try:
            if self._kernel is not None:  # input checked inside the compiled tick
                if self.m == 3:
                    report = self._fast_tick(q, p_des, self._eye3, v_des)
                elif isinstance(p_des, pin.SE3):
                    report = self._fast_tick(q, self._zero3, p_des.homogeneous, v_des)
                elif type(p_des) is np.ndarray and p_des.shape == (4, 4):
                    report = self._fast_tick(q, self._zero3, p_des, v_des)
                else:  # anything else: the validated path says what is wrong with it
                    report = None
                if report is not None:
                    return report.u
            q = as_real_array(q, "q")  # True, '1e5', complex: refused, not converted
            if q.shape != (self.n,):
                raise ShapeError(f"q must have shape ({self.n},), got {q.shape}")
            v_des = as_real_array(v_des, "v_des")
            if v_des.shape != (self.m,):
                raise ShapeError(f"v_des must have shape ({self.m},) for the {self.task} task, got {v_des.shape}")
            position, rotation = self.task_space.target(p_des)
            if not (np.isfinite(q).all() and np.isfinite(v_des).all()):
                raise NonFiniteError("q and v_des must be finite (no NaN or inf)")
            return self.tick(q, position, rotation, v_des).u
        finally:
            self._busy.release()

    def step_unchecked(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray
    ) -> np.ndarray:
        """:meth:`step` without input validation (finite arrays of the right shape assumed)."""
        return self.tick(q, position, rotation, v_des).u

    def tick(
        self, q: np.ndarray, position: np.ndarray, rotation: np.ndarray | None, v_des: np.ndarray
    ) -> StepReport:
        """One control tick on validated input (as :meth:`step` checks it): target position
        (3,) [m] and rotation (3, 3) (``None`` for position tasks), feed-forward ``v_des``.

        One forward pass gives J and the tip pose; the task error and v = v_des + λe (8) feed
        the subclass's inverse (:meth:`_command`), then the limits. Returns the
        :class:`StepReport`, also kept as :attr:`report`.
        """
        if self._kernel is not None and (rotation is not None or self.m == 3):
            report = self._fast_tick(q, position, self._eye3 if rotation is None else rotation, v_des)
            if report is not None:
                return report
        J = self.robot.frame_jacobian(self._data, q)  # one forward pass: J and oMf
        self._frame_J = J  # the tick's 6×n frame Jacobian, for an inverse that reads more than K's rows
        oMf = self._data.oMf[self._tip]
        p = oMf.translation.copy()  # Pinocchio's data are views: copied
        R = oMf.rotation.copy() if rotation is not None else None
        perr, rerr = self.task_space.error(position, rotation, p, R, self.error)  # type: ignore[arg-type]
        v = self.error * self.lam
        v += v_des  # Eq. (8)
        z = self.posture_velocity(q) if self._use_null_space else None
        saved = self._save_state()
        u, w = self._command(self.task_space.rows(J), v, z)
        if not np.isfinite(u).all():  # refused: the controller stays exactly as it was
            self._restore_state(saved)
            raise self._non_finite(q)
        pl = vl = ol = False
        if self._any_limits:
            u, pl, vl, ol = self._limited(q, u, J)
        self.report = report = StepReport(u, p, perr, rerr, w, R, pl, vl, ol)
        return report

    # -- what the last tick measured (read from :attr:`report`) --------------------------------
    @property
    def report(self) -> StepReport:
        """The :class:`StepReport` of the last tick (of a tick run through
        :meth:`compiled_tick`'s parts: made from the kernel's buffer when first read)."""
        adopted = self._adopted
        if adopted[0] != 0.0:
            adopted[0] = 0.0
            H = adopted[1:].reshape(4, 4).copy()
            buf = self._buf
            perr, rerr, w = buf.norms.tolist()
            self._report = StepReport(buf.u.copy(), H[:3, 3], perr, rerr, w, H[:3, :3] if self.m == 6 else None)
        return self._report

    @report.setter
    def report(self, value: StepReport) -> None:
        self._report = value
        self._adopted[0] = 0.0

    position: Forwarded[np.ndarray] = Forwarded("report", "Tip position at the last tick [m].")
    rotation: Forwarded[np.ndarray | None] = Forwarded(
        "report", "Tip orientation at the last tick (pose tasks; ``None`` for position tasks)."
    )
    position_error: Forwarded[float] = Forwarded("report", "‖p_d − p‖ at the last tick [m].")
    rotation_error: Forwarded[float] = Forwarded(
        "report", "Orientation error angle at the last tick [rad] (0 for position tasks)."
    )
    manipulability: Forwarded[float] = Forwarded("report", "w of the task Jacobian at the last tick (Eq. 11).")

    def _non_finite(self, q: np.ndarray) -> NonFiniteError:
        return NonFiniteError(f"{self.name} produced a non-finite command at q = {q.tolist()}")

    def _manipulability_from(self, s: np.ndarray) -> float:
        """w = sqrt(det(K Kᵀ)) = Π σ_i of the task Jacobian (Eq. 11), 0 when m > n."""
        return math.prod(s.tolist()) if self.m <= self.n else 0.0

    def posture_velocity(self, q: np.ndarray) -> np.ndarray:
        """q̇₀ = k₀ (q_rest − q) [rad/s], continuous joints the short way round."""
        z = self._rest - q
        if self._has_continuous:
            z[self.robot.continuous] = _wrap(z[self.robot.continuous])
        z *= self.posture_gain
        return z

    # -- subclass hooks --------------------------------------------------------------------------
    def _command(self, K: np.ndarray, v: np.ndarray, z: np.ndarray | None) -> tuple[np.ndarray, float]:
        """(u, w): u = X v + (I − X K) z (Eqs. 5–10 with 9), X the generalised inverse of K
        from :meth:`_inverse_and_command`, z the posture velocity (``None`` when not
        redundant); w the manipulability of K."""
        u, X, w = self._inverse_and_command(K, v)
        if z is not None:
            add_null_space(u, X, K, z)  # Eq. (9): (I − X K) q̇₀
        return u, w

    @abstractmethod
    def _inverse_and_command(self, K: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Return (u, X, w): the command for task velocity ``v``, the n×m inverse X used to
        project the posture term onto the null space of K, and the manipulability w of K."""

    # -- limits ----------------------------------------------------------------------------------
    def _limited(self, q: np.ndarray, u: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, bool, bool, bool]:
        """The command within :attr:`limits` (:meth:`_apply_limits`; the task rows of the frame
        Jacobian ``J`` are only taken when a limit is hit), then remember it for limits that
        need the previous command (acceleration limits); the same on the compiled and the
        Python path."""
        box = self._box
        if box is not None:
            code, lo, hi = box.call(q, self._u_prev, self._dt, u)
            if code:
                u, pl, vl, ol = self._enforce(self.task_space.rows(J), u, lo, hi, code)
            else:
                self.limit_status, self.task_scale, self.limited_by = LimitStatus.FREE, 1.0, ()
                pl = vl = ol = False
        else:
            u, pl, vl, ol = self._apply_limits(q, u, self.task_space.rows(J))
        if self._keep_u_prev:
            np.copyto(self._u_prev, u)  # a copy: u may be a buffer the next tick reuses
        return u, pl, vl, ol

    def _qp_demand(self, K: np.ndarray, u: np.ndarray) -> tuple[float, float] | None:
        """(μ_d, G) of the limits QP's demand damping for the command ``u`` (see
        :func:`~filtered_ik.limits.enforce`), or ``None`` for the plain damping μ (every
        controller but the filtered inverse's ``limit_demand``)."""
        return None

    def _enforce(
        self, K: np.ndarray, u: np.ndarray, lo: np.ndarray, hi: np.ndarray, code: int
    ) -> tuple[np.ndarray, bool, bool, bool]:
        """The task-keeping QP for a command ``u`` outside the box [lo, hi] (``code``: which
        limits' own boxes it left, from the compiled box)."""
        u_new, self.task_scale, self.limit_status = enforce(
            K, u, lo, hi, damping=self.limit_damping, known_outside=True, demand_damping=self._qp_demand(K, u)
        )
        return self._qp_outcome(u, u_new, [lim for k, lim in enumerate(self.limits) if code & limit_bit(k)])

    def _apply_limits(self, q: np.ndarray, u: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, bool, bool, bool]:
        """The command inside the constraints of :attr:`limits` (boxes and G u ≤ h rows) that
        keeps the task K u where it can (:func:`~filtered_ik.limits.enforce`), for limit kinds
        without a compiled box; returns (u, and whether a position-, a velocity- and another
        kind of limit was hit, :attr:`Limit.logged_as`) and sets :attr:`limited_by` (the names
        of the limits whose own constraint the unconstrained command left)."""
        lo, hi = combine_bounds(self.limits, q, self._u_prev, self.dt)
        rows = combine_constraints(self.limits, q, self._u_prev, self.dt)
        hit: list[Limit] = []
        for lim in self.limits:
            l_k, h_k = lim.bounds(q, self._u_prev, self.dt)
            out = bool((u < l_k - 1e-12).any() or (u > h_k + 1e-12).any())
            c = lim.constraint(q, self._u_prev, self.dt) if rows is not None else None
            if c is not None:
                G, h = c
                out = out or bool((np.asarray(G) @ u > np.asarray(h) + 1e-12 * (1.0 + np.abs(h))).any())
            if out:
                hit.append(lim)
        G_all, h_all = rows if rows is not None else (None, None)
        u_new, self.task_scale, self.limit_status = enforce(
            K, u, lo, hi, damping=self.limit_damping, G=G_all, h=h_all, demand_damping=self._qp_demand(K, u)
        )
        return self._qp_outcome(u, u_new, hit)

    def _qp_outcome(
        self, u: np.ndarray, u_new: np.ndarray, hit: list[Limit]
    ) -> tuple[np.ndarray, bool, bool, bool]:
        """The QP's outcome: ``u`` where it left it free, else ``u_new`` (checked finite), and
        whether a limit of each flag (:attr:`Limit.logged_as`: position, velocity, other) among
        ``hit`` met it; sets :attr:`limited_by`. The same on the compiled box's path and the
        numpy path (both pass the limits whose own box the command left)."""
        if self.limit_status is LimitStatus.FREE:
            self.limited_by = ()
            return u, False, False, False
        self.limited_by = tuple(lim.name for lim in hit)
        self._check_limited(u_new)
        kinds = {lim.logged_as for lim in hit}
        return u_new, "position" in kinds, "velocity" in kinds, "other" in kinds

    def _check_limited(self, u: np.ndarray) -> None:
        """Refuse a limited command that is not finite (only ticks the limits changed pay for it)."""
        if not np.isfinite(u).all():
            raise NonFiniteError(
                f"the limits {', '.join(self.limited_by) or '(none hit)'} gave {self.name} a non-finite command; "
                "check their bounds() and constraint()"
            )


def _check_task_rows(task: Task, robot: Robot) -> None:
    """A user's task gives m×n rows of the frame Jacobian (checked once, at the arm's default
    q0), else one error naming the task: a wrong shape would become a broadcasting error, or
    a non-finite command, deep inside the controller's inverse."""
    J = robot.frame_jacobian(robot.create_data(), robot.default_q0)
    K = np.asarray(task.rows(J))
    if K.shape != (task.m, robot.dof) or not np.isfinite(K).all():
        raise InvalidParameterError(
            f"task {task.name!r} ({type(task).__name__}): rows(J) must give its m = {task.m} rows of the "
            f"6×{robot.dof} frame Jacobian, a finite {task.m}×{robot.dof} matrix; got shape {K.shape}"
        )


def _resolve_limits(
    robot: Robot, limits: Sequence[Limit] | None, position: bool | None, velocity: bool | None, default: bool
) -> list[Limit]:
    """The limit objects a controller enforces, from ``limits`` or the two booleans."""
    if limits is not None:
        if position is not None or velocity is not None:
            raise InvalidParameterError(
                "give either limits=[...] (limit objects) or position_limits/velocity_limits, not both"
            )
        out = list(limits)
        bad = [lim for lim in out if not isinstance(lim, Limit)]
        if bad:
            raise InvalidParameterError(
                f"limits must be filtered_ik.limits.Limit objects (PositionLimit, VelocityLimit, "
                f"AccelerationLimit, ...), got {bad[0]!r}"
            )
        for lim in out:
            if getattr(lim, "logged_as", None) not in LOGGED_AS:
                raise InvalidParameterError(
                    f"limit {lim.name!r} ({type(lim).__name__}): logged_as must be one of {', '.join(LOGGED_AS)} "
                    f"(the log flag a tick it changes sets), got {getattr(lim, 'logged_as', None)!r:.60}"
                )
        return out
    for what, flag in (("position_limits", position), ("velocity_limits", velocity)):
        if flag is not None and not isinstance(flag, (bool, np.bool_)):
            raise InvalidParameterError(
                f"{what} must be True, False or None (the robot's profile), got {type(flag).__name__}; "
                "give limit objects with limits=[...]"
            )
    out = []
    if default if position is None else position:
        out.append(PositionLimit(robot))
    if default if velocity is None else velocity:
        out.append(VelocityLimit(robot))
    return out


def _wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to (−π, π] [rad]."""
    return np.pi - np.mod(np.pi - a, 2.0 * np.pi)


def controller_options(cls: type[Controller]) -> tuple[str, ...]:
    """The options a controller class adds to :class:`Controller`'s (its gains), from its
    constructor's signature (every class in the MRO up to :class:`Controller`): keyword-only
    ones and ones that can be passed by keyword after ``robot`` and ``dt`` (a gain written
    ``def __init__(self, robot, dt=1e-3, mu=1e-4, **kwargs)`` is recorded too)."""
    import inspect

    common = set(inspect.signature(Controller.__init__).parameters)
    names: list[str] = []
    for klass in cls.__mro__:
        if klass is Controller or not issubclass(klass, Controller) or "__init__" not in vars(klass):
            continue
        for p in inspect.signature(klass.__init__).parameters.values():
            by_keyword = p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)
            if by_keyword and p.name not in common and p.name not in names:
                names.append(p.name)
    return tuple(names)


def _json_value(value: Any) -> Any:
    """``value`` as JSON-safe data (arrays as lists, numpy scalars as numbers)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    return value


def peer_limit_switches(robot: Robot, kwargs: dict[str, Any]) -> tuple[bool, bool]:
    """For a controller that wraps a peer library with limits of its own (mink, Drake): pop
    ``position_limits`` / ``velocity_limits`` from ``kwargs`` as the switches of the PEER's
    limits (default: the robot's profile, on for real arms), and set ours off unless
    ``limits=[...]`` objects are given (those are enforced on the peer's command as on every
    controller's). Returns (peer position limits, peer velocity limits)."""
    default = profile_for(robot).limits
    want_position = kwargs.pop("position_limits", None)
    want_velocity = kwargs.pop("velocity_limits", None)
    if kwargs.get("limits") is None:
        kwargs["position_limits"] = kwargs["velocity_limits"] = False
    return (
        bool(default if want_position is None else want_position),
        bool(default if want_velocity is None else want_velocity),
    )
