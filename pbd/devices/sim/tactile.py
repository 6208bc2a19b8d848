"""Firmware emulator of the pbd tactile sensor.

It samples at the streaming rate on its own clock, turns the contact force
it is given (N, e.g. from the simulated gripper) into a pressure
distribution over the taxel grid — a Gaussian patch whose integral
Σ pᵢ·A equals the force — adds the transducer's zero drift and Gaussian
noise, and quantises through the transducer's calibration to ADC counts, as
the real firmware would send them. Samples that cannot be sent (full buffer,
stall, no host) still consume a sequence number, so the host sees the gap.
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable

import numpy as np

from pbd.devices.calibration import TactileCalibration
from pbd.devices.protocol import (
    DeviceInfo,
    DeviceKind,
    Message,
    MsgType,
    ProtocolError,
    Status,
    TactileFlag,
    encode_sample,
)
from pbd.devices.sim.firmware import PbdFirmware

ADC_MAX = 65535


def make_transducer(
    serial: str, rows: int = 4, cols: int = 4, pitch_m: float = 0.004, seed: int = 0
) -> TactileCalibration:
    """A plausible factory calibration: ~6.1 Pa/count (0..400 kPa), zero near 3000."""
    rng = np.random.default_rng(seed)
    n = rows * cols
    gain = 400e3 / ADC_MAX * (1.0 + 0.02 * rng.standard_normal(n))
    zero = np.round(3000 + 40 * rng.standard_normal(n))
    return TactileCalibration(
        serial, rows, cols, pitch_m, gain.astype(np.float32).astype(np.float64), zero
    )


class TactileSimulator(PbdFirmware):
    """A simulated tactile sensor; ``serve()`` it, then open the URL with the driver."""

    def __init__(
        self,
        contact_force_fn: Callable[[], float] = lambda: 0.0,
        *,
        transducer: TactileCalibration | None = None,
        noise_pa: float = 40.0,
        drift_pa: float = 800.0,
        contact_sigma_m: float = 0.005,
        contact_center_m: tuple[float, float] | None = None,
        model: str = "PBD-TAC16",
        serial: str = "TS-000001",
        firmware: str = "1.2.0",
        seed: int = 0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        super().__init__(clock)
        self.contact_force_fn = contact_force_fn
        self.noise_pa = noise_pa
        self.illumination = 0.5
        self.fault_flags = 0
        self.streaming = False
        self.rate_hz = 1000
        self.seq = 0
        self.emitted = 0
        self.sent = 0
        self.dropped = 0
        self._model, self._serial, self._firmware = model, serial, firmware
        self._rng = np.random.default_rng(seed)
        self._noise_key: int | None = None
        self._sigma = contact_sigma_m
        self._center = contact_center_m
        self._next_tick = 0.0
        self._changed = False
        self._pending_overflow = False
        self._drift_pa = drift_pa
        self._install(transducer or make_transducer("TX-000001", seed=seed))

    # --- what the host cannot see ----------------------------------------------------------

    @property
    def transducer(self) -> TactileCalibration:
        """The mounted transducer's calibration."""
        return self._cal

    def info(self) -> DeviceInfo:
        """What the device reports in INFO."""
        return DeviceInfo(
            DeviceKind.TACTILE,
            self._model,
            self._serial,
            self._firmware,
            self._cal.transducer_serial,
            self._cal.channels,
        )

    def swap_transducer(self, transducer: TactileCalibration) -> None:
        """Hot-swap the transducer: INFO and CALIBRATION are pushed unsolicited."""
        with self.lock:
            self._install(transducer)
            self._changed = True
            self.send(MsgType.INFO, 0, self.info().encode())
            self.send(MsgType.CALIBRATION, 0, self._cal.encode())

    def report(self) -> dict:
        """Counters of the emulated firmware (samples emitted, sent, dropped)."""
        with self.lock:
            return {
                "kind": "tactile",
                "emitted": self.emitted,
                "sent": self.sent,
                "dropped": self.dropped,
                "last_seq": self.seq,
                "commands": self.commands,
            }

    def key_noise_by_time(self, seed: int) -> None:
        """Draw each sample's noise from (``seed``, its sampling instant) from now on.

        A simulation that fast-forwards idle time skips a wall-clock-dependent number
        of samples; keyed by time, a sample's noise does not depend on how many came
        before it, so simulated runs repeat exactly.
        """
        with self.lock:
            self._noise_key = seed

    def skip_until(self, now: float) -> None:
        """Take no samples before ``now``: a simulation fast-forwarding idle time.

        Sequence numbers continue unbroken after the skip (nothing was sampled,
        so nothing is lost); device time jumps with the simulated clock.
        """
        with self.lock:
            self._next_tick = max(self._next_tick, now)

    def set_fault_flags(self, flags: int) -> None:
        """Raise device fault bits (e.g. ``TactileFlag.ILLUMINATION_FAULT``); 0 clears."""
        with self.lock:
            self.fault_flags = flags

    def pressures_for(self, force_n: float) -> np.ndarray:
        """Noise-free pressure distribution (Pa per taxel) of a contact force."""
        return max(force_n, 0.0) * self._weights

    def _install(self, cal: TactileCalibration) -> None:
        self._cal = cal
        ys, xs = np.divmod(np.arange(cal.channels), cal.cols)
        px = (xs - (cal.cols - 1) / 2) * cal.pitch_m
        py = (ys - (cal.rows - 1) / 2) * cal.pitch_m
        cx, cy = self._center or (0.0, 0.0)
        w = np.exp(-((px - cx) ** 2 + (py - cy) ** 2) / (2 * self._sigma**2))
        self._weights = w / (w.sum() * cal.taxel_area_m2)
        self._drift = self._drift_pa * (0.5 + self._rng.random(cal.channels))

    # --- firmware --------------------------------------------------------------------------

    def handle_get_info(self, msg: Message, now: float) -> None:
        self.send(MsgType.INFO, msg.seq, self.info().encode())

    def handle_get_calibration(self, msg: Message, now: float) -> None:
        self.send(MsgType.CALIBRATION, msg.seq, self._cal.encode())

    def handle_start_stream(self, msg: Message, now: float) -> None:
        if len(msg.body) != 2:
            raise ProtocolError("START_STREAM takes a u16 rate")
        (rate,) = struct.unpack("<H", msg.body)
        if not 1 <= rate <= 2000:
            self.ack(msg, Status.BAD_ARGUMENT)
            return
        self.rate_hz = rate
        if not self.streaming:
            self._next_tick = now
        self.streaming = True
        self.ack(msg)

    def handle_stop_stream(self, msg: Message, now: float) -> None:
        self.streaming = False
        self.ack(msg)

    def handle_set_illumination(self, msg: Message, now: float) -> None:
        if len(msg.body) != 2:
            raise ProtocolError("SET_ILLUMINATION takes a u16 level")
        (level,) = struct.unpack("<H", msg.body)
        if level > 1000:
            self.ack(msg, Status.BAD_ARGUMENT)
            return
        self.illumination = level / 1000.0
        self.ack(msg)

    def on_disconnect(self, now: float) -> None:
        """The host closed the port: stop streaming, as the firmware does on DTR drop."""
        with self.lock:
            self.streaming = False

    def on_tick(self, now: float) -> float | None:
        """Emit every sample due by ``now`` (stamped at its own sampling instant)."""
        with self.lock:
            if not self.streaming:
                return None
            period = 1.0 / self.rate_hz
            while self._next_tick <= now:
                self._sample(self._next_tick)
                self._next_tick += period
            return self._next_tick

    def _sample(self, at: float) -> None:
        pressures = self.pressures_for(float(self.contact_force_fn()))
        rng = self._rng
        if self._noise_key is not None:
            rng = np.random.default_rng([self._noise_key, round(at * 1e6)])
        pressures = (
            pressures + self._drift + self.noise_pa * rng.standard_normal(self._cal.channels)
        )
        raw = np.round(self._cal.to_counts(pressures))
        flags = self.fault_flags
        if np.any(raw > ADC_MAX) or np.any(raw < 0):
            flags |= TactileFlag.OVER_RANGE
        if self._pending_overflow:
            flags |= TactileFlag.BUFFER_OVERFLOW
        if self._changed:
            flags |= TactileFlag.TRANSDUCER_CHANGED
        counts = np.clip(raw, 0, ADC_MAX).astype(np.uint16)
        self.seq = (self.seq + 1) & 0xFFFFFFFF
        self.emitted += 1
        ok = self.send(
            MsgType.SAMPLE,
            self.seq,
            encode_sample(flags, self.illumination, counts),
            at=at,
            droppable=True,
        )
        if ok:
            self.sent += 1
            self._changed = False
            self._pending_overflow = False
        else:
            self.dropped += 1
            self._pending_overflow = True
