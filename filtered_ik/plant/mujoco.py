"""A physics plant on MuJoCo: the rigid-body dynamics of the Robot's own URDF behind joint servos.

The MuJoCo model is compiled from the same URDF as the :class:`~filtered_ik.robot.model.Robot`,
so the kinematics agree with Pinocchio by construction: visual and collision geometry is dropped
(no contacts are simulated, no meshes are needed, so no ``package://`` path has to resolve), and
every joint off the root→tip chain is turned into a fixed joint at its neutral value, which is
what the Robot's reduced Pinocchio model does. Inertias, joint limits and damping come from the
URDF; torque limits from its ``effort``.

The servo law is built from MuJoCo actuators, so it runs inside MuJoCo at the physics step
h = dt/substeps while the controller's command u [rad/s] is held over the control period dt:

* ``"servo"`` — position servo with velocity and gravity feed-forward:
  τ = k_p (q_ref − q) + k_d (u − q̇) + g(q), with q_ref advanced by h·u every physics step
  (per joint an integrator actuator for the first term and a velocity actuator for the second).
  There is no integral action on the error: the only integrator is q_ref, the integral of the
  command, and that is what winds up when the torque saturates;
* ``"velocity"`` — torque-level velocity (impedance) servo: τ = k_d (u − q̇) + g(q).

g(q) is MuJoCo's gravity compensation routed through the actuators (``actuatorgravcomp``), so
the torque limit clips the whole τ.

**Anti-windup** (``anti_windup=True``, the default, servo interface): after every physics step
(1) a joint whose torque is at its limit does not advance its q_ref in the direction the
torque is already pushing (conditional integration: the integrator is clamped while the
actuator saturates), and (2) q_ref is kept within ``windup_window`` [rad] of the measured q
(the reference cannot run ahead of an arm that does not follow). Without it, a saturated
servo lets q_ref run radians ahead of q and the arm then whips towards it far above its speed
limit (issue 20: 2.1 rad ahead on the Panda stretch with limits on, 7.1 rad with them off).

**Safety stops** (``faults=True``, the default on real arms): a real arm's controller stops the motion
when the arm does not do what it is told, and so does this plant, by raising
:class:`~filtered_ik.errors.ServoFaultError` (time, joint, cause), which ends the run:

* *following error* — |q_c − q| > ``following_error_limit`` [rad] on a joint, q_c the commanded
  position (the integral of the applied command u, what the drive's motion generator holds;
  anti-windup does not move it);
* *joint speed* — measured |q̇_i| > ``speed_limit_factor`` × the URDF velocity limit;
* *torque rate* — |τ_i(t) − τ_i(t − h)|/h > ``torque_rate_limit`` × effort_i (the torque swept
  through its range faster than a drive allows; bang-bang chatter at the torque limit trips it).

They are modelled on the Franka's and the UR's stops (see docs/benchmark/physics.md):
libfranka aborts a motion with ``joint_velocity_violation``, ``joint_reflex`` /
``cartesian_reflex`` (a torque threshold exceeded in a motion) or ``controller_torque_discontinuity``;
a UR arm makes a *protective stop* ("joint speed limit exceeded", "position deviates from
path"). The default limits were chosen so that normal tracking does not trip them (measured
on the benchmark's scenarios; see the docs page), and each can be widened (a number) or
switched off (``math.inf``, or ``faults=False`` for all of them) for experiments.

MuJoCo's Euler integrator treats the servo's velocity term explicitly, so a servo that is too
stiff for its physics step diverges; :class:`MujocoPlant` checks the discrete loop's stability
at reset and again every ``check_period`` of simulated time and raises
:class:`~filtered_ik.errors.UnstableServoError` instead of producing a flailing arm.
What the trace records (tip pose, true q and q̇, joint torque) is read from MuJoCo sensors, one
copy of ``sensordata`` per tick. A reflected rotor inertia (armature) of 0.1 kg·m² per joint is
added by default (see :class:`MujocoPlant`).
"""

from __future__ import annotations

import math
import warnings
from typing import Any, ClassVar

import numpy as np

from ..errors import InvalidParameterError, NonFiniteError, PlantError, ServoFaultError, UnstableServoError
from ..robot.model import Robot
from ..robot.mujoco_urdf import mujoco_urdf_text
from ..validation import as_finite_vector, choice, non_negative, positive
from .base import Plant, PlantTrace

try:
    import mujoco
except ImportError:  # pragma: no cover - exercised only without the extra
    mujoco = None


def _forward_warning(text: str) -> None:
    """MuJoCo's warnings as Python warnings (MuJoCo would append them to MUJOCO_LOG.TXT in the
    working directory); the plant detects a diverging simulation itself and raises."""
    warnings.warn(f"MuJoCo: {text.strip()}", RuntimeWarning, stacklevel=2)


if mujoco is not None and mujoco.get_mju_user_warning() is None:
    mujoco.set_mju_user_warning(_forward_warning)

INTERFACES = ("servo", "velocity")
"""The actuator interfaces :class:`MujocoPlant` offers."""
DEFAULT_ARMATURE = 0.1
"""Default reflected rotor inertia per joint [kg·m²] (see :class:`MujocoPlant`)."""
DEFAULT_WINDUP_WINDOW = 0.1
"""Default anti-windup window: q_ref is kept within this distance of the measured q [rad]."""
DEFAULT_FOLLOWING_ERROR_LIMIT = 0.2
"""Default following-error stop: |q_c − q| above this on a joint faults [rad]."""
DEFAULT_SPEED_LIMIT_FACTOR = 1.2
"""Default joint-speed stop: measured |q̇_i| above this × the URDF velocity limit faults."""
DEFAULT_TORQUE_RATE_LIMIT = 1000.0
"""Default torque-rate stop: |τ̇_i| above this × effort_i faults [1/s] (the torque swept from
zero to its limit in under 1 ms)."""


def _require_mujoco() -> Any:
    if mujoco is None:
        raise PlantError(
            "the MuJoCo plant needs the `mujoco` package: pip install 'filtered-ik[mujoco]' "
            "(or use the ideal plant: --plant ideal)"
        )
    return mujoco


def _stop_limit(value: object, what: str, unit: str) -> float:
    """A safety-stop limit: a number > 0, ``inf`` to disable the stop."""
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not x > 0.0:
        raise InvalidParameterError(f"{what} must be > 0 [{unit}] (inf disables the stop), got {value!r}")
    return x


class MujocoPlant(Plant):
    """The Robot's dynamics in MuJoCo, driven by joint servos (see the module docstring).

    Args:
        robot: The arm; its URDF must give inertias (``<inertial>``) for the moving links.
        dt: Control period [s].
        interface: ``"servo"`` (position servo + velocity and gravity feed-forward) or
            ``"velocity"`` (torque-level velocity servo + gravity feed-forward).
        bandwidth: Servo bandwidth f [Hz] for the default gains k_p = (2πf)² M_ii,
            k_d = 2ζ(2πf) M_ii, with M_ii the joint-space inertia at ``robot.default_q0``.
        damping_ratio: ζ of the default gains.
        kp: Position gains [N·m/rad] per joint (``servo`` only), overriding the default.
        kd: Velocity gains [N·m·s/rad] per joint, overriding the default.
        gravity: Simulate gravity (9.81 m/s² along −z).
        feedforward: Add gravity compensation g(q) to the servo torque.
        torque_limits: Clip the joint torque to ±effort from the URDF (joints without one are not
            clipped).
        effort_scale: The torque limits are this × the URDF effort (< 1: a weaker arm, to
            saturate the servo on purpose) [1].
        joint_limits: Enforce the URDF's joint position limits as MuJoCo limit constraints (a
            real arm's hard stops); off lets the joints pass them, like the ideal plant.
        joint_damping: Viscous joint damping [N·m·s/rad] for every joint, replacing the URDF's
            ``<dynamics damping>``; None keeps the URDF's.
        armature: Rotor inertia reflected through the gearbox, added to every joint [kg·m²].
            URDFs leave it out; a geared arm has it (rotor 1e-5 kg·m² × gear ratio 100² = 0.1),
            and without it the light distal links of a 7-DoF arm make a 1 kHz servo unstable in
            39 % of the Panda's configurations (see ``scripts/physics_table.py``).
        substeps: Physics steps per control period (MuJoCo's timestep is dt/substeps).
        stability_margin: At reset (q0) the servo must stay stable with its gains multiplied by
            this factor (≥ 1) at the physics step.
        check_period: Simulated time between the stability checks during a run [s]; these
            check the loop itself (margin 1), since M(q) changes along the run.
        anti_windup: Clamp the servo's q_ref integrator while a joint's torque saturates and
            keep q_ref within ``windup_window`` of q (servo interface; see the module docstring).
        windup_window: Largest |q_ref − q| the anti-windup allows [rad].
        faults: Enable the safety stops (following error, joint speed, torque rate); False
            disables all three; None (default): on for real arms (``robot.real_arm``: every
            bundled arm but the paper's Zebra-ZERO, whose efforts are estimates).
        following_error_limit: Following-error stop |q_c − q| [rad]; ``inf`` disables it.
        speed_limit_factor: Joint-speed stop: |q̇_i| > factor × URDF velocity limit; ``inf``
            disables it (joints without a URDF velocity limit are not checked).
        torque_rate_limit: Torque-rate stop |τ̇_i| > rate × effort_i [1/s]; ``inf`` disables it
            (joints without an effort limit are not checked).
        noise, latency, seed: See :class:`~filtered_ik.plant.base.Plant`.

    Raises:
        PlantError: MuJoCo is not installed, or it cannot compile the URDF (e.g. no inertias).
        UnstableServoError: The servo is unstable at q0 for this physics step (from :meth:`reset`).
        ServoFaultError: A safety stop tripped during the run (from :meth:`apply`).
    """

    name = "mujoco"

    def __init__(
        self,
        robot: Robot,
        dt: float,
        *,
        interface: str = "servo",
        bandwidth: float = 10.0,
        damping_ratio: float = 1.0,
        kp: object | None = None,
        kd: object | None = None,
        gravity: bool = True,
        feedforward: bool = True,
        torque_limits: bool = True,
        effort_scale: float = 1.0,
        joint_limits: bool = True,
        joint_damping: float | None = None,
        armature: float = DEFAULT_ARMATURE,
        substeps: int = 1,
        stability_margin: float = 2.0,
        check_period: float = 0.1,
        anti_windup: bool = True,
        windup_window: float = DEFAULT_WINDUP_WINDOW,
        faults: bool | None = None,
        following_error_limit: float = DEFAULT_FOLLOWING_ERROR_LIMIT,
        speed_limit_factor: float = DEFAULT_SPEED_LIMIT_FACTOR,
        torque_rate_limit: float = DEFAULT_TORQUE_RATE_LIMIT,
        noise: float = 0.0,
        latency: int = 0,
        seed: int = 0,
    ) -> None:
        mj = _require_mujoco()
        super().__init__(robot, dt, noise=noise, latency=latency, seed=seed)
        self.interface = choice(interface, INTERFACES, "actuator interface")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise InvalidParameterError(f"substeps must be a whole number >= 1, got {substeps!r}")
        self.substeps = int(substeps)
        self.h = self.dt / self.substeps
        self.stability_margin = positive(stability_margin, "stability_margin")
        if self.stability_margin < 1.0:
            raise InvalidParameterError(f"stability_margin must be >= 1, got {self.stability_margin:g}")
        self.check_period = positive(check_period, "check_period", "s")
        self._check_every = max(1, round(self.check_period / self.dt))
        self.gravity = bool(gravity)
        self.feedforward = bool(feedforward)
        self.torque_limits = bool(torque_limits)
        self.joint_limits = bool(joint_limits)
        self.armature = non_negative(armature, "armature", "kg·m²")
        self.joint_damping = (
            None if joint_damping is None else non_negative(joint_damping, "joint_damping", "N·m·s/rad")
        )
        n = robot.dof
        self.effort_scale = positive(effort_scale, "effort_scale")
        self._effort = self.effort_limits() if self.torque_limits else np.full(n, np.inf)
        self.anti_windup = bool(anti_windup)
        self.windup_window = positive(windup_window, "windup_window", "rad")
        self.faults = bool(robot.real_arm if faults is None else faults)
        self.following_error_limit = _stop_limit(following_error_limit, "following_error_limit", "rad")
        self.speed_limit_factor = _stop_limit(speed_limit_factor, "speed_limit_factor", "1")
        self.torque_rate_limit = _stop_limit(torque_rate_limit, "torque_rate_limit", "1/s")
        vlim = np.asarray(robot.velocity_limit, dtype=float)
        vlim = np.where(np.isfinite(vlim) & (vlim > 0), vlim, np.inf)
        self._speed_stop = self.speed_limit_factor * vlim if self.faults else np.full(n, np.inf)
        # torque-rate stop per physics step: |Δτ_i| > rate × effort_i × h (the URDF effort, even
        # with torque clipping off)
        self._dtau_stop = (
            self.torque_rate_limit * self.effort_limits() * self.h if self.faults else np.full(n, np.inf)
        )
        self._fe_stop = self.following_error_limit if self.faults else math.inf
        self._check_speed = bool(np.isfinite(self._speed_stop).any())
        self._check_dtau = bool(np.isfinite(self._dtau_stop).any())
        self._check_fe = math.isfinite(self._fe_stop)

        spec = self._spec(mj)
        model0 = self._compile(spec)
        data0 = mj.MjData(model0)
        data0.qpos[:] = robot.default_q0
        mj.mj_forward(model0, data0)
        m_diag = np.diag(self._mass_matrix(model0, data0)).copy()
        omega = 2.0 * math.pi * positive(bandwidth, "bandwidth", "Hz")
        zeta = positive(damping_ratio, "damping_ratio")
        self.bandwidth, self.damping_ratio = omega / (2.0 * math.pi), zeta
        self.kd = 2.0 * zeta * omega * m_diag if kd is None else self._gains(kd, "kd", "N·m·s/rad")
        if self.interface == "servo":
            self.kp = omega**2 * m_diag if kp is None else self._gains(kp, "kp", "N·m/rad")
            if not (self.kp > 0).all():
                raise InvalidParameterError("the servo interface needs kp > 0 on every joint")
        else:
            if kp is not None:
                raise InvalidParameterError("kp is for the servo interface; the velocity interface takes kd only")
            self.kp = np.zeros(n)
        if not (self.kd > 0).all():
            raise InvalidParameterError("kd must be > 0 on every joint")

        acts = list(spec.actuators)
        for i in range(n):
            if self.interface == "servo":  # k_p (q_ref − q) with q_ref the integrated command ...
                acts[i].dyntype = mj.mjtDyn.mjDYN_INTEGRATOR
                acts[i].actearly = True  # q_ref after this step's h·u, as a sampled servo would
                acts[i].gainprm[0] = self.kp[i]
                acts[i].biasprm[0:3] = [0.0, -self.kp[i], 0.0]
                acts[n + i].gainprm[0] = self.kd[i]  # ... + k_d (u − q̇)
                acts[n + i].biasprm[0:3] = [0.0, 0.0, -self.kd[i]]
            else:  # k_d (u − q̇)
                acts[i].gainprm[0] = self.kd[i]
                acts[i].biasprm[0:3] = [0.0, 0.0, -self.kd[i]]
        self.model = self._compile(spec)
        self.data = mj.MjData(self.model)
        self._tip = int(self.model.body(robot.tip).id)
        self._sat_level = self._effort * (1.0 - 1e-9)
        self.stability_number = math.nan
        ratio = self.kp / self.kd
        self._alpha = (
            float(ratio[0]) if self.interface == "servo" and np.allclose(ratio, ratio[0], rtol=1e-12) else None
        )

    # -- model ------------------------------------------------------------------------------
    def _gains(self, value: object, what: str, unit: str) -> np.ndarray:
        n = self.robot.dof
        try:
            arr = np.asarray(value, dtype=float) if np.ndim(value) else np.full(n, float(value))  # type: ignore[arg-type]
        except (TypeError, ValueError) as exc:
            raise InvalidParameterError(f"{what} [{unit}] must be a number or {n} numbers, got {value!r}") from exc
        g = as_finite_vector(arr, n, what)
        if (g < 0).any():
            raise InvalidParameterError(f"{what} [{unit}] must be >= 0, got {g.tolist()}")
        return g.copy()

    def _spec(self, mj: Any) -> Any:
        try:
            spec = mj.MjSpec.from_string(mujoco_urdf_text(self.robot))
        except ValueError as exc:
            raise PlantError(f"MuJoCo cannot read '{self.robot.urdf_path.name}': {exc}") from exc
        spec.option.timestep = self.h
        spec.option.integrator = mj.mjtIntegrator.mjINT_EULER
        if not self.gravity:
            spec.option.gravity = [0.0, 0.0, 0.0]
        names = [j.name for j in spec.joints]
        if names != list(self.robot.joint_names):
            raise PlantError(
                f"MuJoCo's joints {names} differ from the Robot's chain {list(self.robot.joint_names)}; "
                "the URDF must be a fixed-base serial arm"
            )
        if self.feedforward:
            for body in spec.bodies:
                body.gravcomp = 1.0
        for j, eff in zip(spec.joints, self._effort, strict=True):
            j.armature = self.armature
            if self.joint_damping is not None:
                if np.ndim(j.damping):  # MuJoCo 4: coefficients, the first one viscous
                    coeffs = np.zeros(np.shape(j.damping))
                    coeffs[0] = self.joint_damping
                    j.damping = coeffs
                else:
                    j.damping = self.joint_damping
            j.actgravcomp = self.feedforward
            if not self.joint_limits:
                j.limited = mj.mjtLimited.mjLIMITED_FALSE
            if math.isfinite(eff):
                j.actfrclimited = mj.mjtLimited.mjLIMITED_TRUE
                j.actfrcrange = [-eff, eff]
            else:  # (MuJoCo's URDF import may have set a range from the effort)
                j.actfrclimited = mj.mjtLimited.mjLIMITED_FALSE
        self._add_sensors(mj, spec)
        kinds = ("servo", "damper") if self.interface == "servo" else ("servo",)
        for kind in kinds:  # actuator i (and n + i for the servo's damping part) drive joint i
            for j in spec.joints:
                act = spec.add_actuator()
                act.name = f"{kind}_{j.name}"
                act.trntype = mj.mjtTrn.mjTRN_JOINT
                act.target = j.name
                act.gaintype = mj.mjtGain.mjGAIN_FIXED
                act.biastype = mj.mjtBias.mjBIAS_AFFINE
        return spec

    def _add_sensors(self, mj: Any, spec: Any) -> None:
        """What the trace records, as MuJoCo sensors, so one copy of ``sensordata`` per tick
        holds it all: tip position and axes (state at t_k), joint positions and velocities (t_k),
        joint actuator torques (applied over the step): 12 + 3n numbers."""
        sens = mj.mjtSensor
        for kind in (sens.mjSENS_FRAMEPOS, sens.mjSENS_FRAMEXAXIS, sens.mjSENS_FRAMEYAXIS, sens.mjSENS_FRAMEZAXIS):
            se = spec.add_sensor()
            se.type, se.objtype, se.objname = kind, mj.mjtObj.mjOBJ_XBODY, self.robot.tip
        for kind in (sens.mjSENS_JOINTPOS, sens.mjSENS_JOINTVEL, sens.mjSENS_JOINTACTFRC):
            for j in spec.joints:
                se = spec.add_sensor()
                se.type, se.objtype, se.objname = kind, mj.mjtObj.mjOBJ_JOINT, j.name

    def _compile(self, spec: Any) -> Any:
        try:
            return spec.compile()
        except ValueError as exc:
            msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PlantError(
                f"MuJoCo cannot compile '{self.robot.urdf_path.name}': {msg}. The physics plant needs "
                "an <inertial> (mass > 0, inertia > 0) on every moving link."
            ) from exc

    def _mass_matrix(self, model: Any, data: Any) -> np.ndarray:
        M = np.zeros((model.nv, model.nv))
        if hasattr(data, "qM"):  # MuJoCo 3.x: mj_fullM(m, dst, qM)
            mujoco.mj_fullM(model, M, data.qM)
        else:  # MuJoCo 4: mj_fullM(m, d, dst)
            mujoco.mj_fullM(model, data, M)
        return M

    @property
    def has_dynamics(self) -> bool:
        return True

    def effort_limits(self) -> np.ndarray:
        """Torque limit per joint: ``effort_scale`` × the URDF effort [N·m or N], ``inf`` where absent."""
        return super().effort_limits() * self.effort_scale

    def settings(self) -> dict[str, Any]:
        return {
            **super().settings(),
            "interface": self.interface,
            "kp": self.kp.tolist(),
            "kd": self.kd.tolist(),
            "gravity": self.gravity,
            "feedforward": self.feedforward,
            "torque_limits": self.torque_limits,
            "effort_scale": self.effort_scale,
            "joint_limits": self.joint_limits,
            "armature": self.armature,
            "joint_damping": self.joint_damping,
            "substeps": self.substeps,
            "physics_dt": self.h,
            "stability_margin": self.stability_margin,
            "anti_windup": self.anti_windup,
            "windup_window": self.windup_window,
            "faults": self.faults,
            "following_error_limit": self.following_error_limit,
            "speed_limit_factor": self.speed_limit_factor,
            "torque_rate_limit": self.torque_rate_limit,
            "mujoco": mujoco.__version__,
        }

    # -- stability ----------------------------------------------------------------------------
    def servo_stability(self, margin: float | None = None) -> float:
        """How close the discrete servo loop is to diverging at the current state; < 1 is stable.

        The linearised loop of the joint-space modes under MuJoCo's semi-implicit Euler step h,
        with M the joint-space inertia (armature included) and the gains multiplied by the margin
        s (default ``stability_margin``), B = s M⁻¹K_p, C = s M⁻¹K_d:
        v' = v − h(B q + C v), q' = q + h v'. A mode with eigenvalues (b, c) has the
        characteristic polynomial z² − (2 − hc − h²b) z + (1 − hc), stable (Jury) iff
        hc + h²b/2 < 2. The number returned is

        * velocity servo (b = 0): h·ρ(C)/2 (the feasibility study's dt·ρ(M⁻¹K_d) < 2);
        * servo with K_p = α K_d (the default gains): max over the eigenvalues c of C of
          (hc + h²αc/2)/2;
        * servo with other gains: ρ of the 2n×2n step matrix [[I − h²B, h(I − hC)], [−hB, I − hC]].
        """
        M = self._mass_matrix(self.model, self.data)
        s, h = self.stability_margin if margin is None else margin, self.h
        try:
            Minv = np.linalg.inv(M)
        except np.linalg.LinAlgError as exc:
            raise PlantError("the joint-space inertia is singular: check the URDF's inertias") from exc
        root = np.sqrt(s * self.kd)
        C_sym = root[:, None] * Minv * root[None, :]  # √K_d M⁻¹ √K_d: similar to s M⁻¹K_d
        if self.interface == "velocity":
            return float(h * np.linalg.eigvalsh(C_sym).max() / 2.0)
        if self._alpha is not None:
            c = np.linalg.eigvalsh(C_sym).max()
            return float((h * c + 0.5 * h * h * self._alpha * c) / 2.0)
        n = M.shape[0]
        B = s * Minv * self.kp
        C = s * Minv * self.kd
        eye = np.eye(n)
        A = np.block([[eye - h * h * B, h * (eye - h * C)], [-h * B, eye - h * C]])
        return float(np.abs(np.linalg.eigvals(A)).max())

    def _check_stability(self, margin: float) -> None:
        self.stability_number = self.servo_stability(margin)
        if not self.stability_number < 1.0:
            t = self._k * self.dt
            raise UnstableServoError(
                f"the {self.interface} joint servo is unstable at t = {t:.3f} s for the physics step "
                f"h = {self.h:g} s (stability number {self.stability_number:.3g} ≥ 1 with a gain margin of "
                f"{margin:g}; kd = {np.array2string(self.kd, precision=3)}). Lower the gains "
                "(--bandwidth / kd), take more physics substeps per control period, or add armature."
            )

    # -- plant --------------------------------------------------------------------------------
    def _reset(self, q0: np.ndarray) -> None:
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        d.ctrl[:] = 0.0
        if self.interface == "servo":
            d.act[:] = q0  # q_ref
        mujoco.mj_forward(m, d)
        # live views into MjData, fetched once (each attribute access costs a Python object)
        n = self.robot.dof
        self._qpos, self._qfrc, self._sensordata = d.qpos, d.qfrc_actuator, d.sensordata
        self._ctrl_a, self._ctrl_b = d.ctrl[:n], d.ctrl[n:]
        warn = mujoco.mjtWarning
        self._warnings = [
            d.warning[int(w)] for w in (warn.mjWARN_BADQACC, warn.mjWARN_BADQVEL, warn.mjWARN_BADQPOS)
        ]
        self._bad_qacc = self._warnings[0]
        tr = self.trace
        assert tr is not None
        self._sensor_rows = np.empty((tr.q.shape[0], d.sensordata.shape[0]))
        self._step1, self._step2 = mujoco.mj_step1, mujoco.mj_step2
        self._qvel, self._act = d.qvel, d.act
        self._q_cmd = np.array(q0, dtype=float)  # the commanded position q_c (following error)
        self._tau_prev = d.qfrc_actuator.copy()
        self._windup = self.anti_windup and self.interface == "servo"
        self._act_prev = np.zeros(n)
        self.max_following_error = 0.0
        """Largest |q_c − q| over joints so far in the run [rad]."""
        self.max_windup = 0.0
        """Largest |q_ref − q| over joints so far in the run [rad] (servo interface)."""
        self._check_stability(self.stability_margin)

    def true_q(self) -> np.ndarray:
        return self._qpos

    def measure(self) -> np.ndarray:
        if self.noise == 0.0:
            return self._qpos
        return super().measure()

    def _advance(self, u: np.ndarray, k: int) -> None:
        tr = self.trace
        assert tr is not None
        m, d = self.model, self.data
        tr.u[k] = u
        self._ctrl_a[:] = u  # held over the period; MuJoCo integrates q_ref += h·u every physics step
        if self._ctrl_b.shape[0]:
            self._ctrl_b[:] = u
        h, q, tau, act = self.h, self._qpos, self._qfrc, self._act
        for s in range(self.substeps):
            if self._windup:
                self._act_prev[:] = act
            self._step1(m, d)
            self._step2(m, d)
            if s == 0:
                self._sensor_rows[k] = self._sensordata  # tip, q, q̇ at t_k; τ over the first physics step
            saturated = np.abs(tau) >= self._sat_level
            if saturated.any():
                tr.saturated[k] = True
                if self._windup:  # conditional integration: no q_ref advance into a saturated torque
                    hold = saturated & (np.sign(act - self._act_prev) == np.sign(tau))
                    act[hold] = self._act_prev[hold]
            if self._windup:
                np.clip(act, q - self.windup_window, q + self.windup_window, out=act)
            self._q_cmd += h * u
            if self._check_dtau:
                self._check_fault(np.abs(tau - self._tau_prev), self._dtau_stop, "torque rate", k, s, 1.0 / h)
            self._tau_prev[:] = tau
        if self._check_speed:
            self._check_fault(np.abs(self._qvel), self._speed_stop, "joint speed", k, self.substeps - 1)
        fe = np.abs(self._q_cmd - q)
        fe_max = float(fe.max())
        self.max_following_error = max(self.max_following_error, fe_max)
        if self._windup:
            self.max_windup = max(self.max_windup, float(np.abs(act - q).max()))
        if self._check_fe and fe_max > self._fe_stop:
            self._check_fault(fe, np.full(fe.shape, self._fe_stop), "following error", k, self.substeps - 1)
        if self._bad_qacc.number:
            self._diverged(k)
        if (k + 1) % self._check_every == 0:
            if any(w.number for w in self._warnings):
                self._diverged(k)
            self._check_stability(1.0)

    _FAULT_HINTS: ClassVar[dict[str, str]] = {
        "following error": "the arm could not follow the command (widen: MujocoPlant(following_error_limit=...))",
        "joint speed": "the arm moved faster than its velocity limit allows (MujocoPlant(speed_limit_factor=...))",
        "torque rate": "the joint torque jumped faster than a drive allows (MujocoPlant(torque_rate_limit=...))",
    }

    def _check_fault(
        self, value: np.ndarray, limit: np.ndarray, cause: str, k: int, s: int, scale: float = 1.0
    ) -> None:
        """Raise :class:`ServoFaultError` for the first joint with ``value > limit`` (values and
        limits are multiplied by ``scale`` for the message: per-step Δτ → τ̇)."""
        over = value > limit
        if not over.any():
            return
        i = int(np.argmax(over))
        t = k * self.dt + (s + 1) * self.h
        raise ServoFaultError(
            t,
            self.robot.joint_names[i],
            cause,
            float(value[i]) * scale,
            float(limit[i]) * scale,
            self._FAULT_HINTS[cause] + "; faults=False disables the stops",
        )

    def _diverged(self, k: int) -> None:
        raise NonFiniteError(
            f"MuJoCo diverged at t = {(k + 1) * self.dt:.3f} s (non-finite or huge joint accelerations, "
            "velocities or positions); the servo or the model is unstable at this step"
        )

    def _finish(self, trace: PlantTrace) -> None:
        """Unpack the sensor rows into the trace; saturation flags from the torques."""
        steps, n = len(trace), self.robot.dof
        if steps and any(w.number for w in self._warnings):
            self._diverged(steps - 1)
        S = self._sensor_rows[:steps]
        trace.tip[:] = S[:, 0:3]
        for axis in range(3):  # columns of the rotation matrix: the tip's x, y, z axes
            trace.tip_rotation[:, :, axis] = S[:, 3 + 3 * axis : 6 + 3 * axis]
        trace.q[:] = S[:, 12 : 12 + n]
        trace.qd[:] = S[:, 12 + n : 12 + 2 * n]
        trace.tau[:] = S[:, 12 + 2 * n : 12 + 3 * n]
        trace.saturated |= (np.abs(trace.tau) >= self._sat_level).any(axis=1)
