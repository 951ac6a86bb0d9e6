"""Optional real-time scheduling for the HIL loop and the emulator (Linux).

Without a real-time kernel, a Python loop is at the mercy of the scheduler:
on a loaded 2-core machine the emulator's replies were seen to be delayed by
up to 5 ms (p99 4 ms) under the normal policy, and by at most 2 ms (p99
1 ms) under ``SCHED_FIFO``. :func:`enable_realtime` switches the calling
thread to ``SCHED_FIFO``; threads and child processes created afterwards
inherit it, so call it before the tracker's reader thread and the emulator
process are started. It needs root or ``CAP_SYS_NICE`` (or an
``rtprio`` limit); without them it reports why and changes nothing. The
kernel's real-time throttling (``/proc/sys/kernel/sched_rt_runtime_us``,
95 % by default) keeps a runaway spin from locking the machine.
"""

from __future__ import annotations

import contextlib
import gc
import os
from typing import Iterator, Optional

__all__ = ["current_policy", "DEFAULT_PRIORITY", "enable_realtime", "frozen_heap", "LOOP_PRIORITY_BOOST",
           "raise_loop_priority"]

DEFAULT_PRIORITY = 20
"""``SCHED_FIFO`` priority (1-99); above normal tasks, below kernel IRQ threads (50)."""


def enable_realtime(priority: int = DEFAULT_PRIORITY) -> Optional[str]:
    """Put the calling thread under ``SCHED_FIFO`` at ``priority``.

    Returns
    -------
    str or None
        None on success, otherwise why it could not be done (the caller
        decides whether to warn).
    """
    if not 1 <= int(priority) <= 99:
        raise ValueError(f"real-time priority must be in 1..99, not {priority!r}")
    if not hasattr(os, "sched_setscheduler"):
        return "real-time scheduling is not available on this platform"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
    except PermissionError:
        return "not permitted (needs root, CAP_SYS_NICE or an rtprio limit)"
    except OSError as exc:
        return f"sched_setscheduler failed: {exc}"
    return None


def current_policy() -> str:
    """Name of the calling thread's scheduling policy (for the run's metadata)."""
    if not hasattr(os, "sched_getscheduler"):
        return "unknown"
    policy = os.sched_getscheduler(0)
    names = {getattr(os, n): n for n in ("SCHED_OTHER", "SCHED_FIFO", "SCHED_RR", "SCHED_BATCH",
                                         "SCHED_IDLE") if hasattr(os, n)}
    return names.get(policy, str(policy))


LOOP_PRIORITY_BOOST = 10
"""How far the control loop's thread is raised above its helpers (see :func:`raise_loop_priority`)."""


def raise_loop_priority(boost: int = LOOP_PRIORITY_BOOST) -> Optional[int]:
    """Raise the calling thread above the other ``SCHED_FIFO`` threads, if it is one of them.

    Threads inherit their creator's priority, so the tracker's reader thread,
    the CSV writer thread and the emulator process all run at the priority
    :func:`enable_realtime` set. When the loop's thread wakes on a CPU busy
    with one of them, an equal priority would make it wait for that thread to
    block; a higher one preempts it. Called by the rig plant once its helper
    threads exist. Does nothing (returns None) unless the thread is under
    ``SCHED_FIFO``; otherwise returns the new priority.
    """
    if not hasattr(os, "sched_getscheduler") or os.sched_getscheduler(0) != os.SCHED_FIFO:
        return None
    priority = min(99, os.sched_getparam(0).sched_priority + int(boost))
    try:
        os.sched_setparam(0, os.sched_param(priority))
    except OSError:
        return None
    return priority


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Keep full garbage collections of the start-up heap off a real-time loop.

    A full (generation 2) collection walks every tracked object: with FMPy,
    NumPy, matplotlib and the package imported that is about 75,000 objects
    and 10-20 ms here, longer than a 100 Hz period, and the collector starts
    one at moments of its own choosing. ``gc.freeze()`` moves everything that
    exists before the loop into a permanent generation the collector skips,
    so a collection during the loop walks only what the loop itself created
    (measured: 18 ms before, 2 us after). The collector stays on, and the
    heap is unfrozen on exit.
    """
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
