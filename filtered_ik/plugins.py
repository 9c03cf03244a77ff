"""User classes named in text: a dotted path ``pkg.module.Class`` or a name an installed package
registers under an entry-point group. The CLI and the benchmark use it for controllers
(group ``filtered_ik.controllers``), tasks (``filtered_ik.tasks``) and limits
(``filtered_ik.limits``). Importing a module runs its code: the same trust as the user's own
Python environment (docs/threat-model.md)."""

from __future__ import annotations

import importlib
from importlib import metadata
from typing import Any

from .errors import InvalidParameterError


def registered(group: str) -> dict[str, str]:
    """{name: "module:attr"} of the entry points of ``group`` in the installed packages."""
    return {ep.name: ep.value for ep in metadata.entry_points(group=group)}


def load_class(name: str, group: str, base: type, what: str, known: tuple[str, ...] = ()) -> Any:
    """The subclass of ``base`` that ``name`` designates: an entry point of ``group`` or a
    dotted path ``pkg.module.Class``; a clear :class:`InvalidParameterError` otherwise
    (``known``: the built-in names, listed in the message)."""
    from .validation import unknown_name_message

    plugins = registered(group)
    target = plugins.get(name)
    if target is not None:
        module, _, attr = target.partition(":")
    elif "." in name.strip(".") and all(part.isidentifier() for part in name.split(".")):
        module, _, attr = name.rpartition(".")
    else:
        raise InvalidParameterError(
            unknown_name_message(what, name, [*known, *plugins])
            + f" (or the dotted path pkg.module.Class of a {base.__name__} subclass, or an entry point of {group})"
        )
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError, ValueError) as exc:
        raise InvalidParameterError(f"{what} '{name}': cannot import {module}.{attr} ({exc})") from None
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise InvalidParameterError(
            f"{what} '{name}' is {cls!r}, not a {base.__module__}.{base.__name__} subclass"
        )
    return cls
