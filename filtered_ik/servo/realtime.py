"""Operating-system settings of the servo's real-time thread (Linux; elsewhere they do nothing).

* **Timer slack** — Linux may delay a sleeping thread's wake-up by its timer slack (50 µs by
  default) to batch wake-ups; the servo's thread asks for 1 µs (``prctl(PR_SET_TIMERSLACK)``,
  this thread only, no privilege needed).
* **Scheduling priority** — opt-in (``Servo(priority=...)``): ``SCHED_FIFO`` at the given
  priority for this thread, so that no ordinary process delays a tick. It needs the
  ``CAP_SYS_NICE`` capability (or an ``rtprio`` limit); refused, the thread keeps its normal
  policy and the servo says so once. The loop sleeps most of each period and Linux throttles
  real-time threads at 95 % of a core by default, so a stuck loop cannot starve the machine.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import sys

PR_SET_TIMERSLACK = 29
"""``prctl`` option: this thread's timer slack [ns]."""
TIMER_SLACK_NS = 1000
"""Timer slack the servo's thread asks for [ns]."""

_libc: ctypes.CDLL | None = None
if sys.platform.startswith("linux"):
    with contextlib.suppress(OSError):
        _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)


def set_timer_slack(ns: int = TIMER_SLACK_NS) -> bool:
    """Set this thread's timer slack [ns]; True when it took effect."""
    if _libc is None:
        return False
    try:
        return int(_libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(max(1, int(ns))), 0, 0, 0)) == 0
    except (AttributeError, OSError):
        return False


def set_fifo(priority: int) -> str:
    """Run this thread under ``SCHED_FIFO`` at ``priority`` (1–99); returns "" when it took
    effect, else why not."""
    setter = getattr(os, "sched_setscheduler", None)
    if setter is None or not hasattr(os, "SCHED_FIFO"):
        return "SCHED_FIFO is not available on this system"
    try:
        setter(0, os.SCHED_FIFO, os.sched_param(int(priority)))  # 0: the calling thread
    except (OSError, ValueError) as exc:
        return f"SCHED_FIFO priority {priority} refused ({exc}); needs CAP_SYS_NICE or an rtprio limit"
    return ""
