"""The simulated cell's tactile sensor: the real driver reading the real protocol.

The firmware emulator runs on the cell's simulated clock and turns the sim
gripper's squeezing force into taxel pressures; it is served on a pty and
read by the same :class:`TactileSensor` driver a real cell uses. Because the
emulator samples on simulated time, a reading is synchronised: ``pressure``
waits (briefly, in wall time) until the driver holds the sample of the
current simulated instant, so fast-forwarded runs see what a 1 kHz sensor
would have seen.

A simulation fast-forwards simulated time far beyond what a pty carries at
1 kHz, so the stream runs only while the gripper moves or touches something
(``set_active``): idle time is skipped on the device, sequence numbers stay
unbroken, and the driver's stall watchdog is relaxed to match.
"""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from pbd.cell.errors import CellError
from pbd.devices.errors import DeviceError
from pbd.devices.sim.tactile import TactileSimulator
from pbd.devices.tactile import TactileSample, TactileSensor

SYNC_TIMEOUT_S = 10.0
"""Longest wall-clock wait for the sample of the current simulated instant (generous:
the machine may be shared and busy; a healthy link delivers in well under 1 ms)."""
IDLE_STALL_S = 3600.0
"""Stall watchdog of the simulated link: idle stretches send nothing by design."""


class TactileUnavailable(CellError):
    """The tactile stream did not deliver the sample a reading needs."""


class SimTactile:
    """Tactile simulator on a pty + the real driver on its URL (the cell's Tactile).

    The pressure watch itself runs in the sim cell's control step, which reads
    the sample of every step while a watch is set (:meth:`pressure_at`).
    """

    def __init__(
        self,
        force_fn: Callable[[], float],
        clock: Callable[[], float],
        *,
        seed: int = 0,
        rate_hz: int = 1000,
        extra_noise_pa: float = 0.0,
    ) -> None:
        """``extra_noise_pa``: rms taxel noise on top of the simulated sensor's own."""
        self._clock = clock
        self.limit: float | None = None
        """The pressure (Pa) above which the cell stops the gripper, or None."""
        self.simulator = TactileSimulator(force_fn, clock=clock, seed=seed)
        self.simulator.noise_pa += extra_noise_pa
        self.url = self.simulator.serve("pty", tx_capacity=1 << 20)
        self.sensor = TactileSensor(
            self.url, rate_hz=rate_hz, stall_timeout_s=IDLE_STALL_S, reconnect_after_s=2.0
        )
        self.active = True
        self._seed = seed
        self._recent: deque[TactileSample] = deque(maxlen=8)
        self.sensor.add_callback(self._recent.append)
        self.sensor.start()
        self.period = 1.0 / rate_hz

    def tare(self, advance: Callable[[float], None], seconds: float = 0.05) -> None:
        """Zero the unloaded sensor online while the simulated clock runs."""
        done = threading.Event()
        failure: list[BaseException] = []

        def run() -> None:
            try:
                self.sensor.tare(seconds, timeout_s=5.0)
            except BaseException as exc:  # reported in the caller's thread
                failure.append(exc)
            finally:
                done.set()

        # How many samples the tare averages depends on the wall clock; tared without
        # noise, the offsets (the transducer's drift) are the same whichever it averages,
        # and the noise then goes on from a state that depends on the seed alone, so
        # simulated runs repeat exactly.
        noise, self.simulator.noise_pa = self.simulator.noise_pa, 0.0
        worker = threading.Thread(target=run, name="tactile-tare", daemon=True)
        worker.start()
        deadline = time.monotonic() + 10.0
        while not done.is_set() and time.monotonic() < deadline:
            advance(0.002)
            time.sleep(0.0002)
        worker.join(1.0)
        self.simulator.noise_pa = noise
        self.simulator.key_noise_by_time(self._seed)
        if failure or not done.is_set():
            raise TactileUnavailable(f"tactile sensor at {self.url} could not be tared: {failure}")

    def set_active(self, active: bool, now: float) -> None:
        """Stream while the gripper moves or touches; skip idle simulated time."""
        if not active:
            self.simulator.skip_until(now)
        self.active = active

    def watch(self, max_pa: float | None) -> None:
        """Stop squeezing in the control step the pressure exceeds ``max_pa``."""
        self.limit = max_pa

    def pressure(self) -> float:
        """Peak taxel pressure (Pa) of the sample at the cell's time now."""
        return self.pressure_at(self._clock())

    def pressure_at(self, now: float) -> float:
        """Peak taxel pressure (Pa) of the sample one period before simulated time ``now``.

        Whether the sample of ``now`` itself has crossed the pty yet is a race against
        the wall clock; the one before it has always arrived once the wait below is
        over, so reading that one makes runs repeat."""
        need_us = int((now - 1.5 * self.period) * 1e6)
        self.simulator.server.wake()
        deadline = time.monotonic() + SYNC_TIMEOUT_S
        sample = self.sensor.latest()
        while sample is None or sample.device_time_us < need_us:
            if time.monotonic() > deadline:
                raise TactileUnavailable(
                    f"tactile sensor at {self.url}: no sample for t={now:.3f} s "
                    f"(state {self.sensor.state.value})"
                )
            try:
                sample = self.sensor.wait_sample(0.05, sample.seq if sample else None)
            except DeviceError:
                sample = self.sensor.latest()
        cutoff_us = int((now - 0.5 * self.period) * 1e6)
        settled = [s for s in tuple(self._recent) if need_us <= s.device_time_us <= cutoff_us]
        return (settled[-1] if settled else sample).peak_pa

    def close(self) -> None:
        self.sensor.close()
        self.simulator.stop()
