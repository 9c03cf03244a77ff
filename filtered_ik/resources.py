"""Memory bounds checked before an allocation: how much is available, and one refusal message."""

from __future__ import annotations

from .errors import ResourceLimitError

#: Fraction of the memory available now that one allocation of a run may take.
MEMORY_FRACTION = 0.5


def available_memory() -> int | None:
    """MemAvailable of /proc/meminfo [bytes], or None where unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def size_text(nbytes: float) -> str:
    """``1.23 GB`` or ``4.56 MB``."""
    return f"{nbytes / 1e9:.2f} GB" if nbytes >= 1e8 else f"{nbytes / 1e6:.2f} MB"


def memory_bound(limit: int | None = None, name: str | None = None) -> tuple[int, str] | None:
    """(the bytes one allocation may take, how a refusal names that bound): ``limit`` when given
    (named ``name``, by default ``the limit of 1.23 GB``), else :data:`MEMORY_FRACTION` of the
    memory available now (``half of the … available``); None when that is unknown."""
    if limit is not None:
        return limit, name if name is not None else f"the limit of {size_text(limit)}"
    avail = available_memory()
    if avail is None:
        return None
    return int(avail * MEMORY_FRACTION), f"half of the {size_text(avail)} available"


def check_memory(need: int, what: str, advice: str, limit: int | None = None) -> None:
    """Refuse (:class:`ResourceLimitError`) an allocation of ``need`` bytes over ``limit``
    (default: :data:`MEMORY_FRACTION` of the memory available now), before it is made."""
    bound = memory_bound(limit)
    if bound is not None and need > bound[0]:
        raise ResourceLimitError(f"{what} needs {size_text(need)}, over {bound[1]}: {advice}")
