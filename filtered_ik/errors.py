"""Exceptions raised by filtered-ik.

Every error the package raises on bad input derives from :class:`FilteredIKError`, so a caller
can catch one type. Each message says what was wrong and what would be right.
"""

from __future__ import annotations

from typing import Any


class FilteredIKError(Exception):
    """Base class of every error raised by filtered-ik."""


class InvalidParameterError(FilteredIKError, ValueError):
    """A gain, period, duration or option is out of its valid range or of the wrong kind."""


class ShapeError(FilteredIKError, ValueError):
    """An array has the wrong shape for what it is used with."""


class NonFiniteError(FilteredIKError, ValueError):
    """An input or an intermediate value contains NaN or infinity."""


class UnstableStepError(FilteredIKError):
    """An explicit integrator was asked for a step it cannot take stably."""


class RobotModelError(FilteredIKError):
    """A robot description cannot be loaded or used (missing/malformed URDF, no serial chain)."""


class UnknownRobotError(RobotModelError, KeyError):
    """A robot name is neither bundled nor a path to a URDF file."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class UnknownFrameError(RobotModelError, KeyError):
    """A frame (tip) name does not exist in the model."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class JointLimitError(FilteredIKError, ValueError):
    """A joint configuration lies outside the joint limits."""


class TrajectoryError(FilteredIKError, ValueError):
    """A trajectory is ill-defined (bad waypoint file, non-monotonic times, non-finite values)."""


class OutputError(FilteredIKError, OSError):
    """An output file cannot be written."""


class FilteredIKWarning(UserWarning):
    """Base class of the warnings filtered-ik issues (a run goes ahead, but likely not as meant)."""


class SingularStartWarning(FilteredIKWarning):
    """A run starts at or near a singular pose of its task."""


class ChainWarning(FilteredIKWarning):
    """The controlled chain is likely not the one meant (a gripper joint in it, chosen
    automatically) or cannot do its task anywhere (singular at every sampled configuration)."""


class TaskDimensionWarning(FilteredIKWarning):
    """The task has more dimensions than the arm has joints: it cannot be tracked in general."""


class KernelCacheWarning(FilteredIKWarning):
    """The compiled kernels' disk cache folder is not private to this user (owned by someone
    else, writable by others, a symbolic link, or not a folder): it is not used, and the
    kernels are compiled in memory for this process only."""


class UnsafeMeshPathError(RobotModelError, PermissionError):
    """A URDF names a mesh file outside its package roots (its own folder, the package folders
    given or found next to it), or in a refused form (``model://``, ``file://``, an absolute
    path, a NUL). Refused before anything opens it."""


class ConcurrentUseError(FilteredIKError, RuntimeError):
    """A controller was stepped from two threads at once (controllers are not thread-safe:
    give each thread its own controller)."""


class ResourceLimitError(FilteredIKError, MemoryError):
    """A run, model or file would need more memory than is available or allowed."""


class TeleopError(FilteredIKError):
    """The teleoperation page cannot start or serve (viser missing, its access check unavailable)."""


class PlantError(FilteredIKError):
    """A physics plant cannot be built or run as asked (missing engine, model without dynamics)."""


class UnstableServoError(PlantError, UnstableStepError):
    """A joint servo's gains are too stiff for its physics step: the discrete loop would diverge."""


class ServoFaultError(PlantError):
    """A joint servo's safety stop ended the run, as a real arm's controller would (the Franka's
    reflexes and motion aborts, the UR's protective stop): a following error, a joint speed or a
    torque rate over its limit.

    Attributes:
        time: Simulated time of the fault [s].
        joint: Name of the joint that tripped it.
        cause: ``"following error"``, ``"joint speed"`` or ``"torque rate"``.
        value: The measured quantity [rad, rad/s or N·m/s].
        limit: The limit it exceeded, same unit.
    """

    def __init__(self, time: float, joint: str, cause: str, value: float, limit: float, hint: str = "") -> None:
        self.time, self.joint, self.cause = float(time), joint, cause
        self.value, self.limit, self.hint = float(value), float(limit), hint
        message = f"fault: {cause} on joint {joint} at t = {self.time:.3f} s ({value:.4g} > limit {limit:.4g})"
        super().__init__(message + (f"; {hint}" if hint else ""))

    def __reduce__(self) -> tuple[type, tuple[float, str, str, float, float, str]]:  # picklable (workers)
        return (type(self), (self.time, self.joint, self.cause, self.value, self.limit, self.hint))

    @property
    def stop_reason(self) -> str:
        """``"fault: <cause> on joint <name> at t = … s"``: the run log's stop reason."""
        return f"fault: {self.cause} on joint {self.joint} at t = {self.time:.3f} s"


class LogSizeError(OutputError):
    """A log archive is too large, or its headers disagree with its contents."""


class DivergedError(PlantError):
    """A plant's configuration left its sanity bound (``KinematicPlant(diverged_at=...)``):
    the run is stopped as diverged."""


class SimulationError(FilteredIKError):
    """A run stopped early; ``log`` holds the steps completed (``log.partial`` is True)."""

    def __init__(self, message: str, log: Any) -> None:
        super().__init__(message)
        self.log = log
        """The :class:`~filtered_ik.sim.log.SimulationLog` of the ticks run."""


class SimulationInterrupted(KeyboardInterrupt):
    """Ctrl-C during :func:`~filtered_ik.simulate`; ``log`` holds the steps completed, marked
    partial (a ``KeyboardInterrupt``, so a plain Ctrl-C handler still sees it)."""

    def __init__(self, log: Any) -> None:
        super().__init__("interrupted")
        self.log = log


class ViewerError(FilteredIKError):
    """The meshcat viewer could not be started or used."""


class BrowserError(FilteredIKError):
    """Headless Chromium is missing or did not produce a screenshot."""


class ServoError(FilteredIKError):
    """The servo (:mod:`filtered_ik.servo`) cannot be built or run as asked."""


class CommandError(ServoError, ValueError):
    """A streamed servo command is malformed (wrong shape, unknown frame, not a pose);
    well-formed commands that are late, out of order or non-finite are dropped, not raised."""


class RobotInterfaceError(ServoError):
    """The robot behind a servo interface is unreachable, dead or answered garbage."""


class CommandStreamError(ServoError, ValueError):
    """A scripted command stream (file or generator) is malformed or too large."""


class ProtocolMessageError(RobotInterfaceError, ValueError):
    """A message between a servo and a robot process is not msgpack, not a map, carries the wrong
    session token or malformed fields (it is ignored and counted, never applied)."""


class CompiledPathWarning(FilteredIKWarning, RuntimeWarning):
    """The compiled kernels could not be loaded or compiled; the numpy path is used."""


class GeometryError(RobotModelError):
    """The robot's geometry cannot be loaded or drawn."""
