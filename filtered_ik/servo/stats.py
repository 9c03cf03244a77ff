"""Real-time statistics of a servo loop: period and compute time per tick in a preallocated ring.

The ring holds the last ``capacity`` ticks (flat memory however long the loop runs); counters
(ticks, deadline misses, worst values) cover the whole run. A *missed deadline* is a tick that
started more than one period after its deadline, or a deadline the loop skipped (it resumes on
the next deadline after falling a period or more behind).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import positive

DEFAULT_CAPACITY = 1 << 17
"""Ticks kept for the percentiles (131 072: 2 min 11 s at 1 kHz; 2 MiB)."""


@dataclass(frozen=True)
class RealTimeStats:
    """Timing of a servo loop. Percentiles over the last ``window`` ticks; counts over the run.

    Attributes:
        ticks: Ticks run.
        window: Ticks the percentiles cover.
        rate: Nominal rate [Hz].
        period_p50, period_p99, period_p999, period_max: Time between tick starts [s].
        period_error_p999: 99.9th percentile of |period − nominal period| [s].
        compute_p50, compute_p99, compute_p999, compute_max: Time inside a tick [s].
        deadline_misses: Missed deadlines (whole run): ticks that started more than one period
            late, and the deadlines skipped.
        skipped: Deadlines the loop skipped to get back on schedule after falling a period or
            more behind (no tick ran for them).
        miss_fraction: deadline_misses / deadlines (ticks + skipped).
    """

    ticks: int
    window: int
    rate: float
    period_p50: float
    period_p99: float
    period_p999: float
    period_max: float
    period_error_p999: float
    compute_p50: float
    compute_p99: float
    compute_p999: float
    compute_max: float
    deadline_misses: int
    skipped: int
    miss_fraction: float

    def line(self) -> str:
        """One line for a terminal (times in µs)."""
        us = 1e6
        return (
            f"{self.ticks} ticks at {self.rate:g} Hz: period p50 {self.period_p50 * us:.0f} µs, "
            f"p99.9 error {self.period_error_p999 * us:.0f} µs, max {self.period_max * us:.0f} µs; "
            f"compute p50 {self.compute_p50 * us:.1f} µs, p99 {self.compute_p99 * us:.1f} µs, "
            f"p99.9 {self.compute_p999 * us:.1f} µs, max {self.compute_max * us:.1f} µs; "
            f"missed deadlines {self.deadline_misses} ({100 * self.miss_fraction:.3f} %; {self.skipped} skipped)"
        )


class TickStats:
    """The preallocated ring of per-tick timings [ns] and the run's counters.

    Args:
        rate: Nominal rate [Hz].
        capacity: Ticks kept for percentiles.
    """

    def __init__(self, rate: float, capacity: int = DEFAULT_CAPACITY) -> None:
        self.rate = positive(rate, "rate", "Hz")
        self.period_ns = round(1e9 / self.rate)
        self.capacity = max(16, int(capacity))
        self._period = np.zeros(self.capacity, dtype=np.int64)
        self._compute = np.zeros(self.capacity, dtype=np.int64)
        self._period.fill(0)  # touch every page now, not inside ticks
        self._compute.fill(0)
        self.reset()

    def reset(self) -> None:
        self.deadlines = 0  # ticks + skipped
        self.ticks = 0
        self.misses = 0
        self.skipped = 0
        self._periods = 0  # entries of _period filled (the first tick has no period)
        self._last_start = -1

    def record(self, start_ns: int, compute_ns: int, missed: bool = False) -> None:
        """One tick that started at ``start_ns`` and took ``compute_ns`` [ns]."""
        k = self.ticks
        cap = self.capacity
        self._compute[k % cap] = compute_ns
        last = self._last_start
        if last >= 0:
            p = self._periods
            self._period[p % cap] = start_ns - last
            self._periods = p + 1
        self._last_start = start_ns
        self.ticks = k + 1
        self.deadlines += 1
        if missed:
            self.misses += 1

    def skip(self, deadlines: int) -> None:
        """The loop skipped ``deadlines`` deadlines (missed, no tick)."""
        self.skipped += deadlines
        self.misses += deadlines
        self.deadlines += deadlines

    def recent_misses(self) -> int:
        """Deadline misses so far (for the loop's rate warning)."""
        return self.misses

    def snapshot(self, window: int | None = None) -> RealTimeStats:
        """:class:`RealTimeStats` over the last ``window`` ticks (default: all kept)."""
        n_c = min(self.ticks, self.capacity)
        n_p = min(self._periods, self.capacity)
        if window is not None:
            n_c, n_p = min(n_c, window), min(n_p, window)
        comp = _last(self._compute, self.ticks, n_c) * 1e-9
        per = _last(self._period, self._periods, n_p) * 1e-9
        nominal = 1.0 / self.rate

        def pct(a: np.ndarray, p: float) -> float:
            return float(np.percentile(a, p)) if a.size else 0.0

        return RealTimeStats(
            ticks=self.ticks,
            window=int(n_c),
            rate=self.rate,
            period_p50=pct(per, 50),
            period_p99=pct(per, 99),
            period_p999=pct(per, 99.9),
            period_max=float(per.max()) if per.size else 0.0,
            period_error_p999=pct(np.abs(per - nominal), 99.9),
            compute_p50=pct(comp, 50),
            compute_p99=pct(comp, 99),
            compute_p999=pct(comp, 99.9),
            compute_max=float(comp.max()) if comp.size else 0.0,
            deadline_misses=self.misses,
            skipped=self.skipped,
            miss_fraction=self.misses / self.deadlines if self.deadlines else 0.0,
        )


def _last(ring: np.ndarray, written: int, count: int) -> np.ndarray:
    """The last ``count`` of ``written`` entries of a ring, oldest first (a copy)."""
    cap = ring.shape[0]
    if count <= 0:
        return ring[:0].astype(float)
    end = written % cap
    idx = (np.arange(end - count, end)) % cap
    return ring[idx].astype(float)
