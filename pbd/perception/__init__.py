"""Perception: AprilTag 6D poses, camera models, a pixel-rendering simulated camera and
the scene-layout memory with object permanence (see ``docs/perception.md``)."""

from pbd.perception.camera import CalibrationError, CameraModel, load_camera
from pbd.perception.detector import (
    AprilTagDetector,
    ArucoTagDetector,
    TagDetection,
    TagDetector,
    make_detector,
)
from pbd.perception.perceive import (
    Perceiver,
    PerceptionResult,
    TagMount,
    TagPose,
    TagTable,
    expected_visible,
    perceive,
)
from pbd.perception.scene_memory import (
    ObjectEstimate,
    ObjectObservation,
    SceneEvent,
    SceneMemory,
)
from pbd.perception.sim_camera import SimCamera, SimObject, SimScene, SimTable, TagFace
from pbd.perception.sources import (
    EndOfStream,
    FrameSource,
    ImageFolder,
    OpenCVCamera,
    SimCameraSource,
    SourceError,
    VideoFile,
)

__all__ = [
    "AprilTagDetector",
    "ArucoTagDetector",
    "CalibrationError",
    "CameraModel",
    "EndOfStream",
    "FrameSource",
    "ImageFolder",
    "ObjectEstimate",
    "ObjectObservation",
    "OpenCVCamera",
    "Perceiver",
    "PerceptionResult",
    "SceneEvent",
    "SceneMemory",
    "SimCamera",
    "SimCameraSource",
    "SimObject",
    "SimScene",
    "SimTable",
    "SourceError",
    "TagDetection",
    "TagDetector",
    "TagFace",
    "TagMount",
    "TagPose",
    "TagTable",
    "VideoFile",
    "expected_visible",
    "load_camera",
    "make_detector",
    "perceive",
]
