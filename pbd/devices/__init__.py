"""Device drivers and simulators: tactile sensor, haptic controller, grippers.

Every device is opened by URL through pyserial (``/dev/ttyACM0``,
``socket://127.0.0.1:PORT``, a simulator's pty path, ``loop://``). The pbd
tactile and haptic devices speak the framed protocol of
:mod:`pbd.devices.protocol`; the Robotiq 2F grippers speak Modbus RTU. This
package imports nothing of ``pbd.dsl``, ``pbd.bt`` or ``pbd.cell``.
"""

from pbd.devices.errors import DeviceDisconnected, DeviceError, DeviceTimeout
from pbd.devices.link import SerialLink, open_device
from pbd.devices.session import DeviceState

__all__ = [
    "DeviceDisconnected",
    "DeviceError",
    "DeviceState",
    "DeviceTimeout",
    "SerialLink",
    "open_device",
]
