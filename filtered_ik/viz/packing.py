"""MessagePack bytes of meshcat commands, with the ``msgpack`` package.

meshcat's own client packs with the pure-Python ``umsgpack``; an animation of a 30 s replay
takes ~1 s that way. ``msgpack`` (C) packs the same objects; meshcat's extension types
(typed arrays: Float32Array = 0x17, Uint8Array = 0x12, …) are carried over as
``msgpack.ExtType`` so the page decodes them to three.js typed arrays.
"""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np

from ..validation import plain_data

#: meshcat's MessagePack extension code of a Float32Array.
FLOAT32_ARRAY = 0x17


def float32_array(a: np.ndarray) -> msgpack.ExtType:
    """``a`` flattened (C order) as a little-endian Float32Array extension object."""
    return msgpack.ExtType(FLOAT32_ARRAY, np.ascontiguousarray(a, dtype="<f4").tobytes())


def _default(obj: Any) -> Any:
    import umsgpack

    if isinstance(obj, umsgpack.Ext):
        return msgpack.ExtType(obj.type, obj.data)
    if isinstance(obj, tuple):
        return list(obj)
    try:
        return plain_data(obj)
    except TypeError:
        raise TypeError(f"cannot pack {type(obj).__name__} into a meshcat command") from None


def packb(command: Any) -> bytes:
    """MessagePack bytes of a lowered meshcat command (dicts, lists, str, numbers, bytes,
    meshcat ``umsgpack.Ext`` typed arrays, numpy scalars/arrays)."""
    return msgpack.packb(command, default=_default, use_bin_type=True)
