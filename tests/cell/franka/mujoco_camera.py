"""The scene server's hand camera as a frame source (``read() -> (image, stamp)``), with
MuJoCo's depth (``read_depth()``: a :class:`~pbd.perception.sources.DepthSource`)."""

from __future__ import annotations

import socket
import time

import numpy as np


class MujocoHandCamera:
    """Frames (and depth) rendered by MuJoCo from the camera on franky-sim's hand, over
    loopback."""

    def __init__(self, host: str, port: int = 1401) -> None:
        self._sock = socket.create_connection((host, port), 10.0)
        self._file = self._sock.makefile("rb")

    def read(self) -> tuple[np.ndarray, float]:
        self._sock.sendall(b"frame\n")
        h, w = map(int, self._file.readline().split())
        data = self._file.read(h * w)
        return np.frombuffer(data, np.uint8).reshape(h, w).copy(), time.monotonic()

    def read_depth(self) -> tuple[np.ndarray, np.ndarray, float]:
        """The grey image and MuJoCo's depth at the same instant (metres, NaN: nothing)."""
        self._sock.sendall(b"rgbd\n")
        h, w = map(int, self._file.readline().split())
        grey = np.frombuffer(self._file.read(h * w), np.uint8).reshape(h, w).copy()
        depth = np.frombuffer(self._file.read(4 * h * w), np.float32).reshape(h, w).copy()
        return grey, depth, time.monotonic()

    def close(self) -> None:
        self._file.close()
        self._sock.close()
