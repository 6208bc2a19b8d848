"""A rosbag2 MCAP file that stays readable when its writer is killed.

What the MCAP ``ros2`` profile requires and ROS 2 tools rely on: every
channel CDR-encoded with a ``ros2msg`` schema and the ``offered_qos_profiles``
channel metadata; files and other non-CDR data only as MCAP attachments and
metadata records, never as a channel.

Crash safety: every ``flush_every`` seconds (wall time) the open chunk is
closed and written, followed by a provisional end (a DataEnd record, a
Footer without a summary and the closing magic) in the same ``pwrite``; the
next chunk overwrites that end. After ``kill -9`` the file therefore holds
every chunk but the one being filled and still ends like an MCAP file:
readers that need the end magic (rosbags) scan it from the start, readers
that stream (the ``mcap`` package) read to its footer. :meth:`close` writes
the full summary (index, statistics) instead.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.records import DataEnd, Footer
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer
from mcap_ros2._dynamic import serialize_dynamic

MAGIC = b"\x89MCAP0\r\n"


def _provisional_end() -> bytes:
    builder = RecordBuilder()
    DataEnd(0).write(builder)
    Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
    return builder.end() + MAGIC


class _EndedFile:
    """The byte stream under the MCAP writer: buffered, and ended provisionally on flush.

    ``tell`` is the logical end (what the writer has written); the bytes past
    it on disk are the provisional end, overwritten by the next flush.
    """

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._written = 0
        self._pending = bytearray()
        self._end = _provisional_end()

    def write(self, data: bytes) -> int:
        self._pending += data
        return len(data)

    def tell(self) -> int:
        return self._written + len(self._pending)

    def flush(self) -> None:
        """Everything written so far plus a provisional end, in one write to the OS."""
        self._commit(self._end)

    def _commit(self, tail: bytes) -> None:
        data = bytes(self._pending) + tail
        done = 0
        while done < len(data):
            done += os.pwrite(self._fd, data[done:], self._written + done)
        self._written += len(self._pending)
        self._pending.clear()

    def close(self) -> None:
        """Write what is pending (the writer's real end) and cut the provisional one off."""
        self._commit(b"")
        os.ftruncate(self._fd, self._written)
        os.close(self._fd)


class Rosbag2Writer:
    """rosbag2-compatible MCAP: CDR channels with ros2msg schemas and QoS metadata.

    Log times never decrease (``ros2 bag`` and rosbags read an unindexed file
    in file order): a message written late is logged at the latest time so
    far, its header stamp keeps the instant it describes.
    """

    def __init__(
        self,
        path: Path,
        *,
        library: str,
        flush_every: float = 0.5,
        wall: Callable[[], float] = time.monotonic,
    ) -> None:
        self.path = path
        self._file = _EndedFile(path)
        self._writer = Writer(self._file, compression=CompressionType.LZ4)  # type: ignore[arg-type]
        self._writer.start(profile=Profile.ROS2, library=library)
        self._file.flush()
        self.flush_every = flush_every
        self._wall = wall
        self._last_flush = wall()
        self._last_log_ns = 0
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, tuple[int, Callable[[Any], bytes]]] = {}
        self.counts: dict[str, int] = {}
        self.closed = False

    def channel(self, topic: str, msgdef: tuple[str, str], qos: str) -> int:
        """The channel of ``topic`` (registered with its schema and QoS on first use)."""
        cid = self._channels.get(topic)
        if cid is None:
            name, text = msgdef
            if name not in self._schemas:
                sid = self._writer.register_schema(name, SchemaEncoding.ROS2, text.encode())
                self._schemas[name] = (sid, serialize_dynamic(name, text)[name])
            cid = self._writer.register_channel(
                topic, MessageEncoding.CDR, self._schemas[name][0], {"offered_qos_profiles": qos}
            )
            self._channels[topic] = cid
        return cid

    def write(self, topic: str, msgdef: tuple[str, str], qos: str, log_ns: int, msg: dict) -> None:
        """Serialize ``msg`` (a dict of the message's fields) to CDR and log it."""
        cid = self.channel(topic, msgdef, qos)
        data = self._schemas[msgdef[0]][1](msg)
        log_ns = max(log_ns, self._last_log_ns)
        self._last_log_ns = log_ns
        n = self.counts.get(topic, 0)
        self._writer.add_message(cid, log_time=log_ns, publish_time=log_ns, data=data, sequence=n)
        self.counts[topic] = n + 1
        if self._wall() - self._last_flush >= self.flush_every:
            self.flush()

    def attach(self, name: str, media_type: str, data: bytes, log_ns: int) -> None:
        """A file in the recording (the cell file, the object library...): an attachment."""
        self._writer.add_attachment(log_ns, log_ns, name, media_type, data)
        self._file.flush()

    def metadata(self, name: str, values: dict[str, str]) -> None:
        """A metadata record (string pairs), e.g. what the recording is of."""
        self._writer.add_metadata(name, dict(values))
        self._file.flush()

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS with a provisional end (kill -9 safe)."""
        self._writer.flush()
        self._last_flush = self._wall()

    def close(self) -> None:
        """Write the summary and close the file (idempotent)."""
        if not self.closed:
            self.closed = True
            self._writer.finish()
            self._file.close()
