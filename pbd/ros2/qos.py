"""ROS 2's QoS profiles as Cyclone DDS QoS (rmw's defaults, so rclpy endpoints match)."""

from __future__ import annotations

from cyclonedds.core import Policy, Qos
from cyclonedds.util import duration

_BLOCK = duration(milliseconds=100)


def default(depth: int = 10) -> Qos:
    """``rclcpp::QoS(depth)``: reliable, volatile, keep last."""
    return Qos(
        Policy.Reliability.Reliable(_BLOCK),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    )


def sensor_data(depth: int = 5) -> Qos:
    """``rmw_qos_profile_sensor_data``: best effort, volatile, keep last 5."""
    return Qos(
        Policy.Reliability.BestEffort,
        Policy.Durability.Volatile,
        Policy.History.KeepLast(depth),
    )


def latched(depth: int = 1) -> Qos:
    """Reliable, transient local: late joiners get the last ``depth`` samples."""
    return Qos(
        Policy.Reliability.Reliable(_BLOCK),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(depth),
    )


def tf() -> Qos:
    """tf2's ``DynamicBroadcasterQoS``: reliable, volatile, keep last 100."""
    return default(100)


def tf_static() -> Qos:
    """tf2's ``StaticBroadcasterQoS``: reliable, transient local, keep last 1."""
    return latched(1)
