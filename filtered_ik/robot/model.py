"""A fixed-base serial arm on Pinocchio: the controlled chain from the root to a tip frame.

Only the joints on the chain from the root to the tip are controlled; every other joint
(gripper fingers, a second branch) is locked at its neutral value in a reduced Pinocchio model.
Configurations ``q`` are joint coordinates, one per controlled joint [rad or m]; continuous
joints are represented by their angle [rad] (Pinocchio's internal cos/sin pair is hidden).

The robot holds no control state: its only mutable member is a Pinocchio ``Data`` scratch
workspace used by the convenience methods :meth:`Robot.fk`, :meth:`Robot.jacobian` and
:meth:`Robot.manipulability`. Controllers create their own ``Data`` with
:meth:`Robot.create_data`.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import re
import sys
import tempfile
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import (
    ChainWarning,
    InvalidParameterError,
    JointLimitError,
    RobotModelError,
    ShapeError,
    SingularStartWarning,
    TaskDimensionWarning,
    UnknownFrameError,
)
from ..validation import as_finite_vector, unknown_name_message

_CONTINUOUS_SHORTNAMES = (
    "JointModelRUBX",
    "JointModelRUBY",
    "JointModelRUBZ",
    "JointModelRevoluteUnboundedUnaligned",
)


#: Most controlled joints (DoF) of a chain. Pinocchio's workspace for the chain grows about as
#: 32·n³ bytes per Data (measured: 1 000 joints exhausted 24 GB), and every controller holds
#: one; 64 joints stay below 10 MB each.
MAX_DOF = 64
#: Most joints in a URDF file (all of them, before the chain is cut out; the full model is
#: built without a workspace, ~100 bytes per joint... 1 000 joints cost 0.2 s).
MAX_URDF_JOINTS = 4096
#: Largest URDF file read [bytes] (the bundled arms are < 40 KB).
MAX_URDF_BYTES = 16 * 1024 * 1024


@dataclass(frozen=True)
class _UrdfJoint:
    """What Pinocchio drops or normalises silently, read from the XML: explicit limits and axis."""

    lower: float | None
    upper: float | None
    velocity: float | None
    axis: tuple[float, ...] | None


def _urdf_joints(root: ET.Element, path: Path) -> dict[str, _UrdfJoint]:
    out = {}
    for j in root.iter("joint"):
        name = j.get("name", "")
        lim = j.find("limit")
        ax = j.find("axis")

        def num(el: ET.Element | None, key: str, jname: str = name) -> float | None:
            if el is None or el.get(key) is None:
                return None
            try:
                return float(el.get(key, ""))
            except ValueError:
                raise RobotModelError(
                    f"URDF '{path.name}' joint '{jname}': {el.tag} {key}='{el.get(key)}' is not a number"
                ) from None

        axis = None
        if ax is not None and ax.get("xyz") is not None:
            try:
                axis = tuple(float(x) for x in ax.get("xyz", "").split())
            except ValueError:
                raise RobotModelError(
                    f"URDF '{path.name}' joint '{name}': axis xyz='{ax.get('xyz')}' is not 3 numbers"
                ) from None
        out[name] = _UrdfJoint(num(lim, "lower"), num(lim, "upper"), num(lim, "velocity"), axis)
    return out


def _check_inertials(root: ET.Element, path: Path) -> None:
    """Every number of every ``<inertial>`` (mass, inertia, origin) must be finite: NaN is
    dropped or kept depending on the parser, so the control model (Pinocchio) and a physics
    model (MuJoCo) would silently differ."""
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        for el in inertial.iter():
            for key, text in el.attrib.items():
                if key == "name":
                    continue
                for word in text.split():
                    try:
                        ok = math.isfinite(float(word))
                    except ValueError:
                        ok = False
                    if not ok:
                        raise RobotModelError(
                            f"URDF '{path.name}' link '{link.get('name', '?')}': <inertial> {el.tag} {key}="
                            f"'{text[:40]}' is not a finite number; give finite values or remove the <inertial>"
                        )


def _load_urdf_model(path: Path, package_dirs: Sequence[str]) -> tuple[pin.Model, dict[str, _UrdfJoint]]:
    if not path.is_file():
        raise RobotModelError(
            f"URDF file not found: '{path}'. Give the path of an existing .urdf file or a "
            "bundled robot name (see `filtered-ik robots`)."
        )
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise RobotModelError(
            f"URDF '{path.name}' is {size / 1e6:.1f} MB, over the {MAX_URDF_BYTES // 2**20} MiB limit "
            "for an arm description"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotModelError(f"cannot read URDF '{path}': {exc}") from exc
    if "<robot" not in text:
        raise RobotModelError(f"'{path}' is not a URDF: it has no <robot> element. Give a URDF (XML) file.")
    try:
        # Checked for well-formed XML first: Pinocchio's parser error messages are terse.
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"malformed URDF '{path}': {exc}. Fix the XML.") from exc
    n_joints = sum(1 for _ in root.iter("joint"))
    if n_joints > MAX_URDF_JOINTS:
        raise RobotModelError(
            f"URDF '{path.name}' has {n_joints} joints, over the limit of {MAX_URDF_JOINTS}: "
            "not a robot arm description"
        )
    _check_inertials(root, path)
    joints = _urdf_joints(root, path)
    for name, info in joints.items():
        if info.velocity is not None and info.velocity < 0:
            raise RobotModelError(
                f"URDF '{path.name}' joint '{name}': velocity limit {info.velocity:g} < 0; give a positive "
                "limit [rad/s or m/s]"
            )
    with _captured_stderr() as native:
        try:
            model = pin.buildModelFromUrdf(str(path))
        except (ValueError, RuntimeError) as exc:
            err: BaseException | None = exc
        else:
            err = None
    parser_errors = [ln.strip()[len("Error:") :].strip() for ln in native() if ln.strip().startswith("Error:")]
    if err is not None:
        said = [ln.strip() for ln in str(err).strip().splitlines() if ln.strip()]
        detail = f" (urdfdom: {parser_errors[0]})" if parser_errors else ""
        raise RobotModelError(
            f"Pinocchio cannot build a model from '{path}': {said[0] if said else type(err).__name__}{detail}"
        ) from err
    if parser_errors:  # the parser dropped an element and went on: the model is not the file
        raise RobotModelError(
            f"URDF '{path.name}': {'; '.join(parser_errors[:2])} (the parser would drop that element "
            "silently and the model would differ from the file); fix the URDF"
        )
    _check_finite_model(model, path)
    return model, joints


@contextlib.contextmanager
def _captured_stderr() -> Iterator[Callable[[], list[str]]]:
    """Capture what C++ code (urdfdom's console_bridge) writes to file descriptor 2 during the
    block, so that its multi-line complaints do not come before our one-line error; yields a
    function returning the captured lines (at most 20)."""
    lines: list[str] = []
    try:
        saved = os.dup(2)
    except OSError:  # no fd 2 (a daemon): nothing to capture
        yield lambda: lines
        return
    with tempfile.TemporaryFile() as tmp:
        try:
            sys.stderr.flush()
            os.dup2(tmp.fileno(), 2)
            yield lambda: lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines += tmp.read(8192).decode("utf-8", "replace").splitlines()[:20]


def _check_finite_model(model: pin.Model, path: Path) -> None:
    """Refuse NaN/inf that Pinocchio read from the URDF (masses, inertias, joint origins):
    the control model (kinematics) and a physics model (MuJoCo) would silently differ."""
    for jid in range(1, model.njoints):
        M = model.jointPlacements[jid]
        if not (np.isfinite(M.translation).all() and np.isfinite(M.rotation).all()):
            raise RobotModelError(
                f"URDF '{path.name}' joint '{model.names[jid]}': its <origin> is not finite (NaN or inf)"
            )
        inertia = model.inertias[jid]
        if not (
            math.isfinite(inertia.mass) and np.isfinite(inertia.lever).all() and np.isfinite(inertia.inertia).all()
        ):
            raise RobotModelError(
                f"URDF '{path.name}': the <inertial> of the link moved by joint '{model.names[jid]}' "
                "is not finite "
                "(NaN or inf mass, origin or inertia); give finite values or remove the <inertial>"
            )
    for f in model.frames:
        if not (np.isfinite(f.placement.translation).all() and np.isfinite(f.placement.rotation).all()):
            raise RobotModelError(f"URDF '{path.name}' frame '{f.name}': its placement is not finite (NaN or inf)")


def _mimic_joints(path: Path) -> dict[str, str]:
    """{mimicking joint: joint it mimics} from the URDF's ``<mimic>`` elements."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    out = {}
    for joint in root.iter("joint"):
        mim = joint.find("mimic")
        if mim is not None:
            out[str(joint.get("name"))] = str(mim.get("joint"))
    return out


def _leaf_links(model: pin.Model) -> list[str]:
    """Names of the links (BODY frames) that no other frame hangs from."""
    parents = {f.parentFrame for i, f in enumerate(model.frames) if i > 0}
    return [f.name for i, f in enumerate(model.frames) if f.type == pin.FrameType.BODY and i not in parents]


def _body_frames(model: pin.Model) -> list[str]:
    return [f.name for f in model.frames if f.type == pin.FrameType.BODY]


def _frame_id(model: pin.Model, name: str) -> int:
    """Id of frame ``name``; the link (BODY frame) when a joint has the same name."""
    if not model.existFrame(name):
        raise UnknownFrameError(unknown_name_message("tip frame", name, _body_frames(model), valid="Valid frames"))
    if model.existFrame(name, pin.FrameType.BODY):
        return int(model.getFrameId(name, pin.FrameType.BODY))
    matches = [i for i, f in enumerate(model.frames) if f.name == name]
    if len(matches) > 1:
        raise UnknownFrameError(
            f"tip frame '{name}' is ambiguous: {len(matches)} non-link frames have that name; "
            f"name a link instead (e.g. {', '.join(_body_frames(model)[-3:])})"
        )
    return matches[0]


@dataclass(frozen=True)
class JointInfo:
    """One controlled joint.

    Attributes:
        name: Joint name in the URDF.
        kind: ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
        lower: Lower position limit [rad or m] (``-inf`` for continuous joints).
        upper: Upper position limit [rad or m] (``+inf`` for continuous joints).
        velocity: Velocity limit [rad/s or m/s]; ``inf`` when the URDF gives none or gives
            ``velocity="0"`` (what CAD exporters write for "unspecified"; a joint that may not
            move is declared ``fixed``, or with lower == upper, which locks it).
    """

    name: str
    kind: str
    lower: float
    upper: float
    velocity: float


@dataclass
class Robot:
    """A serial chain from the model root to ``tip``, on a reduced Pinocchio model.

    Build it with :func:`filtered_ik.load_robot` rather than directly.

    Attributes:
        name: Bundled name or URDF file stem.
        urdf_path: The URDF the model came from.
        package_dirs: Folders that ``package://`` URIs resolve against.
        model: Reduced Pinocchio model (controlled joints only).
        tip: Name of the controlled frame.
        joints: The controlled joints, root to tip.
        locked_joints: Joints of the URDF that are held fixed (not on the chain).
        tip_chosen: True when ``tip`` was not given but chosen automatically (the URDF's only
            leaf link; see :data:`GRIPPER_NAME` for the warning this can bring).
        real_arm: True for a physical arm: controllers then default to settings that keep the
            commands bounded and smooth (URDF position and velocity limits enforced, the
            filtered inverse's Γ matched to dt); False for the paper's Zebra model, which keeps
            the paper's settings (no limits, Γ = 1.5e5).
        default_q0: The default start configuration [rad or m]: for bundled arms a documented
            pose (σ_min of the pose Jacobian ≥ 1e-2, position Jacobian for the 3-DoF Zebra);
            for other URDFs :func:`well_conditioned_start` (inside the limits, the best σ_min
            over a deterministic candidate set).
    """

    name: str
    urdf_path: Path
    package_dirs: tuple[str, ...]
    model: pin.Model
    tip: str
    joints: tuple[JointInfo, ...]
    locked_joints: tuple[str, ...]
    default_q0: np.ndarray
    full_model_lock_ids: tuple[int, ...] = ()
    full_model_reference: np.ndarray = field(default_factory=lambda: np.zeros(0))
    real_arm: bool = True
    tip_chosen: bool = False

    def __post_init__(self) -> None:
        self.tip_frame_id = _frame_id(self.model, self.tip)
        self.lower = np.array([j.lower for j in self.joints])
        self.upper = np.array([j.upper for j in self.joints])
        self.velocity_limit = np.array([j.velocity for j in self.joints])
        self.continuous = np.array([j.kind == "continuous" for j in self.joints])
        self._idx_q = np.array([self.model.joints[i].idx_q for i in range(1, self.model.njoints)])
        self._identity_q = self.model.nq == self.model.nv
        self._qpin = pin.neutral(self.model)
        self._data = self.model.createData()

    # -- structure ---------------------------------------------------------------------------
    @property
    def dof(self) -> int:
        """Number of controlled joints n."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def create_data(self) -> pin.Data:
        """A fresh Pinocchio workspace for this model (one per controller)."""
        return self.model.createData()

    # -- configurations ----------------------------------------------------------------------
    def check_configuration(self, q: object, *, what: str = "q", check_limits: bool = True) -> np.ndarray:
        """Validate ``q`` [rad or m]: length n, finite and (optionally) inside the limits."""
        qa = as_finite_vector(q, self.dof, what)
        if check_limits:
            tol = 1e-9
            bad = np.flatnonzero((qa < self.lower - tol) | (qa > self.upper + tol))
            if bad.size:
                parts = [
                    f"{self.joints[i].name} = {qa[i]:.6g} not in [{self.lower[i]:.6g}, {self.upper[i]:.6g}]"
                    for i in bad
                ]
                raise JointLimitError(
                    f"{what} is outside the joint limits: {'; '.join(parts)}. "
                    f"Pick values inside the limits (e.g. the default q0 "
                    f"{np.array2string(self.default_q0, precision=3, separator=',')})."
                )
        return qa

    def to_pinocchio(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio configuration vector for joint coordinates ``q`` (cos/sin for continuous)."""
        if self._identity_q:
            return q
        qp = self._qpin if out is None else out
        for k, iq in enumerate(self._idx_q):
            if self.continuous[k]:
                qp[iq] = np.cos(q[k])
                qp[iq + 1] = np.sin(q[k])
            else:
                qp[iq] = q[k]
        return qp

    def reach_bound(self) -> tuple[np.ndarray, float]:
        """(centre [m], radius [m]) of a ball the tip never leaves: the first joint's origin
        (it does not move) and the sum of the distances between consecutive joint origins and
        the tip (rigid for revolute joints; a prismatic joint adds its stroke, ``inf`` when
        unlimited). A target outside it is unreachable at any configuration (triangle
        inequality); inside it may still be (the bound is not tight)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.to_pinocchio(self.default_q0.copy()))
        points = [data.oMi[j].translation.copy() for j in range(1, self.model.njoints)]
        points.append(data.oMf[self.tip_frame_id].translation.copy())
        radius = sum(float(np.linalg.norm(b - a)) for a, b in itertools.pairwise(points))
        for j in self.joints:
            if j.kind == "prismatic":
                radius += j.upper - j.lower
        return points[0], radius

    # -- kinematics (Pinocchio) ----------------------------------------------------------------
    def frame_jacobian(self, data: pin.Data, q: np.ndarray) -> np.ndarray:
        """Tip Jacobian (6×n, LOCAL_WORLD_ALIGNED: [linear; angular] in world axes) at ``q``.

        Also updates ``data.oMf[tip_frame_id]`` (the tip pose) in the same forward pass.
        """
        return pin.computeFrameJacobian(
            self.model,
            data,
            self.to_pinocchio(q),
            self.tip_frame_id,
            pin.ReferenceFrame.LOCAL_WORLD_ALIGNED,
        )

    def fk(self, q: object) -> np.ndarray:
        """Tip position p = h(q) in the world frame [m] (Eq. 1)."""
        qa = self.check_configuration(q, check_limits=False)
        pin.framesForwardKinematics(self.model, self._data, self.to_pinocchio(qa))
        return self._data.oMf[self.tip_frame_id].translation.copy()

    def pose(self, q: object) -> pin.SE3:
        """Tip pose in the world frame, a ``pinocchio.SE3`` (a copy): ``.translation`` [m]
        and ``.rotation`` (3×3); ``.homogeneous`` gives the 4×4 matrix."""
        qa = self.check_configuration(q, check_limits=False)
        pin.framesForwardKinematics(self.model, self._data, self.to_pinocchio(qa))
        return pin.SE3(self._data.oMf[self.tip_frame_id])

    def jacobian(self, q: object, task: object = "position") -> np.ndarray:
        """Tip Jacobian at ``q``: 3×n position rows (Eq. 2), 6×n for ``task="pose"``, or the
        rows of a :class:`~filtered_ik.tasks.Task` object (``task.rows(J)``).

        World-aligned: linear rows give ṗ [m/s], angular rows ω [rad/s], both in world axes.
        """
        m = task_rows(task)
        qa = self.check_configuration(q, check_limits=False)
        J = self.frame_jacobian(self._data, qa)
        rows = getattr(task, "rows", None)
        return np.array(rows(J) if callable(rows) else J[:m])

    def manipulability(self, q: object, task: object = "position") -> float:
        """w = sqrt(det(J Jᵀ)) of the task Jacobian (Eq. 11) [m³ for the position task]."""
        return manipulability_of(self.jacobian(q, task))

    def sigma_min(self, q: object, task: object = None) -> float:
        """Smallest singular value of the task Jacobian at ``q`` [SI, m/rad for position rows].

        ``task`` defaults to :func:`conditioning_task` (pose for n ≥ 6, else position); with
        m > n it is the smallest of the n singular values (0 when a joint does nothing).
        """
        J = self.jacobian(q, task or conditioning_task(self.dof))
        return float(np.linalg.svd(np.reshape(J, (-1, self.dof)), compute_uv=False).min())

    def check_task(self, task: object, *, stacklevel: int = 2) -> None:
        """Warn (:class:`~filtered_ik.errors.TaskDimensionWarning`) when ``task`` has more
        dimensions than the chain has joints (pose with n < 6, position with n < 3): the arm
        cannot follow arbitrary targets of that task; controllers then track in the least-
        squares sense and miss whatever the joints cannot reach. Warned rather than refused:
        a target the arm can reach (e.g. recorded from its own motion) is still tracked."""
        m = task_rows(task)
        task = _task_name(task)
        if self.dof < m:
            what = "pose (position + orientation, 6-D)" if m == 6 else "3-D position"
            warnings.warn(
                f"{self.name} has {self.dof} joints but the {task} task has {m} dimensions: it cannot "
                f"track an arbitrary {what} target and will miss wherever the target leaves the "
                f"{self.dof}-D set the arm can reach"
                + (" (use task='position' for a position-only target)" if m == 6 and self.dof >= 3 else "")
                + ".",
                TaskDimensionWarning,
                stacklevel=stacklevel,
            )

    def check_start(self, q0: object, task: object, *, stacklevel: int = 2) -> float:
        """Warn (:class:`~filtered_ik.errors.SingularStartWarning`) when ``q0`` is at or near a
        singular pose of ``task``: σ_min of the task Jacobian below
        :data:`SINGULAR_START_THRESHOLD`. Returns σ_min."""
        s = self.sigma_min(q0, task)
        task = _task_name(task)
        if s < SINGULAR_START_THRESHOLD:
            qa = np.asarray(q0, dtype=float)
            at_default = qa.shape == self.default_q0.shape and np.allclose(qa, self.default_q0, rtol=0, atol=1e-9)
            s_default = s if at_default else self.sigma_min(self.default_q0, task)
            if s_default >= SINGULAR_START_THRESHOLD:
                advice = (
                    "Start elsewhere, e.g. robot.default_q0 = "
                    f"{np.array2string(self.default_q0, precision=3, separator=',')}"
                    f" (σ_min = {s_default:.2e})."
                )
            else:  # the default is singular too: advising it would send the user back where they are
                advice = (
                    f"The default start pose is singular for this task too: the chain likely cannot do the {task} "
                    "task anywhere (a planar chain?); use a task of fewer dimensions or another tip."
                )
            warnings.warn(
                f"{self.name}: the start pose is at or near a singularity of the {task} task "
                f"(σ_min of the Jacobian = {s:.2e} < {SINGULAR_START_THRESHOLD:g}); some task "
                f"directions need very large joint speeds or cannot move. {advice}",
                SingularStartWarning,
                stacklevel=stacklevel,
            )
        return s


def task_rows(task: object) -> int:
    """Rows m of the tip's 6×n frame Jacobian [linear; angular] a task uses: a task object's
    ``m`` (:class:`filtered_ik.tasks.Task`, any subclass), or 3 for ``"position"`` and 6 for
    ``"pose"``."""
    m = getattr(task, "m", None)
    if isinstance(m, int) and not isinstance(m, bool) and 1 <= m <= 6:
        return m
    rows = {"position": 3, "pose": 6}.get(task) if isinstance(task, str) else None
    if rows is None:
        raise InvalidParameterError(
            f"unknown task {task!r}: give 'position', 'pose' or a filtered_ik.tasks.Task object (with m ≤ 6)"
        )
    return rows


def _task_name(task: object) -> str:
    return str(getattr(task, "name", task))


SINGULAR_START_THRESHOLD = 1e-3
"""σ_min of the task Jacobian [SI] under which a run's start pose counts as singular."""


def conditioning_task(n: int) -> str:
    """The task whose Jacobian measures how well-conditioned a pose of an n-joint arm is:
    ``"pose"`` (6×n) for n ≥ 6, ``"position"`` (3×n) otherwise."""
    return "pose" if n >= 6 else "position"


def _halton(count: int, dim: int) -> np.ndarray:
    """The first ``count`` points of the Halton sequence in [0, 1)^dim (deterministic)."""
    primes: list[int] = []
    k = 2
    while len(primes) < dim:
        if all(k % p for p in primes):
            primes.append(k)
        k += 1
    out = np.empty((count, dim))
    for d, base in enumerate(primes):
        for i in range(count):
            f, r, x = 1.0, 0.0, i + 1
            while x > 0:
                f /= base
                r += f * (x % base)
                x //= base
            out[i, d] = r
    return out


START_CANDIDATES = 256
"""Number of Halton candidates searched for a URDF arm's default start pose."""


def well_conditioned_start(model: pin.Model, tip_id: int, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """A deterministic start pose inside the limits with the largest σ_min of the tip Jacobian.

    Candidates, in order: zero (where inside the limits, else mid-range), mid-range, then
    :data:`START_CANDIDATES` Halton points in the central half of each joint range (continuous
    or unlimited revolute joints: [−π/2, π/2]; unlimited prismatic: [−0.25, 0.25] m). Scored by
    σ_min of the 6×n pose Jacobian (3×n position Jacobian when n < 6); the best is returned
    (the first on ties). The candidates stay 1/4 of the range away from every limit.
    """
    n = lower.shape[0]
    finite = np.isfinite(lower) & np.isfinite(upper)
    is_prismatic = np.array(
        [
            "Prismatic" in model.joints[j].shortname() or model.joints[j].shortname().startswith("JointModelP")
            for j in range(1, model.njoints)
        ]
    )
    span = np.where(is_prismatic, 0.25, np.pi / 2)
    lo = np.where(finite, lower, -span)
    hi = np.where(finite, upper, span)
    mid = 0.5 * (lo + hi)
    zero_ok = (lower <= 0.0) & (upper >= 0.0)
    centre = 0.5 * (lo + hi)
    half = 0.25 * (hi - lo)
    grid = centre + (2.0 * _halton(START_CANDIDATES, n) - 1.0) * half
    candidates = np.vstack([np.where(zero_ok, 0.0, mid), mid, grid])
    m = 6 if n >= 6 else 3
    data = model.createData()
    idx_q = [model.joints[j].idx_q for j in range(1, model.njoints)]
    continuous = [model.joints[j].nq == 2 for j in range(1, model.njoints)]
    qp = pin.neutral(model)
    best, best_s = candidates[0], -1.0
    for q in candidates:
        for k, iq in enumerate(idx_q):
            if continuous[k]:
                qp[iq], qp[iq + 1] = np.cos(q[k]), np.sin(q[k])
            else:
                qp[iq] = q[k]
        J = pin.computeFrameJacobian(model, data, qp, tip_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        s = float(np.linalg.svd(np.reshape(J, (6, n))[:m], compute_uv=False).min())
        if s > best_s + 1e-12:
            best, best_s = q, s
    return np.array(best)


def manipulability_of(J: np.ndarray) -> float:
    """w = sqrt(det(J Jᵀ)) [SI], 0 when J has more rows than columns."""
    m, n = J.shape
    if m > n:
        return 0.0
    return float(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)))


def _check_chain_joints(
    full: pin.Model, chain: list[int], xml_joints: dict[str, _UrdfJoint], path: Path, reference: np.ndarray
) -> set[int]:
    """Refuse what Pinocchio would silently accept on the chain (lower > upper, a zero axis);
    return the joints to lock because their URDF limits say lower == upper (held at that value,
    written into ``reference``)."""
    locked = set()
    for jid in chain:
        name = full.names[jid]
        info = xml_joints.get(name)
        if info is None:
            continue
        if info.axis is not None and (len(info.axis) != 3 or not np.all(np.isfinite(info.axis))):
            raise RobotModelError(
                f"URDF '{path.name}' joint '{name}': axis must be 3 finite numbers, got {info.axis}"
            )
        if info.axis is not None and float(np.linalg.norm(info.axis)) < 1e-9:
            raise RobotModelError(
                f"URDF '{path.name}' joint '{name}' has a zero axis (0 0 0): the joint cannot move "
                'anything (J = 0); give its unit axis, e.g. <axis xyz="0 0 1"/>'
            )
        if _joint_kind(full.joints[jid]) == "continuous" or info.lower is None or info.upper is None:
            continue
        if info.lower > info.upper:
            raise RobotModelError(
                f"URDF '{path.name}' joint '{name}': lower limit {info.lower:g} > upper limit {info.upper:g}; "
                "swap them"
            )
        if info.lower == info.upper:
            locked.add(jid)
            reference[full.joints[jid].idx_q] = info.lower
    return locked


def _joint_kind(joint: pin.JointModel) -> str:
    short = joint.shortname()
    if short in _CONTINUOUS_SHORTNAMES:
        return "continuous"
    if "Prismatic" in short or short.startswith("JointModelP"):
        return "prismatic"
    return "revolute"


def build_robot(
    urdf_path: str | Path,
    *,
    tip: str | None = None,
    name: str | None = None,
    package_dirs: Sequence[str] = (),
    default_q0: Sequence[float] | None = None,
    real_arm: bool = True,
) -> Robot:
    """Load a fixed-base serial arm from a URDF file and reduce it to the root→tip chain.

    Args:
        urdf_path: Path of the URDF file.
        tip: Controlled frame; default the single leaf link of the URDF.
        name: Display name; default the file stem.
        package_dirs: Folders for ``package://`` URIs (used when drawing meshes).
        default_q0: Default start configuration [rad or m]; default
            :func:`well_conditioned_start` (inside the limits, largest σ_min of the tip Jacobian
            over a deterministic candidate set). Must be inside the limits.
        real_arm: A physical arm: controllers default to its URDF limits and a dt-matched Γ
            (:attr:`Robot.real_arm`).
    """
    if tip is not None and not isinstance(tip, str):
        raise UnknownFrameError(f"tip must be a frame name (str), got {tip!r}")
    path = Path(urdf_path).expanduser()
    full, xml_joints = _load_urdf_model(path, package_dirs)
    tip_chosen = tip is None
    if tip is None:
        leaves = _leaf_links(full)
        if len(leaves) != 1:
            raise UnknownFrameError(
                f"'{path.name}' has {len(leaves)} leaf links ({', '.join(leaves) or 'none'}); "
                "choose the tip with tip=... (CLI: --tip). Candidate frames: "
                f"{', '.join(_body_frames(full))}"
            )
        tip = leaves[0]
    tip_id = _frame_id(full, tip)

    chain: list[int] = []
    j = full.frames[tip_id].parentJoint
    while j > 0:
        chain.append(j)
        j = full.parents[j]
    chain.reverse()
    if not chain:
        raise RobotModelError(
            f"no moving joint between the root of '{path.name}' and tip '{tip}': nothing to "
            "control. Choose a tip further down the chain: "
            f"{', '.join(_body_frames(full))}"
        )
    mimic = _mimic_joints(path)
    for jid in chain:
        if full.names[jid] in mimic:
            raise RobotModelError(
                f"joint '{full.names[jid]}' on the chain to '{tip}' mimics '{mimic[full.names[jid]]}' "
                "(<mimic> in the URDF): coupled joints are not supported on the controlled chain "
                "(driving it as an independent joint would break the coupling). Choose a tip before "
                "it, or remove the <mimic> and control it as a joint."
            )
    for jid in chain:
        jm = full.joints[jid]
        if jm.nv != 1:
            raise RobotModelError(
                f"joint '{full.names[jid]}' ({jm.shortname()}) has {jm.nv} DoF: only fixed-base "
                "serial arms with 1-DoF joints (revolute, continuous, prismatic) are supported; "
                "a floating base or spherical/planar joint is not."
            )
    if len(chain) > MAX_DOF:
        raise RobotModelError(
            f"the chain from the root of '{path.name}' to '{tip}' has {len(chain)} joints, over the "
            f"limit of {MAX_DOF} (Pinocchio's workspace grows ~32·n³ bytes per controller); choose a "
            "tip closer to the root"
        )
    reference = pin.neutral(full)
    fixed_by_limits = _check_chain_joints(full, chain, xml_joints, path, reference)
    chain = [jid for jid in chain if jid not in fixed_by_limits]
    if not chain:
        raise RobotModelError(
            f"every joint between the root of '{path.name}' and '{tip}' has lower == upper: nothing to control"
        )
    locked = [jid for jid in range(1, full.njoints) if jid not in chain]
    locked_names = tuple(full.names[j] for j in locked)
    unclash_locked_joints(full, locked)
    try:
        model = pin.buildReducedModel(full, locked, reference) if locked else full
    except (ValueError, RuntimeError) as exc:
        raise RobotModelError(
            f"Pinocchio cannot lock the joints off the chain to '{tip}' in '{path.name}': "
            f"{str(exc).splitlines()[0]}"
        ) from exc

    infos = []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        kind = _joint_kind(jm)
        if kind == "continuous":
            lo, hi = -np.inf, np.inf
        else:
            lo = float(model.lowerPositionLimit[jm.idx_q])
            hi = float(model.upperPositionLimit[jm.idx_q])
            if not lo < hi:  # URDF without usable limits
                lo, hi = -np.inf, np.inf
            lo = -np.inf if lo <= -UNLIMITED_POSITION else lo  # ±1e308 and the like: no limit
            hi = np.inf if hi >= UNLIMITED_POSITION else hi
        vel = float(model.velocityLimit[jm.idx_v])  # 0: the URDF gives none (see JointInfo)
        infos.append(JointInfo(model.names[jid], kind, lo, hi, vel if vel > 0 else np.inf))

    lower = np.array([i.lower for i in infos])
    upper = np.array([i.upper for i in infos])
    if default_q0 is None:
        q0 = well_conditioned_start(model, _frame_id(model, tip), lower, upper)
    else:
        q0 = np.asarray(default_q0, dtype=float)
        if q0.shape != (len(infos),):
            raise ShapeError(f"default_q0 has {q0.size} values, the chain has {len(infos)} joints")
        if not np.all(np.isfinite(q0)):
            raise ShapeError(f"default_q0 must be finite, got {q0.tolist()}")
        bad = np.flatnonzero((q0 < lower - 1e-9) | (q0 > upper + 1e-9))
        if bad.size:
            raise JointLimitError(
                "default_q0 is outside the joint limits: "
                + "; ".join(f"{infos[i].name} = {q0[i]:.6g} not in [{lower[i]:.6g}, {upper[i]:.6g}]" for i in bad)
            )
    robot = Robot(
        name=name or path.stem,
        urdf_path=path.resolve(),
        package_dirs=tuple(str(p) for p in package_dirs),
        model=model,
        tip=tip,
        joints=tuple(infos),
        locked_joints=locked_names,
        default_q0=q0,
        full_model_lock_ids=tuple(locked),
        full_model_reference=reference,
        real_arm=bool(real_arm),
        tip_chosen=tip_chosen,
    )
    if tip_chosen:
        _warn_gripper_in_chain(robot, full, chain)
    if default_q0 is None:
        _warn_singular_everywhere(robot)
    return robot


#: Position limits at or beyond this magnitude [rad or m] mean "no limit" (URDFs write ±1e308,
#: ±1e16 or ±3.4e38 for that; as numbers they overflow every range computed from them).
UNLIMITED_POSITION = 1e6
#: Joint names that look like a gripper's (a jaw or finger pulled into an arm's chain).
GRIPPER_NAME = re.compile(r"grip|finger|jaw|claw|hand|gripper|knuckle|mover", re.IGNORECASE)


def unclash_locked_joints(model: pin.Model, locked: Sequence[int]) -> None:
    """Rename (in ``model``) each joint of ``locked`` whose name is also a link's, with its
    joint frame, to ``NAME__joint``: ``pin.buildReducedModel`` looks locked joints up by name
    and fails on the clash ("Several frames match the filter"; anymal_c's legs, b1-z1)."""
    bodies = {f.name for f in model.frames if f.type == pin.FrameType.BODY}
    for jid in locked:
        name = model.names[jid]
        if name not in bodies:
            continue
        new = f"{name}__joint"
        for i, f in enumerate(model.frames):
            if f.type == pin.FrameType.JOINT and f.name == name and f.parentJoint == jid:
                model.frames[i].name = new
        model.names[jid] = new


def _warn_gripper_in_chain(robot: Robot, full: pin.Model, chain: Sequence[int]) -> None:
    """The tip was chosen automatically (the URDF's single leaf): warn when the chain to it
    runs through joints named like a gripper's, naming the link before the first of them."""
    for jid in chain:
        if GRIPPER_NAME.search(full.names[jid]):
            before = full.frames[full.frames[full.getFrameId(full.names[jid], pin.FrameType.JOINT)].parentFrame]
            warnings.warn(
                f"{robot.name}: the tip '{robot.tip}' was chosen automatically (the URDF's only leaf link) and "
                f"its chain runs through joint '{full.names[jid]}', which looks like a gripper's: the arm is "
                f"controlled as {robot.dof} joints ({', '.join(robot.joint_names)}). If the gripper is not part "
                f"of the arm, choose the tip before it: tip='{before.name}' (CLI: --tip {before.name}).",
                ChainWarning,
                stacklevel=4,
            )
            return


def _warn_singular_everywhere(robot: Robot) -> None:
    """Warn when the best of the sampled start candidates is singular: the chain cannot move
    its tip along some direction of its task anywhere (e.g. a planar arm given 3-D positions)."""
    task = conditioning_task(robot.dof)
    s = robot.sigma_min(robot.default_q0, task)
    if s < SINGULAR_START_THRESHOLD:
        warnings.warn(
            f"{robot.name}: the chain to '{robot.tip}' is singular for the {task} task at every one of the "
            f"{START_CANDIDATES + 2} configurations sampled (best σ_min = {s:.1e}): some {task} direction cannot "
            "be moved anywhere (a planar chain?). Controllers will miss targets off the reachable set; a task "
            "of fewer dimensions, or another tip, fits this chain.",
            ChainWarning,
            stacklevel=4,
        )
