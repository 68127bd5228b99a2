"""The scene convention shared by the renderer and the detectors (colours BGR, sizes in metres).

- A light floor; obstacles are near-black, convex, flat-topped shapes.
- The robot's top is a mid/light-grey disc of the robot radius (never near-black, so it is not
  taken for an obstacle) carrying two flat coloured discs: the front one (default green) and the
  rear one (default blue), ``diameter`` across, centres ``spacing`` apart on the robot's axis.
  The robot's position is the midpoint of the disc centres; its heading points rear -> front.
"""

from __future__ import annotations

from dataclasses import dataclass

from hierplan.vision.errors import VisionError

__all__ = ["BGR", "MarkerSpec", "SceneStyle"]

BGR = tuple[int, int, int]


def _check_bgr(name: str, c: BGR) -> None:
    if len(c) != 3 or not all(isinstance(v, int) and 0 <= v <= 255 for v in c):
        raise VisionError(f"{name}: expected three integers in [0, 255] (B, G, R), got {c!r}")


@dataclass(frozen=True)
class MarkerSpec:
    """The robot's two top discs (metres, BGR colours).

    Raises:
        VisionError: non-positive sizes, discs overlapping, or a colour without chroma.
    """

    front_bgr: BGR = (0, 200, 0)
    rear_bgr: BGR = (200, 0, 0)
    diameter: float = 0.06
    spacing: float = 0.08

    def __post_init__(self) -> None:
        _check_bgr("front_bgr", self.front_bgr)
        _check_bgr("rear_bgr", self.rear_bgr)
        if not (self.diameter > 0 and self.spacing > 0):
            raise VisionError(
                f"marker diameter and spacing must be positive, got {self.diameter}, {self.spacing}"
            )
        if self.spacing < self.diameter:
            raise VisionError(
                f"marker spacing {self.spacing} m < diameter {self.diameter} m: the discs overlap"
            )
        for name, c in (("front_bgr", self.front_bgr), ("rear_bgr", self.rear_bgr)):
            if max(c) - min(c) < 60:
                raise VisionError(f"{name} {c!r} is too grey to segment by colour")


@dataclass(frozen=True)
class SceneStyle:
    """Colours (BGR) of the rendered scene."""

    floor_bgr: BGR = (205, 205, 205)
    obstacle_bgr: BGR = (25, 25, 25)
    body_bgr: BGR = (150, 150, 150)
    #: Outside the field (walls, room): neither floor-light nor obstacle-dark.
    surround_bgr: BGR = (165, 165, 165)
