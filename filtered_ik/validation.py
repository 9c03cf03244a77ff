"""Input checks shared by the public API: finite arrays of the right shape, positive scalars."""

from __future__ import annotations

import math
import numbers
import re

import numpy as np

from .errors import InvalidParameterError, NonFiniteError, ShapeError

#: Shortest and longest control period accepted everywhere (API, CLI, plants) [s].
MIN_DT, MAX_DT = 1e-6, 1.0
#: Longest command latency a plant accepts [ticks] (its FIFO is latency × n floats: 48 MB at n = 6).
MAX_LATENCY_TICKS = 1_000_000
#: Longest number text parsed [characters]: a 400-digit literal is refused, not printed in full.
MAX_NUMBER_CHARS = 64
_DECIMAL = re.compile(  # ASCII digits only: float() also takes '١' and '１'
    r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|[+-]?(?:inf|infinity|nan)", re.IGNORECASE
)
_LONG_DIGITS = re.compile(r"\d{25,}")


def shorten_numbers(text: str) -> str:
    """``text`` with every run of 25 or more digits shortened to ``1234567890…(400 digits)``."""
    return _LONG_DIGITS.sub(lambda m: f"{m[0][:10]}…({len(m[0])} digits)", text)


def parse_number(text: object, what: str) -> float:
    """A number written as decimal text (``1``, ``-0.5``, ``1e-3``, ``inf``), strictly.

    Refused (:class:`InvalidParameterError`): what :func:`float` would also take but a data
    file or command line should not mean — ``0_4`` (digit separators), hex, surrounding junk,
    text over :data:`MAX_NUMBER_CHARS` characters — and anything that is not a string.
    """
    if not isinstance(text, str):
        raise InvalidParameterError(f"{what} must be a number written as text, got {type(text).__name__}")
    s = text.strip()
    if len(s) > MAX_NUMBER_CHARS:
        raise InvalidParameterError(
            f"{what}: a number of {len(s)} characters ('{shorten_numbers(s[:20])}…'); at most {MAX_NUMBER_CHARS}"
        )
    if not _DECIMAL.fullmatch(s):
        raise InvalidParameterError(
            f"{what}: '{shorten_numbers(_clip(s))}' is not a number (write decimals such as 0.25 or -1e-3)"
        )
    return float(s)


def real_number(value: object, what: str, expected: str = "a real number") -> float:
    """``value`` as a float when it is a real number (int, float, numpy integer/float), else
    :class:`InvalidParameterError`: ``True``, ``"1e5"``, ``1+0j`` and ``None`` are not numbers
    here (they used to be taken as 1.0, 1e5 and the real part)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        kind = "" if isinstance(value, str) else f" ({type(value).__name__})"
        raise InvalidParameterError(f"{what} must be {expected}, got {shorten_numbers(_clip(repr(value)))}{kind}")
    try:
        return float(value)
    except OverflowError:  # a 400-digit int
        raise InvalidParameterError(f"{what} is too large for a float: {shorten_numbers(str(value))}") from None


def _describe(value: object) -> str:
    text = repr(value)
    return f"{type(value).__name__} {shorten_numbers(_clip(text))}"


def _has_non_real(value: object, budget: int = 10_000) -> bool:
    """True when a (nested) list/tuple holds a bool, a string, bytes or a complex number
    (numpy would turn them into 1.0, a float or raise a confusing error)."""
    stack = [value]
    seen = 0
    while stack and seen < budget:
        x = stack.pop()
        seen += 1
        if isinstance(x, (list, tuple)):
            stack.extend(x)
        elif isinstance(x, (bool, np.bool_, str, bytes, complex, np.complexfloating)):
            return True
    return False


def as_real_array(value: object, what: str) -> np.ndarray:
    """``value`` as a float array when it holds real numbers only: booleans, strings and
    complex numbers (as arrays or inside lists) are refused with :class:`InvalidParameterError`
    (numpy would take ``True`` as 1.0, ``"1e5"`` as 1e5 and drop an imaginary part)."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            raise InvalidParameterError(f"{what} must hold real numbers, got an array of dtype {value.dtype}")
        return np.asarray(value, dtype=float)
    if isinstance(value, (str, bytes, bool, np.bool_, complex, np.complexfloating)):
        raise InvalidParameterError(f"{what} must hold real numbers, got {_describe(value)}")
    if isinstance(value, (list, tuple)) and _has_non_real(value):
        raise InvalidParameterError(f"{what} must hold real numbers only (no True/False, text or complex)")
    try:
        return np.asarray(value, dtype=float)
    except OverflowError:  # an int of hundreds of digits
        raise InvalidParameterError(f"{what}: a number too large for a float ({_describe(value)})") from None
    except (TypeError, ValueError):  # an object, a dict, a ragged list …
        raise InvalidParameterError(
            f"{what} must be a number or an array of numbers, got {_describe(value)}"
        ) from None


def control_period(dt: object, what: str = "dt (control period)") -> float:
    """The one rule for a control period: a real number in [:data:`MIN_DT`, :data:`MAX_DT`] [s]
    (1 µs … 1 s), used by the API (controllers, plants) and the CLI (``--dt``) alike."""
    x = real_number(dt, what)
    if not (math.isfinite(x) and MIN_DT <= x <= MAX_DT):
        raise InvalidParameterError(
            f"{what} must be in [{MIN_DT:g}, {MAX_DT:g}] s (1 µs … 1 s), got {shorten_numbers(repr(x))}"
        )
    return x


def _numeric_array(value: object, what: str, expected: str) -> np.ndarray:
    """:func:`as_real_array`, with anything numpy cannot read as numbers (ragged lists, text)
    refused as a :class:`ShapeError` "``what`` must be ``expected``, got …"."""
    try:
        return as_real_array(value, what)
    except InvalidParameterError:
        raise
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{what} must be {expected}, got {_describe(value)}") from exc


def as_finite_vector(value: object, size: int, what: str) -> np.ndarray:
    """``value`` as a float vector of length ``size``, or a specific error saying what is wrong."""
    arr = _numeric_array(value, what, f"a vector of {size} numbers")
    if arr.ndim != 1 or arr.shape[0] != size:
        raise ShapeError(f"{what} must have shape ({size},), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{what} must be finite, got {_clip(str(arr.tolist()), 200)}")
    return arr


def as_finite_matrix(value: object, shape: tuple[int, int] | None, what: str) -> np.ndarray:
    """``value`` as a finite 2-D float array (of ``shape`` when given)."""
    arr = _numeric_array(value, what, "a 2-D array of numbers")
    if arr.ndim != 2 or (shape is not None and arr.shape != shape):
        want = f"shape {shape}" if shape is not None else "a 2-D array"
        raise ShapeError(f"{what} must have {want}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{what} must be finite (no NaN or inf)")
    return arr


def positive(value: object, what: str, unit: str = "") -> float:
    """``value`` as a finite float > 0, else :class:`InvalidParameterError` (``True``,
    ``"1e5"`` and complex numbers are not numbers here, see :func:`real_number`)."""
    x = real_number(value, what, "a positive number")
    if not math.isfinite(x) or x <= 0.0:
        u = f" [{unit}]" if unit else ""
        raise InvalidParameterError(f"{what} must be finite and > 0{u}, got {x!r}")
    return x


def non_negative(value: object, what: str, unit: str = "") -> float:
    """``value`` as a finite float >= 0, else :class:`InvalidParameterError` (see :func:`real_number`)."""
    x = real_number(value, what, "a number >= 0")
    if not math.isfinite(x) or x < 0.0:
        u = f" [{unit}]" if unit else ""
        raise InvalidParameterError(f"{what} must be finite and >= 0{u}, got {x!r}")
    return x


def choice(value: str, options: tuple[str, ...], what: str) -> str:
    """``value`` if it is one of ``options``, else an error listing them."""
    if not isinstance(value, str):
        raise InvalidParameterError(
            f"{what} must be one of {', '.join(options)} (a name), got {type(value).__name__}"
        )
    if value not in options:
        raise InvalidParameterError(unknown_name_message(what, str(value), options))
    return value


#: Largest ‖RᵀR − I‖_max and |det R − 1| accepted for a rotation matrix (rounding of
#: quaternion or Euler conversions and of a few products in float64 stays far below).
ROTATION_TOLERANCE = 1e-6


def as_rotation(value: object, what: str) -> np.ndarray:
    """``value`` as a finite 3×3 rotation matrix (RᵀR = I, det R = +1), else a specific error.

    A scaled matrix (3·I), a reflection (det R = −1) or a shear is refused with
    :class:`InvalidParameterError`; a wrong shape with :class:`ShapeError`; NaN/inf with
    :class:`NonFiniteError`. Cost: one 3×3 product and determinant.
    """
    R = as_finite_matrix(value, (3, 3), what)
    ortho = float(np.abs(R.T @ R - np.eye(3)).max())
    det = float(np.linalg.det(R))
    if ortho > ROTATION_TOLERANCE or abs(det - 1.0) > ROTATION_TOLERANCE:
        kind = "a reflection (det R = −1)" if det < 0 and ortho <= ROTATION_TOLERANCE else "not orthonormal"
        raise InvalidParameterError(
            f"{what} must be a rotation matrix (RᵀR = I, det R = +1); it is {kind}: "
            f"max|RᵀR − I| = {ortho:.3g}, det R = {det:.6g}"
        )
    return np.ascontiguousarray(R)  # one memory layout for the compiled kernels


def as_rotations(value: object, count: int, what: str) -> np.ndarray:
    """``value`` as (count, 3, 3) rotation matrices (see :func:`as_rotation`), vectorised."""
    try:
        R = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{what} must be an array of 3×3 rotation matrices") from exc
    if R.shape != (count, 3, 3):
        raise ShapeError(f"{what} must have shape ({count}, 3, 3), got shape {R.shape}")
    if not np.isfinite(R).all():
        raise NonFiniteError(f"{what} must be finite (no NaN or inf)")
    if count == 0:
        return R
    ortho = np.abs(np.einsum("kji,kjl->kil", R, R) - np.eye(3)).max(axis=(1, 2))
    det = np.linalg.det(R)
    bad = np.flatnonzero((ortho > ROTATION_TOLERANCE) | (np.abs(det - 1.0) > ROTATION_TOLERANCE))
    if bad.size:
        k = int(bad[0])
        as_rotation(R[k], f"{what}[{k}]")
    return R


def as_pose_matrix(value: object, what: str) -> tuple[np.ndarray, np.ndarray]:
    """(position [m], rotation) of a 4×4 homogeneous transform; the bottom row must be [0, 0, 0, 1]."""
    T = as_finite_matrix(value, (4, 4), what)
    if np.abs(T[3] - np.array([0.0, 0.0, 0.0, 1.0])).max() > ROTATION_TOLERANCE:
        raise InvalidParameterError(
            f"{what} must be a homogeneous transform with bottom row [0, 0, 0, 1], got {T[3].tolist()}"
        )
    return T[:3, 3].copy(), as_rotation(T[:3, :3], f"the rotation of {what}")


def as_pose_target(value: object, what: str = "p_des") -> tuple[np.ndarray, np.ndarray]:
    """(position [m], rotation) of a pose target: a ``pinocchio.SE3`` (anything with
    ``translation`` and ``rotation``) or a 4×4 homogeneous matrix, each checked."""
    if hasattr(value, "translation") and hasattr(value, "rotation"):
        p = as_finite_vector(np.array(value.translation), 3, f"the translation of {what}")
        return p, as_rotation(np.array(value.rotation), f"the rotation of {what}")
    try:
        shape = np.shape(value)  # type: ignore[call-overload]
    except ValueError:  # ragged, e.g. a (p, quat) tuple
        shape = None
    if shape != (4, 4):
        raise ShapeError(
            f"{what} for the pose task must be a pinocchio.SE3 or a 4×4 homogeneous matrix, got "
            + ("a ragged sequence (a (p, quat) pair?)" if shape is None else f"shape {shape}")
            + "; build one with pinocchio.SE3(R, p) or pinocchio.XYZQUATToSE3([x, y, z, qx, qy, qz, qw])"
        )
    return as_pose_matrix(value, what)


def _clip(text: str, limit: int = 60) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def unknown_name_message(
    what: str, name: str, options: list[str] | tuple[str, ...], shown: int = 12, valid: str = "Valid"
) -> str:
    """ "unknown WHAT 'name'. Did you mean …? Valid: …" with at most ``shown`` options listed
    (close matches from :mod:`difflib` first), so a tree of thousands of frames gives one
    short line."""
    import difflib

    opts = list(dict.fromkeys(options))
    close = difflib.get_close_matches(name, opts, n=3, cutoff=0.5)
    msg = f"unknown {what} '{_clip(name)}'."
    if close:
        msg += f" Did you mean {' or '.join(repr(c) for c in close)}?"
    listed = ", ".join(_clip(o, 40) for o in opts[:shown])
    more = f", … ({len(opts) - shown} more)" if len(opts) > shown else ""
    return f"{msg} {valid}: {listed}{more}"


_NUMBER = re.compile(r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?|[+-]?inf|nan", re.IGNORECASE)
_ON = ("on", "true", "yes")
_OFF = ("off", "false", "no")


def option_value(text: str, what: str) -> bool | float | str:
    """A ``key=value`` option's value from text: ``on``/``off`` (or true/false, yes/no) → bool,
    a plain decimal number (``1e3``, ``-0.5``; no ``_`` separators, no hex) → float, which must
    be finite, anything else → the text itself (a law name, a solver …), for the constructor
    that receives it to validate; text holding ``=`` is refused (options are separated by
    ``:``, a ``,`` there would hand the rest of the line to the constructor as text). ``what``
    names the option in messages."""
    t = text.strip()
    if "=" in t:  # "a=1,b=2": a comma where the next option needed a colon
        raise InvalidParameterError(
            f"{what}={_clip(t)}: options are separated by ':', e.g. NAME:a=1:b=2 (not NAME:a=1,b=2)"
        )
    if t.lower() in _ON:
        return True
    if t.lower() in _OFF:
        return False
    if _NUMBER.fullmatch(t):
        x = float(t)
        if not math.isfinite(x):
            raise InvalidParameterError(f"{what}={_clip(t)}: expected a finite number")
        return x
    if not t:
        raise InvalidParameterError(f"{what}= has no value: give key=value")
    return t


def named_options(text: str, what: str) -> tuple[str, dict[str, bool | float | str]]:
    """``"NAME:key=value:key=value"`` → (NAME, {key: :func:`option_value`}); ``-`` in keys
    becomes ``_``. ``what`` names the argument in messages (e.g. ``--limit``)."""
    name, *opts = text.strip().split(":")
    if not name.strip():
        raise InvalidParameterError(f"{what} '{_clip(text)}': give a name first, e.g. NAME:key=value")
    if "=" in name:  # "dls:alpha0=0.01,w0=1" split at the comma: an option left without its name
        raise InvalidParameterError(
            f"{what} '{_clip(text)}' is an option without a name: options follow their name with ':' "
            "(e.g. dls:alpha0=0.01:w0=1), ',' separates names"
        )
    out: dict[str, bool | float | str] = {}
    for opt in opts:
        key, sep, value = opt.partition("=")
        if not sep or not key.strip() or not value.strip():
            raise InvalidParameterError(
                f"{what} '{_clip(text)}': options are key=value after the name, e.g. {name.strip()}:gain=0.5"
            )
        k = key.strip().replace("-", "_")
        out[k] = option_value(value, f"{name.strip()}:{k}")
    return name.strip(), out


def plain_data(value: object) -> object:
    """A numpy scalar as its Python number, a numpy array as (nested) lists: the forms JSON and
    MessagePack store (a serialiser's ``default`` hook); :class:`TypeError` naming the type of
    anything else."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(type(value).__name__)


class FrozenArray(np.ndarray):
    """A read-only array of a validated setting (a limit's bounds, a gain matrix) whose write
    error says how to change the setting: ``lim.limit[0] = nan`` and ``lim.limit *= 2`` raise
    :class:`InvalidParameterError` with the advice given to :func:`frozen` (build a new object:
    its constructor checks the new value) instead of writing past the check.

    Arithmetic on it gives plain arrays, copies (``arr.copy()``) are writable plain-numpy
    behaviour, and the read-only flag survives pickling and ``copy.deepcopy``. Writes that go
    through numpy functions rather than the array (``np.copyto(arr, x)``) are refused by
    numpy's own read-only check (a ``ValueError``, without the advice)."""

    advice: str = "this array is read-only"
    """What the write error says: how to change the setting."""

    def __array_finalize__(self, obj: object) -> None:
        self.advice = getattr(obj, "advice", FrozenArray.advice)

    def refusal(self) -> InvalidParameterError:
        """The error a write raises (:attr:`advice`)."""
        return InvalidParameterError(self.advice)

    def __setitem__(self, key: object, value: object) -> None:
        if not self.flags.writeable:
            raise self.refusal()
        super().__setitem__(key, value)  # type: ignore[call-overload]

    def __array_ufunc__(self, ufunc: np.ufunc, method: str, *inputs: object, **kwargs: object) -> object:
        out = kwargs.get("out")
        if out is not None:
            outs = out if isinstance(out, tuple) else (out,)
            for o in outs:
                if isinstance(o, FrozenArray) and not o.flags.writeable:
                    raise o.refusal()
            kwargs["out"] = tuple(o.view(np.ndarray) if isinstance(o, np.ndarray) else o for o in outs)
        plain = tuple(i.view(np.ndarray) if isinstance(i, FrozenArray) else i for i in inputs)
        return getattr(ufunc, method)(*plain, **kwargs)

    def __reduce__(self) -> tuple[object, tuple[np.ndarray, str]]:
        return frozen, (np.array(self), self.advice)

    def __copy__(self) -> FrozenArray:
        return self

    def __deepcopy__(self, memo: object) -> FrozenArray:
        return self


def frozen(value: np.ndarray, advice: str) -> FrozenArray:
    """A read-only copy of ``value`` (:class:`FrozenArray`), whose write error is ``advice``
    (say how to change the setting, e.g. "build a new VelocityLimit(robot, ...)"). The copy
    is taken so that the caller's array stays theirs and a later change to it cannot reach the
    validated value; its read-only flag cannot be set back (the data is a read-only view)."""
    base = np.array(value, dtype=float, copy=True)
    base.setflags(write=False)
    out = base.view(FrozenArray)
    out.advice = advice
    out.setflags(write=False)
    return out
