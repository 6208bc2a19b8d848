"""ROS 2 message definitions (ros2msg text, dependencies inlined) the recorder writes.

This is the concatenated form ``ros2 bag`` and Foxglove store in MCAP
schemas: the message's own fields, then each dependency after a line of
``=`` and ``MSG: package/Type``.
"""

from __future__ import annotations

_SEP = "=" * 80

_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
_TRANSFORM = "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n"
_TF_STAMPED = (
    "MSG: geometry_msgs/TransformStamped\n"
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
)


def _join(body: str, *deps: str) -> str:
    return body + "".join(f"{_SEP}\n{d}" for d in deps)


JOINT_STATE = (
    "sensor_msgs/msg/JointState",
    _join(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\n"
        "float64[] velocity\nfloat64[] effort\n",
        _HEADER,
        _TIME,
    ),
)
POSE_STAMPED = (
    "geometry_msgs/msg/PoseStamped",
    _join(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n", _HEADER, _TIME, _POSE, _POINT, _QUAT
    ),
)
FLUID_PRESSURE = (
    "sensor_msgs/msg/FluidPressure",
    _join("std_msgs/Header header\nfloat64 fluid_pressure\nfloat64 variance\n", _HEADER, _TIME),
)
TF_MESSAGE = (
    "tf2_msgs/msg/TFMessage",
    _join(
        "geometry_msgs/TransformStamped[] transforms\n",
        _TF_STAMPED,
        _HEADER,
        _TIME,
        _TRANSFORM,
        _VECTOR3,
        _QUAT,
    ),
)
