"""Errors raised by the device drivers."""

from __future__ import annotations


class DeviceError(RuntimeError):
    """A device refused a command, answered nonsense or is in a state that forbids it."""


class DeviceTimeout(DeviceError):
    """A device did not answer within the allowed time."""


class DeviceDisconnected(DeviceError):
    """The link to the device could not be opened or was lost."""
