"""Limits named in text, for the command line and the benchmark: ``KIND[:key=value…]``.

``KIND`` is a built-in kind (``position``, ``velocity``, ``acceleration``), a kind a package
registers under the entry-point group ``filtered_ik.limits`` (``name = "pkg.module:Class"``),
or the dotted path of a :class:`~filtered_ik.limits.Limit` subclass (``pkg.module.Class``).
The class is built as ``Class(robot, **options)``, e.g. ``position:margin=0.05``,
``velocity:scale=0.5``, ``acceleration:acceleration=10``. Importing a dotted path runs that
module's code: the same trust as the user's own Python environment (docs/threat-model.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ..errors import InvalidParameterError
from ..plugins import load_class
from ..robot.model import Robot
from ..validation import named_options
from .base import Limit
from .joint import AccelerationLimit, PositionLimit, VelocityLimit

BUILTIN_KINDS: dict[str, type[Limit]] = {
    "position": PositionLimit,
    "velocity": VelocityLimit,
    "acceleration": AccelerationLimit,
}
ENTRY_POINT_GROUP = "filtered_ik.limits"


def limit_kind(name: str) -> type[Limit]:
    """The :class:`Limit` subclass a spec's KIND names (see the module)."""
    if name in BUILTIN_KINDS:
        return BUILTIN_KINDS[name]
    cls: type[Limit] = load_class(name, ENTRY_POINT_GROUP, Limit, "limit kind", tuple(BUILTIN_KINDS))
    return cls


def build_limit(spec: str, robot: Robot) -> Limit:
    """One limit from ``KIND[:key=value…]`` for ``robot``."""
    name, options = named_options(spec, "--limit")
    factory: Callable[..., Limit] = limit_kind(name)  # built as Class(robot, **options)
    try:
        return factory(robot, **options)
    except TypeError as exc:
        raise InvalidParameterError(f"--limit '{spec}': {exc}") from None


def build_limits(specs: Sequence[str], robot: Robot) -> list[Limit]:
    """The limits of several specs, in order (earlier ones take priority, see
    :func:`~filtered_ik.limits.combine_bounds`)."""
    return [build_limit(s, robot) for s in specs]
