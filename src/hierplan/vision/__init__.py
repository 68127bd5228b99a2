"""Overhead-camera vision: calibration, rendering, robot and obstacle detection (Sec. IV.B)."""

from __future__ import annotations

from hierplan.vision.calibration import (
    Calibration,
    default_calibration,
    load_calibration,
    parse_calibration,
    save_calibration,
)
from hierplan.vision.errors import CalibrationError, ImageError, VisionError
from hierplan.vision.image import ENCODINGS, image_from_buffer, image_to_buffer
from hierplan.vision.localiser import Localisation, Localiser, check_image, read_image
from hierplan.vision.obstacles import (
    ObstacleDetector,
    ObstacleTracker,
    TrackedObstacle,
    polygons_differ,
)
from hierplan.vision.render import Renderer, RenderOptions, render_frame
from hierplan.vision.robot import UNOBSERVED_VARIANCE, RobotDetector, RobotPose
from hierplan.vision.scene import MarkerSpec, SceneStyle
from hierplan.vision.tracking import Track

__all__ = [
    "ENCODINGS",
    "UNOBSERVED_VARIANCE",
    "Calibration",
    "CalibrationError",
    "ImageError",
    "Localisation",
    "Localiser",
    "MarkerSpec",
    "ObstacleDetector",
    "ObstacleTracker",
    "RenderOptions",
    "Renderer",
    "RobotDetector",
    "RobotPose",
    "SceneStyle",
    "Track",
    "TrackedObstacle",
    "VisionError",
    "check_image",
    "default_calibration",
    "image_from_buffer",
    "image_to_buffer",
    "load_calibration",
    "parse_calibration",
    "polygons_differ",
    "read_image",
    "render_frame",
    "save_calibration",
]
