"""ROS 2 message definitions and QoS profiles of the recordings (rosbag2 MCAP).

A definition is the concatenated ``.msg`` text rosbag2 and Foxglove store in
MCAP schemas: the message's own fields, then each dependency after a line of
``=`` and ``MSG: package/Type``. Standard types (sensor_msgs, geometry_msgs,
tf2_msgs, vision_msgs, diagnostic_msgs) wherever ROS 2 has one; the two
things ROS 2 has no type for, a taught keyframe and a teach / run event, are
the ``pbd_msgs`` package below (documented in docs/teach.md), so every
channel of a recording is CDR with a ``.msg`` schema.

QoS: rosbag2 stores the publisher's offered profiles as YAML on each channel
(``offered_qos_profiles``), in the integer form every distribution since
Humble reads. ``ros2 bag play`` republishes with them: reliable and volatile
for streams, reliable and transient-local for ``/tf_static`` (late joiners
still get the static frames), as tf2's static broadcaster offers them.
"""

from __future__ import annotations

_SEP = "=" * 80

_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
_POINT = "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n"
_QUAT = "MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n"
_POSE = "MSG: geometry_msgs/Pose\nPoint position\nQuaternion orientation\n"
_POSE_COV = "MSG: geometry_msgs/PoseWithCovariance\nPose pose\nfloat64[36] covariance\n"
_TRANSFORM = "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n"
_TF_STAMPED = (
    "MSG: geometry_msgs/TransformStamped\n"
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n"
)
_ROI = (
    "MSG: sensor_msgs/RegionOfInterest\n"
    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
)
_HYPOTHESIS = "MSG: vision_msgs/ObjectHypothesis\nstring class_id\nfloat64 score\n"
_HYPOTHESIS_POSE = (
    "MSG: vision_msgs/ObjectHypothesisWithPose\n"
    "ObjectHypothesis hypothesis\ngeometry_msgs/PoseWithCovariance pose\n"
)
_BBOX3D = "MSG: vision_msgs/BoundingBox3D\ngeometry_msgs/Pose center\ngeometry_msgs/Vector3 size\n"
_DETECTION3D = (
    "MSG: vision_msgs/Detection3D\n"
    "std_msgs/Header header\nObjectHypothesisWithPose[] results\nBoundingBox3D bbox\nstring id\n"
)
_KEY_VALUE = "MSG: diagnostic_msgs/KeyValue\nstring key\nstring value\n"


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
COMPRESSED_IMAGE = (
    "sensor_msgs/msg/CompressedImage",
    _join("std_msgs/Header header\nstring format\nuint8[] data\n", _HEADER, _TIME),
)
CAMERA_INFO = (
    "sensor_msgs/msg/CameraInfo",
    _join(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
        "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
        "uint32 binning_y\nRegionOfInterest roi\n",
        _HEADER,
        _TIME,
        _ROI,
    ),
)
POINT_CLOUD2 = (
    "sensor_msgs/msg/PointCloud2",
    _join(
        "std_msgs/Header header\nuint32 height\nuint32 width\nPointField[] fields\n"
        "bool is_bigendian\nuint32 point_step\nuint32 row_step\nuint8[] data\n"
        "bool is_dense\n",
        _HEADER,
        _TIME,
        "MSG: sensor_msgs/PointField\nstring name\nuint32 offset\nuint8 datatype\nuint32 count\n",
    ),
)
DETECTION3D_ARRAY = (
    "vision_msgs/msg/Detection3DArray",
    _join(
        "std_msgs/Header header\nDetection3D[] detections\n",
        _HEADER,
        _TIME,
        _DETECTION3D,
        _HYPOTHESIS_POSE,
        _HYPOTHESIS,
        _POSE_COV,
        _POSE,
        _POINT,
        _QUAT,
        _BBOX3D,
        _VECTOR3,
    ),
)

KEYFRAME_MSG = """\
# A keyframe captured in pbd teach: the measured TCP pose at the button press.
std_msgs/Header header          # stamp: capture time; frame_id: world
string name                     # pre_grasp grasp post_grasp pre_place place post_place
string instance                 # the object (grasp keyframes) or the target (place keyframes)
string relative_frame           # object (grasp keyframes) or target (place keyframes)
geometry_msgs/Pose relative     # object_T_tcp (grasp) or target_T_object (place)
geometry_msgs/Pose world_t_tcp  # the measured TCP pose in the world
float64 gripper_width           # finger opening at the capture, m
"""
EVENT_MSG = """\
# Something that happened in a pbd teach session or a pbd run.
std_msgs/Header header             # stamp: when it happened (cell time on the epoch)
string kind                        # teach: keyframe, close, contact, pressure, refused, saved...
                                   # run: step_started, step_succeeded, step_failed, placement...
string step                        # the task step's JSON pointer (run), else empty
string label                       # the step's label (run), else empty
string message                     # what a person reads
diagnostic_msgs/KeyValue[] values  # the event's data (run), values as JSON text
"""
KEYFRAME = (
    "pbd_msgs/msg/Keyframe",
    _join(KEYFRAME_MSG, _HEADER, _TIME, _POSE, _POINT, _QUAT),
)
EVENT = ("pbd_msgs/msg/Event", _join(EVENT_MSG, _HEADER, _TIME, _KEY_VALUE))

_INFINITE = "    sec: 2147483647\n    nsec: 4294967295\n"


def qos_profile(*, transient_local: bool = False, depth: int = 10) -> str:
    """``offered_qos_profiles`` YAML: reliable, keep-last ``depth``, volatile or
    transient-local, automatic liveliness, no deadline or lifespan."""
    return (
        f"- history: 1\n  depth: {depth}\n  reliability: 1\n"
        f"  durability: {1 if transient_local else 2}\n"
        f"  deadline:\n{_INFINITE}  lifespan:\n{_INFINITE}  liveliness: 1\n"
        f"  liveliness_lease_duration:\n{_INFINITE}  avoid_ros_namespace_conventions: false\n"
    )


STREAM_QOS = qos_profile()
LATCHED_QOS = qos_profile(transient_local=True, depth=1)
