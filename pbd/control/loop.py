"""Fixed-rate control loop on an injectable clock.

The same :class:`ControlLoop` runs on :class:`SimulatedClock` in tests (time
advances only when the loop sleeps, so runs are exact and instant) and on
:class:`WallClock` on a cell. Ticks sit on a fixed grid ``t0 + k / rate``; a
step that runs past the next tick is an overrun, and the ticks it swallowed
are skipped (not replayed in a burst), the next step getting the real
elapsed ``dt``.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from pbd.control.realtime import single_threaded_blas


class Clock(Protocol):
    """What the loop needs from time."""

    def now(self) -> float:
        """Seconds on a monotonic scale."""
        ...

    def sleep_until(self, t: float) -> None:
        """Return at (or as soon as possible after) time ``t``."""
        ...


class SimulatedClock:
    """Deterministic time: ``sleep_until`` jumps, ``advance`` models compute time."""

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)

    def now(self) -> float:
        """Current simulated time (s)."""
        return self._t

    def sleep_until(self, t: float) -> None:
        """Jump to ``t`` (never backwards)."""
        self._t = max(self._t, float(t))

    def advance(self, dt: float) -> None:
        """Let ``dt`` seconds pass, e.g. to simulate a step's computation time."""
        if dt < 0:
            raise ValueError("time cannot go backwards")
        self._t += dt


class WallClock:
    """``time.perf_counter`` with a sleep-then-spin wait for sub-millisecond ticks.

    ``spin`` (s) is how long before the deadline the coarse ``time.sleep``
    hands over to busy-waiting; OS sleeps overshoot by ~50-100 µs.
    """

    def __init__(self, spin: float = 2e-4) -> None:
        self.spin = float(spin)

    def now(self) -> float:
        """Seconds from ``time.perf_counter``."""
        return time.perf_counter()

    def sleep_until(self, t: float) -> None:
        """Sleep coarsely, then spin until ``t``."""
        remaining = t - time.perf_counter()
        if remaining > self.spin:
            time.sleep(remaining - self.spin)
        while time.perf_counter() < t:
            pass


@dataclass(frozen=True)
class LoopStats:
    """Timing report of a run (all times in seconds)."""

    steps: int
    overruns: int
    """Steps that finished after the next tick was due."""
    skipped_ticks: int
    """Ticks not run because an overrun swallowed them."""
    jitter_mean: float
    """Mean of (actual start - scheduled tick)."""
    jitter_max: float
    step_time_mean: float
    step_time_max: float
    duration: float


StepFn = Callable[[float, float], bool | None]
"""``step(t, dt)``: run one control step; return False to stop the loop."""


class ControlLoop:
    """Call ``step_fn(t, dt)`` at ``rate_hz`` on ``clock`` (default: wall clock).

    While running, BLAS is limited to one thread (``single_threaded_blas``)
    unless ``limit_blas_threads`` is False.
    """

    def __init__(
        self,
        step_fn: StepFn,
        rate_hz: float = 1000.0,
        clock: Clock | None = None,
        *,
        limit_blas_threads: bool = True,
    ) -> None:
        if rate_hz <= 0:
            raise ValueError("rate_hz must be positive")
        self.step_fn = step_fn
        self.rate_hz = float(rate_hz)
        self.period = 1.0 / self.rate_hz
        self.clock: Clock = clock if clock is not None else WallClock()
        self.limit_blas_threads = bool(limit_blas_threads)
        self._stop = False

    def stop(self) -> None:
        """Ask the loop to return after the current step (safe from a step or callback)."""
        self._stop = True

    def run(self, steps: int | None = None, duration: float | None = None) -> LoopStats:
        """Run ``steps`` steps, or for ``duration`` seconds, or until stopped."""
        if steps is None and duration is None:
            raise ValueError("give steps or duration (or call stop() from the step)")
        guard = single_threaded_blas() if self.limit_blas_threads else contextlib.nullcontext()
        with guard:
            return self._run(steps, duration)

    def _run(self, steps: int | None, duration: float | None) -> LoopStats:
        self._stop = False
        clock, period = self.clock, self.period
        t0 = clock.now()
        tick = 0
        n = overruns = skipped = 0
        jitter_sum = jitter_max = busy_sum = busy_max = 0.0
        last_start: float | None = None
        while not self._stop and (steps is None or n < steps):
            scheduled = t0 + tick * period
            if duration is not None and scheduled - t0 >= duration - 1e-12:
                break
            clock.sleep_until(scheduled)
            start = clock.now()
            dt = period if last_start is None else start - last_start
            last_start = start
            jitter = start - scheduled
            jitter_sum += jitter
            jitter_max = max(jitter_max, jitter)
            result = self.step_fn(scheduled, max(dt, period * 1e-6))
            end = clock.now()
            busy = end - start
            busy_sum += busy
            busy_max = max(busy_max, busy)
            n += 1
            if result is False:
                break
            next_tick = tick + 1
            if end > t0 + next_tick * period:
                overruns += 1
                # Skip to the first tick still in the future.
                late = math.floor((end - t0) / period) + 1
                skipped += late - next_tick
                next_tick = late
            tick = next_tick
        return LoopStats(
            steps=n,
            overruns=overruns,
            skipped_ticks=skipped,
            jitter_mean=jitter_sum / n if n else 0.0,
            jitter_max=jitter_max,
            step_time_mean=busy_sum / n if n else 0.0,
            step_time_max=busy_max,
            duration=clock.now() - t0,
        )
