"""Guards for a loop with a hard deadline: what would otherwise stall it for milliseconds.

Each is a context manager held for the loop's duration and undone on exit;
each does nothing (and says so in the debug log) where the platform does not
offer it, so a loop runs the same everywhere and only its stalls differ.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import struct
from collections.abc import Iterator

log = logging.getLogger(__name__)

CPU_LATENCY_DEVICE = "/dev/cpu_dma_latency"
"""Linux's PM QoS interface: while a process holds it open with a value written,
no CPU enters an idle state whose exit latency exceeds that value (µs)."""


@contextlib.contextmanager
def single_threaded_blas() -> Iterator[None]:
    """Limit BLAS to one thread for the duration (no-op without threadpoolctl).

    Multi-threaded OpenBLAS on the control step's 6x6 LAPACK calls stalls for
    milliseconds when the cores are shared (measured: ``dpotri`` p99 7.5 ms
    vs 0.8 µs single-threaded); a 1 kHz loop must not pay that.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        log.debug("threadpoolctl not installed; BLAS threads left as they are")
        yield
        return
    with threadpool_limits(limits=1, user_api="blas"):
        yield


@contextlib.contextmanager
def no_collector_pauses() -> Iterator[None]:
    """Keep Python's cyclic garbage collector out of the loop.

    A collection stops the loop's thread for as long as it scans (measured once in
    the Franka link, with ``gc.callbacks``: 1.5-2.5 ms for a generation-1 pass). The
    objects alive on entry are frozen (never scanned again) and automatic
    collection is off for the duration; reference counting still frees all
    acyclic garbage, and one collection on exit reclaims whatever cycles the
    loop made (the link's cycle makes none: ``gc.collect()`` found 0 unreachable
    objects after 10 000 cycles, checked once).
    """
    was_enabled = gc.isenabled()
    gc.collect()
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.unfreeze()
        if was_enabled:
            gc.enable()
        gc.collect()


@contextlib.contextmanager
def low_cpu_latency(max_us: int = 0) -> Iterator[bool]:
    """Ask Linux to keep every CPU out of idle states slower to leave than ``max_us``.

    A loop that sleeps between cycles wakes on a CPU that idled: from a deep idle
    state (in a virtual machine, a halted virtual CPU) its caches are cold and the
    same code runs several times slower (``python benchmarks/wake_latency.py``: the
    arm controller's step 85 µs after a 1 ms sleep, 21 µs with this request held,
    17 µs after a busy wait). The standard real-time setting; costs idle power while held. Yields
    whether the request holds (it needs write access to the device, e.g. root).
    """
    try:
        fd = os.open(CPU_LATENCY_DEVICE, os.O_WRONLY)
    except OSError as exc:
        log.debug("no CPU latency request (%s): idle states left as they are", exc)
        yield False
        return
    try:
        os.write(fd, struct.pack("i", max_us))
        yield True
    finally:
        os.close(fd)  # closing the device ends the request


@contextlib.contextmanager
def realtime_priority(below_max: int = 0) -> Iterator[bool]:
    """Run the calling thread under ``SCHED_FIFO``, ``below_max`` levels under the top.

    A loop that wakes every millisecond must not wait behind ordinary processes for a
    CPU. libfranka raises its own loop thread this way; a helper of that loop takes a
    level below it, so the loop still preempts it. Yields whether the policy holds (it
    needs the privilege, e.g. root or ``CAP_SYS_NICE``); restored on exit."""
    try:
        policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
        top = os.sched_get_priority_max(os.SCHED_FIFO)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(top - below_max))
    except (OSError, AttributeError) as exc:
        log.debug("no real-time priority (%s): scheduling left as it is", exc)
        yield False
        return
    try:
        yield True
    finally:
        os.sched_setscheduler(0, policy, param)
