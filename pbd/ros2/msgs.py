"""The ROS 2 message types pbd exchanges, as DDS types (ROS 2's IDL mapping).

A ROS 2 message ``pkg/msg/Type`` travels as the DDS struct
``pkg::msg::dds_::Type_`` (final extensibility, plain CDR); field order and
types follow the ``.msg`` definitions of the ROS 2 distribution (Jazzy,
Kilted: unchanged for these types). An image's ``uint8[] data`` is declared
``sequence[uint8]`` (so the announced type is right) but (de)serialised as
``bytes`` (:func:`_as_octets`): the same CDR, without a Python int per pixel
(30 ms per VGA frame). No ``from __future__ import annotations``: Cyclone
resolves the field types at run time.
"""

import math
from dataclasses import dataclass, field

import cyclonedds.idl.annotations as annotate
from cyclonedds.idl import IdlStruct
from cyclonedds.idl._machinery import BytesMachine
from cyclonedds.idl.types import array, float32, float64, int32, sequence, uint8, uint32

from pbd import geometry
from pbd.geometry import Matrix

__all__ = [
    "CameraInfo",
    "ColorRGBA",
    "CompressedImage",
    "Duration",
    "Float64MultiArray",
    "Gid",
    "Header",
    "Image",
    "JointState",
    "Joy",
    "Marker",
    "MarkerArray",
    "MeshFile",
    "MultiArrayDimension",
    "MultiArrayLayout",
    "NodeEntitiesInfo",
    "ParticipantEntitiesInfo",
    "Point",
    "PointCloud2",
    "PointField",
    "Pose",
    "PoseStamped",
    "Quaternion",
    "RegionOfInterest",
    "String",
    "TFMessage",
    "Time",
    "Transform",
    "TransformStamped",
    "UVCoordinate",
    "Vector3",
    "matrix_of_pose",
    "matrix_of_transform",
    "pose_of_matrix",
    "seconds",
    "time_of",
    "transform_of_matrix",
]


def _ros(name: str) -> str:
    """The DDS type name of ROS 2 message ``pkg/Type``."""
    pkg, typ = name.split("/")
    return f"{pkg}::msg::dds_::{typ}_"


# -- builtin_interfaces, std_msgs ------------------------------------------------------
@dataclass
@annotate.final
class Time(IdlStruct, typename=_ros("builtin_interfaces/Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
@annotate.final
class Duration(IdlStruct, typename=_ros("builtin_interfaces/Duration")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
@annotate.final
class Header(IdlStruct, typename=_ros("std_msgs/Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
@annotate.final
class String(IdlStruct, typename=_ros("std_msgs/String")):
    data: str = ""


@dataclass
@annotate.final
class ColorRGBA(IdlStruct, typename=_ros("std_msgs/ColorRGBA")):
    r: float32 = 0.0
    g: float32 = 0.0
    b: float32 = 0.0
    a: float32 = 0.0


@dataclass
@annotate.final
class MultiArrayDimension(IdlStruct, typename=_ros("std_msgs/MultiArrayDimension")):
    label: str = ""
    size: uint32 = 0
    stride: uint32 = 0


@dataclass
@annotate.final
class MultiArrayLayout(IdlStruct, typename=_ros("std_msgs/MultiArrayLayout")):
    dim: sequence[MultiArrayDimension] = field(default_factory=list)
    data_offset: uint32 = 0


@dataclass
@annotate.final
class Float64MultiArray(IdlStruct, typename=_ros("std_msgs/Float64MultiArray")):
    layout: MultiArrayLayout = field(default_factory=MultiArrayLayout)
    data: sequence[float64] = field(default_factory=list)


# -- geometry_msgs, tf2_msgs -----------------------------------------------------------
@dataclass
@annotate.final
class Vector3(IdlStruct, typename=_ros("geometry_msgs/Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
@annotate.final
class Point(IdlStruct, typename=_ros("geometry_msgs/Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
@annotate.final
class Quaternion(IdlStruct, typename=_ros("geometry_msgs/Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
@annotate.final
class Transform(IdlStruct, typename=_ros("geometry_msgs/Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
@annotate.final
class TransformStamped(IdlStruct, typename=_ros("geometry_msgs/TransformStamped")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
@annotate.final
class TFMessage(IdlStruct, typename=_ros("tf2_msgs/TFMessage")):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
@annotate.final
class Pose(IdlStruct, typename=_ros("geometry_msgs/Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
@annotate.final
class PoseStamped(IdlStruct, typename=_ros("geometry_msgs/PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: Pose = field(default_factory=Pose)


# -- sensor_msgs -----------------------------------------------------------------------
@dataclass
@annotate.final
class JointState(IdlStruct, typename=_ros("sensor_msgs/JointState")):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
@annotate.final
class Image(IdlStruct, typename=_ros("sensor_msgs/Image")):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = b""  # type: ignore[assignment]  # bytes: see _as_octets


@dataclass
@annotate.final
class CompressedImage(IdlStruct, typename=_ros("sensor_msgs/CompressedImage")):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: sequence[uint8] = b""  # type: ignore[assignment]  # bytes: see _as_octets


@dataclass
@annotate.final
class PointField(IdlStruct, typename=_ros("sensor_msgs/PointField")):
    name: str = ""
    offset: uint32 = 0
    datatype: uint8 = 0
    count: uint32 = 0


@dataclass
@annotate.final
class PointCloud2(IdlStruct, typename=_ros("sensor_msgs/PointCloud2")):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    fields: sequence[PointField] = field(default_factory=list)
    is_bigendian: bool = False
    point_step: uint32 = 0
    row_step: uint32 = 0
    data: sequence[uint8] = b""  # type: ignore[assignment]  # bytes: see _as_octets
    is_dense: bool = False


@dataclass
@annotate.final
class RegionOfInterest(IdlStruct, typename=_ros("sensor_msgs/RegionOfInterest")):
    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@dataclass
@annotate.final
class CameraInfo(IdlStruct, typename=_ros("sensor_msgs/CameraInfo")):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: sequence[float64] = field(default_factory=list)
    k: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: array[float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
@annotate.final
class Joy(IdlStruct, typename=_ros("sensor_msgs/Joy")):
    header: Header = field(default_factory=Header)
    axes: sequence[float32] = field(default_factory=list)
    buttons: sequence[int32] = field(default_factory=list)


def _as_octets(cls: type[IdlStruct], member: str) -> None:
    """(De)serialise a ``sequence<uint8>`` member as ``bytes`` (identical CDR: a 4-aligned
    uint32 length, then the octets)."""
    idl = cls.__idl__
    idl.populate()
    idl.v1_machine.members_machines[member] = BytesMachine()
    idl.v2_machine.members_machines[member] = BytesMachine()


# -- visualization_msgs ----------------------------------------------------------------
@dataclass
@annotate.final
class UVCoordinate(IdlStruct, typename=_ros("visualization_msgs/UVCoordinate")):
    u: float32 = 0.0
    v: float32 = 0.0


@dataclass
@annotate.final
class MeshFile(IdlStruct, typename=_ros("visualization_msgs/MeshFile")):
    filename: str = ""
    data: sequence[uint8] = b""  # type: ignore[assignment]  # bytes: see _as_octets


@dataclass
@annotate.final
class Marker(IdlStruct, typename=_ros("visualization_msgs/Marker")):
    """A shape RViz and Foxglove draw; ``type`` and ``action`` take the class constants
    (the .msg's constants: unannotated, so neither dataclass fields nor IDL members)."""

    CUBE = 1
    SPHERE = 2
    CYLINDER = 3
    TEXT_VIEW_FACING = 9
    MESH_RESOURCE = 10
    ADD = 0
    DELETE = 2
    DELETEALL = 3

    header: Header = field(default_factory=Header)
    ns: str = ""
    id: int32 = 0
    type: int32 = 0
    action: int32 = 0
    pose: Pose = field(default_factory=Pose)
    scale: Vector3 = field(default_factory=Vector3)
    color: ColorRGBA = field(default_factory=ColorRGBA)
    lifetime: Duration = field(default_factory=Duration)
    frame_locked: bool = False
    points: sequence[Point] = field(default_factory=list)
    colors: sequence[ColorRGBA] = field(default_factory=list)
    texture_resource: str = ""
    texture: CompressedImage = field(default_factory=CompressedImage)
    uv_coordinates: sequence[UVCoordinate] = field(default_factory=list)
    text: str = ""
    mesh_resource: str = ""
    mesh_file: MeshFile = field(default_factory=MeshFile)
    mesh_use_embedded_materials: bool = False


@dataclass
@annotate.final
class MarkerArray(IdlStruct, typename=_ros("visualization_msgs/MarkerArray")):
    markers: sequence[Marker] = field(default_factory=list)


_as_octets(Image, "data")
_as_octets(PointCloud2, "data")
_as_octets(CompressedImage, "data")
_as_octets(MeshFile, "data")


# -- rmw_dds_common: the ROS graph -----------------------------------------------------
@dataclass
@annotate.final
class Gid(IdlStruct, typename=_ros("rmw_dds_common/Gid")):
    data: array[uint8, 16] = field(default_factory=lambda: bytes(16))


@dataclass
@annotate.final
class NodeEntitiesInfo(IdlStruct, typename=_ros("rmw_dds_common/NodeEntitiesInfo")):
    node_namespace: str = "/"
    node_name: str = ""
    reader_gid_seq: sequence[Gid] = field(default_factory=list)
    writer_gid_seq: sequence[Gid] = field(default_factory=list)


@dataclass
@annotate.final
class ParticipantEntitiesInfo(IdlStruct, typename=_ros("rmw_dds_common/ParticipantEntitiesInfo")):
    gid: Gid = field(default_factory=Gid)
    node_entities_info_seq: sequence[NodeEntitiesInfo] = field(default_factory=list)


# -- conversions -----------------------------------------------------------------------
def time_of(t: float) -> Time:
    """A ROS time from seconds (``nanosec`` always within [0, 1e9))."""
    ns = round(t * 1e9)
    return Time(ns // 1_000_000_000, ns % 1_000_000_000)


def seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def _quaternion(m: Matrix) -> Quaternion:
    x, y, z, w = geometry.matrix_to_quat(m[:3, :3])
    return Quaternion(float(x), float(y), float(z), float(w))


def transform_of_matrix(m: Matrix) -> Transform:
    t = m[:3, 3]
    return Transform(Vector3(float(t[0]), float(t[1]), float(t[2])), _quaternion(m))


def pose_of_matrix(m: Matrix) -> Pose:
    t = m[:3, 3]
    return Pose(Point(float(t[0]), float(t[1]), float(t[2])), _quaternion(m))


def _matrix(x: float, y: float, z: float, q: Quaternion) -> Matrix:
    norm = math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2)
    if not 0.99 < norm < 1.01:
        raise ValueError(f"quaternion ({q.x}, {q.y}, {q.z}, {q.w}) is not normalised")
    rot = geometry.quat_to_matrix(q.x / norm, q.y / norm, q.z / norm, q.w / norm)
    return geometry.transform(rot, (x, y, z))


def matrix_of_transform(t: Transform) -> Matrix:
    v = t.translation
    return _matrix(v.x, v.y, v.z, t.rotation)


def matrix_of_pose(p: Pose) -> Matrix:
    v = p.position
    return _matrix(v.x, v.y, v.z, p.orientation)
