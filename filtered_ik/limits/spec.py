"""Limits named in text, for the command line and the benchmark: ``KIND[:key=value…]``.

``KIND`` is a built-in kind (``position``, ``velocity``, ``acceleration``), a kind a package
registers under the entry-point group ``filtered_ik.limits`` (``name = "pkg.module:Class"``),
or the dotted path of a :class:`~filtered_ik.limits.Limit` subclass (``pkg.module.Class``).
The class is built as ``Class(robot, **options)``, e.g. ``position:margin=0.05``,
``velocity:scale=0.5``, ``acceleration:acceleration=10``. Importing a dotted path runs that
module's code: the same trust as the user's own Python environment (docs/threat-model.md).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from importlib import metadata

from ..errors import InvalidParameterError
from ..robot.model import Robot
from ..validation import named_options, unknown_name_message
from .base import Limit
from .joint import AccelerationLimit, PositionLimit, VelocityLimit

BUILTIN_KINDS: dict[str, type[Limit]] = {
    "position": PositionLimit,
    "velocity": VelocityLimit,
    "acceleration": AccelerationLimit,
}
ENTRY_POINT_GROUP = "filtered_ik.limits"


def plugin_kinds() -> dict[str, str]:
    """Kinds registered by installed packages: {name: "module:attr"}."""
    return {ep.name: ep.value for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


def limit_kind(name: str) -> type[Limit]:
    """The :class:`Limit` subclass a spec's KIND names (see the module)."""
    if name in BUILTIN_KINDS:
        return BUILTIN_KINDS[name]
    plugins = plugin_kinds()
    target = plugins.get(name)
    if target is not None:
        module, _, attr = target.partition(":")
    elif "." in name:
        module, _, attr = name.rpartition(".")
    else:
        raise InvalidParameterError(
            unknown_name_message("limit kind", name, [*BUILTIN_KINDS, *plugins], valid="Valid kinds")
            + " (or a dotted path pkg.module.Class of a Limit subclass)"
        )
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise InvalidParameterError(f"limit kind '{name}': cannot import {module}.{attr} ({exc})") from None
    if not (isinstance(cls, type) and issubclass(cls, Limit)):
        raise InvalidParameterError(f"limit kind '{name}' is {cls!r}, not a filtered_ik.limits.Limit subclass")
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
