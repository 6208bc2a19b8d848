"""Fixed-rate loop: exact ticks on simulated time, overrun accounting, wall clock."""

from __future__ import annotations

import numpy as np
import pytest

from pbd.control.loop import ControlLoop, SimulatedClock, WallClock


def test_runs_on_the_tick_grid_of_a_simulated_clock() -> None:
    clock = SimulatedClock(start=10.0)
    seen: list[tuple[float, float]] = []
    loop = ControlLoop(lambda t, dt: seen.append((t, dt)), rate_hz=1000.0, clock=clock)
    stats = loop.run(steps=500)
    assert stats.steps == 500 and stats.overruns == 0 and stats.skipped_ticks == 0
    assert seen[0][0] == 10.0 and seen[-1][0] == pytest.approx(10.499)
    assert all(dt == pytest.approx(1e-3) for _, dt in seen)
    assert stats.jitter_max == 0.0
    assert clock.now() == pytest.approx(10.499)


def test_overruns_skip_ticks_and_report_the_real_dt() -> None:
    clock = SimulatedClock()
    dts: list[float] = []

    def step(t: float, dt: float) -> None:
        dts.append(dt)
        # Every 10th step takes 3.5 periods of (simulated) computation.
        clock.advance(3.5e-3 if len(dts) % 10 == 0 else 2e-4)

    stats = ControlLoop(step, rate_hz=1000.0, clock=clock).run(steps=100)
    assert stats.steps == 100
    assert stats.overruns == 10
    assert stats.skipped_ticks == 30  # each overrun swallowed three ticks
    assert dts[10] == pytest.approx(4e-3)  # the step after an overrun sees the real gap
    assert stats.step_time_max == pytest.approx(3.5e-3)


def test_stops_on_request_duration_or_false() -> None:
    clock = SimulatedClock()
    count = {"n": 0}
    loop = ControlLoop(lambda t, dt: None, rate_hz=500.0, clock=clock)
    assert loop.run(duration=0.1).steps == 50

    def until_five(t: float, dt: float) -> bool:
        count["n"] += 1
        return count["n"] < 5

    assert ControlLoop(until_five, clock=SimulatedClock()).run(steps=100).steps == 5

    holder: list[ControlLoop] = []

    def stopper(t: float, dt: float) -> None:
        if t >= 0.002:
            holder[0].stop()

    holder.append(ControlLoop(stopper, clock=SimulatedClock()))
    assert holder[0].run(steps=100).steps == 3
    with pytest.raises(ValueError):
        loop.run()
    with pytest.raises(ValueError):
        ControlLoop(lambda t, dt: None, rate_hz=0.0)


def test_wall_clock_runs_and_reports_timing() -> None:
    starts: list[float] = []
    loop = ControlLoop(lambda t, dt: starts.append(t), rate_hz=1000.0, clock=WallClock())
    stats = loop.run(steps=30)
    assert stats.steps == 30
    # The loop waits for its ticks (a lower bound, whatever the machine's load).
    assert stats.duration >= 0.029 - 1e-6
    assert stats.jitter_max >= 0.0
    ticks = (np.array(starts) - starts[0]) / 1e-3  # scheduled on the 1 ms grid
    assert np.allclose(ticks, np.round(ticks), atol=1e-6)
    assert np.all(np.diff(np.round(ticks)) >= 1)


def test_limits_blas_threads_while_running() -> None:
    threadpoolctl = pytest.importorskip("threadpoolctl")
    seen: list[int] = []

    def step(t: float, dt: float) -> None:
        infos = threadpoolctl.threadpool_info()
        seen.append(max(i["num_threads"] for i in infos if i["user_api"] == "blas"))

    def blas_threads() -> int:
        infos = threadpoolctl.threadpool_info()
        return max(i["num_threads"] for i in infos if i["user_api"] == "blas")

    # The suite runs single-threaded (conftest); allow two threads around the run.
    with threadpoolctl.threadpool_limits(limits=2, user_api="blas"):
        outside = blas_threads()
        ControlLoop(step, clock=SimulatedClock()).run(steps=2)
        assert blas_threads() == outside  # restored after the run
        ControlLoop(step, clock=SimulatedClock(), limit_blas_threads=False).run(steps=1)
    assert seen == [1, 1, outside]
