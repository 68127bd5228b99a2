"""The localiser core: one BGR frame in, the robot's pose and the obstacles out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hierplan.geometry import ConvexPolygon
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import ImageError
from hierplan.vision.obstacles import ObstacleDetector
from hierplan.vision.robot import RobotDetector, RobotPose
from hierplan.vision.scene import MarkerSpec

__all__ = ["Localisation", "Localiser", "check_image", "read_image"]

ImageU8 = NDArray[np.uint8]


@dataclass(frozen=True)
class Localisation:
    """The result of one frame: the robot (``None`` when not found; ``reason`` says why) and
    the obstacles as convex polygons in ``map``; ``groups[k]`` is the obstacle that
    ``obstacles[k]`` is a piece of (the pieces of a non-convex obstacle share it; empty: one
    piece per obstacle)."""

    robot: RobotPose | None
    obstacles: tuple[ConvexPolygon, ...]
    reason: str = ""
    groups: tuple[int, ...] = ()

    def to_json(self) -> dict[str, Any]:
        """``{"robot": {"x", "y", "theta"} or None, "obstacles": [[[x, y], ...], ...],
        "groups": [obstacle of each piece]}``."""
        robot = None
        if self.robot is not None:
            robot = {"x": self.robot.x, "y": self.robot.y, "theta": self.robot.theta}
        return {
            "robot": robot,
            "obstacles": [[[float(x), float(y)] for x, y in p.vertices] for p in self.obstacles],
            "groups": list(self.groups or range(len(self.obstacles))),
        }


def check_image(image: Any, size: tuple[int, int]) -> ImageU8:
    """Return ``image`` if it is a BGR uint8 array of ``size`` (width, height).

    Raises:
        ImageError: not an array, wrong dtype, wrong number of channels, or wrong size.
    """
    if not isinstance(image, np.ndarray):
        raise ImageError(f"expected an image array, got {type(image).__name__}")
    if image.dtype != np.uint8:
        raise ImageError(f"expected an 8-bit image, got dtype {image.dtype}")
    if image.ndim != 3 or image.shape[2] != 3:
        raise ImageError(f"expected a 3-channel BGR image, got shape {image.shape}")
    w, h = size
    if image.shape[:2] != (h, w):
        raise ImageError(
            f"image is {image.shape[1]} x {image.shape[0]} px but the calibration is for {w} x {h}"
        )
    return image


def read_image(path: str | Path) -> ImageU8:
    """Read an image file as BGR uint8.

    Raises:
        ImageError: missing, unreadable or corrupt file.
    """
    p = Path(path)
    if not p.is_file():
        raise ImageError(f"{p}: no such image file")
    data = np.fromfile(p, dtype=np.uint8)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    if img is None:
        raise ImageError(f"{p}: cannot decode the image (corrupt or unsupported format)")
    return np.asarray(img, dtype=np.uint8)


class Localiser:
    """Robot and obstacle detection for frames taken through ``calibration``.

    With ``track=True`` (a video stream) the robot is first searched near where it was in
    the previous frame, which is several times cheaper, and the obstacle detector reuses its
    previous outlines while the frame's dark mask stays the same (see
    :class:`~hierplan.vision.obstacles.ObstacleDetector`, ``reuse``). Every frame is still
    judged on its own (no filtering): a miss falls back to searching the whole frame, and any
    change of the dark mask beyond edge noise measures the obstacles again.

    Each frame is split into its colour planes once, into buffers owned by the localiser,
    and both detectors read those planes.
    """

    def __init__(
        self,
        calibration: Calibration,
        markers: MarkerSpec | None = None,
        robot: RobotDetector | None = None,
        obstacles: ObstacleDetector | None = None,
        track: bool = False,
    ) -> None:
        self.calibration = calibration
        self.robot = robot or RobotDetector(calibration, markers)
        self.obstacles = obstacles or ObstacleDetector(calibration, reuse=track)
        self.track = track
        self._hint: tuple[float, float] | None = None
        w, h = calibration.image_size
        self._planes = [np.empty((h, w), np.uint8) for _ in range(3)]

    def _split(self, img: ImageU8) -> list[ImageU8]:
        """The B, G, R planes of ``img`` in the localiser's buffers (valid until the next
        frame)."""
        cv2.split(img, self._planes)
        return self._planes

    def _locate(self, img: ImageU8, ch: list[ImageU8]) -> RobotPose | None:
        if not self.track:
            return self.robot.detect(img, ch)
        pose = self.robot.detect(img, ch, self._hint)
        if pose is None:
            self._hint = None
        else:
            f, r = pose.front_px, pose.rear_px
            self._hint = ((f[0] + r[0]) / 2.0, (f[1] + r[1]) / 2.0)
        return pose

    def locate_robot(self, image: Any) -> RobotPose | None:
        """The robot's pose, or ``None`` (reason in ``self.robot.reason``).

        Raises:
            ImageError: see :func:`check_image`.
        """
        img = check_image(image, self.calibration.image_size)
        return self._locate(img, self._split(img))

    def process(self, image: Any, with_obstacles: bool = True) -> Localisation:
        """Robot and (optionally) obstacles of one frame.

        Raises:
            ImageError: see :func:`check_image`.
        """
        img = check_image(image, self.calibration.image_size)
        ch = self._split(img)
        pose = self._locate(img, ch)
        obs: tuple[ConvexPolygon, ...] = ()
        groups: tuple[int, ...] = ()
        if with_obstacles:
            centre = None
            if pose is not None:
                f, r = pose.front_px, pose.rear_px
                centre = ((f[0] + r[0]) / 2.0, (f[1] + r[1]) / 2.0)
            found = self.obstacles.detect_obstacles(img, ch, centre)
            obs = tuple(p for pieces in found for p in pieces)
            groups = tuple(g for g, pieces in enumerate(found) for _ in pieces)
        return Localisation(pose, obs, self.robot.reason if pose is None else "", groups)
