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


def check_memory(need: int, what: str, advice: str, limit: int | None = None) -> None:
    """Refuse (:class:`ResourceLimitError`) an allocation of ``need`` bytes over ``limit``
    (default: :data:`MEMORY_FRACTION` of the memory available now), before it is made."""
    if limit is None:
        avail = available_memory()
        if avail is None:
            return
        limit, of = int(avail * MEMORY_FRACTION), f"half of the {size_text(avail)} available"
    else:
        of = f"the limit of {size_text(limit)}"
    if need > limit:
        raise ResourceLimitError(f"{what} needs {size_text(need)}, over {of}: {advice}")
