"""Driver of the pbd tactile sensor: N taxels of pressure at 1 kHz.

``TactileSensor.open(url)`` connects through pyserial; ``start()`` runs the
handshake (identify, read the transducer's calibration, start the stream)
and from then on a reader thread decodes every sample, checks its sequence
number (a gap is counted as dropped frames, never silently skipped),
converts counts to Pa with the transducer's calibration minus the online
tare, stores it in a ring buffer and calls the callbacks. The session under
it detects stalls and reconnects; device fault flags put the sensor in the
``fault`` state.
"""

from __future__ import annotations

import logging
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pbd.devices.calibration import TactileCalibration, TareStore
from pbd.devices.driver import SessionDriver
from pbd.devices.errors import DeviceError, DeviceTimeout
from pbd.devices.link import SerialLink, open_device
from pbd.devices.protocol import (
    DeviceInfo,
    DeviceKind,
    Message,
    MsgType,
    ProtocolError,
    TactileFlag,
    decode_sample,
)
from pbd.devices.ring import SampleRing
from pbd.devices.session import Clock, DeviceSession, DeviceState

log = logging.getLogger(__name__)

SEQ_MOD = 1 << 32


@dataclass(frozen=True, slots=True)
class TactileSample:
    """One calibrated, tared sample."""

    seq: int
    device_time_us: int
    host_time: float
    pressures_pa: np.ndarray
    flags: int
    illumination: float
    force_n: float

    @property
    def peak_pa(self) -> float:
        """Highest taxel pressure."""
        return float(self.pressures_pa.max())


@dataclass(frozen=True)
class WindowStats:
    """Statistics over the samples of the last ``seconds`` of device time."""

    count: int
    duration_s: float
    drops: int
    mean_pa: np.ndarray
    max_pa: np.ndarray
    std_pa: np.ndarray
    peak_pa: float
    peak_min_pa: float
    mean_force_n: float
    max_force_n: float
    flags: int

    @property
    def rate_hz(self) -> float:
        """Samples per second of device time over the window."""
        return (self.count - 1) / self.duration_s if self.count > 1 and self.duration_s else 0.0


@dataclass(frozen=True)
class TactileStats:
    """Counters of a tactile link since ``start()`` (``frames`` counts samples)."""

    frames: int
    drops: int
    crc_errors: int
    framing_errors: int
    resyncs: int
    reconnects: int
    stalls: int
    seq_resets: int
    transducer_changes: int
    callback_errors: int
    bytes_in: int
    reader_cpu_s: float


class TactileSensor(SessionDriver):
    """A tactile sensor on a link opened by URL (context manager: start/close)."""

    def __init__(
        self,
        url: str,
        *,
        rate_hz: int = 1000,
        illumination: float | None = None,
        tare_store: TareStore | None = None,
        ring_seconds: float = 10.0,
        stall_timeout_s: float = 0.05,
        reconnect_after_s: float = 1.0,
        request_timeout_s: float = 0.5,
        opener: Callable[[str], SerialLink] = open_device,
        clock: Clock = time.monotonic,
    ) -> None:
        self.url = url
        self._rate_hz = rate_hz
        self._illumination = illumination
        self._tares = tare_store if tare_store is not None else TareStore()
        self._ring_seconds = ring_seconds
        self._clock = clock
        self._callbacks: tuple[Callable[[TactileSample], None], ...] = ()
        self._state_callbacks: tuple[Callable[[DeviceState, str], None], ...] = ()
        self._info: DeviceInfo | None = None
        self._calibration: TactileCalibration | None = None
        self._offsets: np.ndarray | None = None
        self._ring: SampleRing | None = None
        self._latest: TactileSample | None = None
        self._pending_info: DeviceInfo | None = None
        self._last_seq: int | None = None
        self._samples = 0
        self._drops = 0
        self._seq_resets = 0
        self._transducer_changes = 0
        self._callback_errors = 0
        self._reader_cpu = 0.0
        self._cpu_mark: float | None = None
        self._new_sample = threading.Condition()
        self._session = DeviceSession(
            url,
            on_message=self._on_message,
            handshake=self._handshake,
            on_state=self._on_state,
            opener=opener,
            clock=clock,
            stall_timeout_s=stall_timeout_s,
            reconnect_after_s=reconnect_after_s,
            request_timeout_s=request_timeout_s,
            name="tactile",
        )

    def close(self) -> None:
        """Stop streaming (best effort) and release the link."""
        if self._session.state not in (DeviceState.CLOSED, DeviceState.DISCONNECTED):
            try:
                self._session.request(MsgType.STOP_STREAM, timeout_s=0.2)
            except DeviceError:
                log.debug("%s: no ACK to STOP_STREAM while closing", self.url)
        self._session.close()

    # --- public state ----------------------------------------------------------------------

    @property
    def calibration(self) -> TactileCalibration:
        """The calibration of the mounted transducer."""
        if self._calibration is None:
            raise DeviceError("sensor not started")
        return self._calibration

    @property
    def is_tared(self) -> bool:
        """Whether a tare is applied for the mounted transducer."""
        return self._offsets is not None

    @property
    def stats(self) -> TactileStats:
        """A snapshot of the link counters."""
        d = self._session.decoder.stats
        return TactileStats(
            frames=self._samples,
            drops=self._drops,
            crc_errors=d.crc_errors,
            framing_errors=d.framing_errors,
            resyncs=d.resyncs,
            reconnects=self._session.reconnects,
            stalls=self._session.stalls,
            seq_resets=self._seq_resets,
            transducer_changes=self._transducer_changes,
            callback_errors=self._callback_errors,
            bytes_in=d.bytes_in,
            reader_cpu_s=self._reader_cpu,
        )

    def add_callback(self, fn: Callable[[TactileSample], None]) -> None:
        """Call ``fn(sample)`` on the reader thread for every sample (keep it short)."""
        self._callbacks = (*self._callbacks, fn)

    def remove_callback(self, fn: Callable[[TactileSample], None]) -> None:
        """Stop calling ``fn``."""
        self._callbacks = tuple(f for f in self._callbacks if f is not fn)

    def add_state_callback(self, fn: Callable[[DeviceState, str], None]) -> None:
        """Call ``fn(state, reason)`` on every state change."""
        self._state_callbacks = (*self._state_callbacks, fn)

    def latest(self) -> TactileSample | None:
        """The most recent sample (None before the first)."""
        return self._latest

    def wait_sample(self, timeout_s: float = 1.0, after_seq: int | None = None) -> TactileSample:
        """Block until a sample newer than ``after_seq`` arrives (or the latest if None)."""
        deadline = self._clock() + timeout_s
        with self._new_sample:
            while True:
                s = self._latest
                if s is not None and (after_seq is None or s.seq != after_seq):
                    return s
                left = deadline - self._clock()
                if left <= 0:
                    raise DeviceTimeout(f"{self.url}: no tactile sample in {timeout_s} s")
                self._new_sample.wait(left)

    def window(self, seconds: float) -> WindowStats:
        """Statistics over the last ``seconds`` of samples (by device time)."""
        latest, ring = self._latest, self._ring
        if latest is None or ring is None:
            return _empty_window(self._calibration.channels if self._calibration else 0)
        data = ring.since_device_us(latest.device_time_us - round(seconds * 1e6) + 1)
        return _window_stats(data, self.calibration.taxel_area_m2)

    def tare(self, seconds: float = 0.1, timeout_s: float = 2.0) -> np.ndarray:
        """Zero the sensor online: average ``seconds`` of fresh samples, store per transducer.

        Returns the new offsets (Pa per taxel). The sensor must be unloaded.
        """
        first = self.wait_sample(timeout_s)
        deadline = self._clock() + timeout_s
        need_us = first.device_time_us + round(seconds * 1e6)
        while True:
            latest = self.wait_sample(timeout_s, after_seq=self._latest.seq)
            if latest.device_time_us >= need_us:
                break
            if self._clock() > deadline:
                raise DeviceTimeout(f"{self.url}: not enough samples to tare")
        data = self._ring.since_device_us(first.device_time_us + 1)
        offsets = (self._offsets if self._offsets is not None else 0.0) + data["pressures"].mean(0)
        self._offsets = offsets
        self._tares.set(self.info.transducer_serial, offsets)
        return offsets.copy()

    def clear_tare(self) -> None:
        """Forget the tare of the mounted transducer."""
        self._offsets = None
        if self._info is not None:
            self._tares.set(self._info.transducer_serial, None)

    def set_illumination(self, level: float) -> None:
        """Set the active illumination, 0 (off) to 1 (full)."""
        if not 0.0 <= level <= 1.0:
            raise ValueError("illumination must be within 0..1")
        self._illumination = level
        self._session.request(MsgType.SET_ILLUMINATION, struct.pack("<H", round(level * 1000)))

    # --- session hooks ---------------------------------------------------------------------

    def _handshake(self, session: DeviceSession) -> None:
        session.request(MsgType.STOP_STREAM, retries=2)
        reply = session.request(MsgType.GET_INFO, expect=(MsgType.INFO,), retries=2)
        info = DeviceInfo.decode(reply.message.body)
        if info.kind != DeviceKind.TACTILE:
            raise DeviceError(f"{self.url}: device is a {info.kind.name.lower()}, not tactile")
        reply = session.request(MsgType.GET_CALIBRATION, expect=(MsgType.CALIBRATION,), retries=2)
        calibration = TactileCalibration.decode(reply.message.body)
        self._apply_identity(info, calibration)
        if self._illumination is not None:
            session.request(
                MsgType.SET_ILLUMINATION, struct.pack("<H", round(self._illumination * 1000))
            )
        session.request(MsgType.START_STREAM, struct.pack("<H", self._rate_hz))

    def _apply_identity(self, info: DeviceInfo, calibration: TactileCalibration) -> None:
        if calibration.transducer_serial != info.transducer_serial:
            raise DeviceError(
                f"{self.url}: calibration is for transducer {calibration.transducer_serial}, "
                f"device reports {info.transducer_serial}"
            )
        if calibration.channels != info.channels:
            raise DeviceError(
                f"{self.url}: calibration has {calibration.channels} taxels, "
                f"device reports {info.channels}"
            )
        old = self._info
        if old is not None and old.transducer_serial != info.transducer_serial:
            self._transducer_changes += 1
            log.warning(
                "%s: transducer changed %s -> %s",
                self.url,
                old.transducer_serial,
                info.transducer_serial,
            )
        if self._ring is None or self._ring.channels != calibration.channels:
            self._ring = SampleRing(
                max(16, round(self._ring_seconds * self._rate_hz)), calibration.channels
            )
            self._latest = None
        elif old is not None and old.transducer_serial != info.transducer_serial:
            self._ring.clear()
            self._latest = None
        self._info, self._calibration = info, calibration
        self._offsets = self._tares.get(info.transducer_serial)

    def _on_message(self, msg: Message, host_time: float) -> None:
        if msg.type == MsgType.SAMPLE:
            self._on_sample(msg, host_time)
        elif msg.type == MsgType.INFO:
            info = DeviceInfo.decode(msg.body)
            if self._info is not None and info.transducer_serial != self._info.transducer_serial:
                self._pending_info = info
                self._session.set_fault(
                    f"transducer changed to {info.transducer_serial}, waiting for its calibration"
                )
        elif msg.type == MsgType.CALIBRATION:
            calibration = TactileCalibration.decode(msg.body)
            self._apply_identity(self._pending_info or self.info, calibration)
            self._pending_info = None
        else:
            log.debug("%s: ignoring unsolicited message 0x%02x", self.url, msg.type)

    def _on_sample(self, msg: Message, host_time: float) -> None:
        self._samples += 1
        self._account_cpu()
        self._count_gap(msg.seq)
        flags, illumination, counts = decode_sample(msg.body)
        calibration = self._calibration
        if calibration is None or self._pending_info is not None:
            return
        if len(counts) != calibration.channels:
            raise ProtocolError(f"sample has {len(counts)} taxels, expected {calibration.channels}")
        pressures = calibration.to_pascal(counts)
        if self._offsets is not None:
            pressures -= self._offsets
        sample = TactileSample(
            msg.seq,
            msg.device_time_us,
            host_time,
            pressures,
            flags,
            illumination,
            float(pressures.sum() * calibration.taxel_area_m2),
        )
        self._ring.push(msg.seq, msg.device_time_us, host_time, flags, pressures)
        with self._new_sample:
            self._latest = sample
            self._new_sample.notify_all()
        if flags & TactileFlag.FAULT_MASK:
            self._session.set_fault("device fault: " + ", ".join(TactileFlag.describe(flags)))
        else:
            self._session.mark_ok()
        for fn in self._callbacks:
            try:
                fn(sample)
            except Exception:
                self._callback_errors += 1
                log.exception("%s: tactile callback failed", self.url)

    def _count_gap(self, seq: int) -> None:
        last = self._last_seq
        self._last_seq = seq
        if last is None:
            return
        gap = (seq - last - 1) % SEQ_MOD
        if gap == 0:
            return
        if gap > SEQ_MOD // 2:
            self._seq_resets += 1
            log.warning("%s: sequence went back from %d to %d (device reset?)", self.url, last, seq)
            return
        self._drops += gap
        log.info("%s: %d tactile frame(s) lost before seq %d", self.url, gap, seq)

    def _account_cpu(self) -> None:
        if self._samples % 64:
            return
        now = time.thread_time()
        if self._cpu_mark is not None:
            self._reader_cpu += now - self._cpu_mark
        self._cpu_mark = now

    def _on_state(self, state: DeviceState, reason: str) -> None:
        if state in (DeviceState.DISCONNECTED, DeviceState.CONNECTING):
            self._cpu_mark = None
        for fn in self._state_callbacks:
            fn(state, reason)


def _empty_window(channels: int) -> WindowStats:
    nan = np.full(channels, np.nan)
    return WindowStats(0, 0.0, 0, nan, nan, nan, np.nan, np.nan, np.nan, np.nan, 0)


def _window_stats(data: dict[str, np.ndarray], area_m2: float) -> WindowStats:
    p = data["pressures"]
    count = len(p)
    if count == 0:
        return _empty_window(p.shape[1])
    seq = data["seq"]
    span = int((seq[-1] - seq[0]) % SEQ_MOD) + 1
    peaks = p.max(axis=1)
    forces = p.sum(axis=1) * area_m2
    return WindowStats(
        count=count,
        duration_s=float(data["device_us"][-1] - data["device_us"][0]) * 1e-6,
        drops=span - count,
        mean_pa=p.mean(axis=0),
        max_pa=p.max(axis=0),
        std_pa=p.std(axis=0),
        peak_pa=float(peaks.max()),
        peak_min_pa=float(peaks.min()),
        mean_force_n=float(forces.mean()),
        max_force_n=float(forces.max()),
        flags=int(np.bitwise_or.reduce(data["flags"])),
    )
