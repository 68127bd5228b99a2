"""The localiser's executive: what to measure in each frame and when to publish the map.

:class:`LocaliserExecutive` wraps a :class:`~hierplan.vision.localiser.Localiser` and an
:class:`~hierplan.vision.obstacles.ObstacleTracker` with the rules of the ``localiser`` node, so
the node and the lockstep simulator (:mod:`hierplan.sim`) drive the same object:

- obstacles are detected in the first frames and then in every ``obstacle_every``-th one; an
  obstacle is published once the tracker confirmed it (seen in ``confirm`` of its last
  ``window`` detections, :class:`~hierplan.vision.obstacles.ObstacleTracker`), so the first
  list goes out after ``confirm`` detections and a one-frame speck never does;
- the obstacle list (ids stable across frames; the convex pieces of a non-convex obstacle
  share its id) is published when it changed (ids or pieces, or a vertex moved by more than
  ``obstacle_tolerance``) and at least every ``obstacle_period`` seconds, with the
  detector's ``outline_bound`` (:attr:`LocaliserExecutive.outline_bound`);
- the tracker (:class:`~hierplan.vision.tracking.ObstacleTracker`) also estimates each
  obstacle's velocity with its covariance and whether it moves; every frame that measured
  obstacles and moved the tracker forward (its stamp later than the last one) gives the
  confirmed tracks (:attr:`FrameOutput.tracks`), on the frame's stamp;
- a frame without the robot gives no pose (NO_POSE naming why); a malformed frame gives
  INVALID_INPUT and changes nothing.

Times are seconds on the caller's clock, passed in; nothing here reads a clock. The tracker
runs on the frames' stamps (``stamp`` of :meth:`LocaliserExecutive.on_frame`; the receipt time
``now`` when none is given).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hierplan.status import Status
from hierplan.vision.errors import ImageError, VisionError
from hierplan.vision.localiser import Localiser
from hierplan.vision.obstacles import polygons_differ
from hierplan.vision.robot import RobotPose
from hierplan.vision.tracking import ObstacleTracker, Track, TrackedObstacle

__all__ = ["FrameOutput", "LocaliserExecutive", "LocaliserRules", "tracker_for"]

#: A track is dropped after missing this long (s) as well as ``forget_after`` frames.
MISS_TIMEOUT = 0.5


def tracker_for(localiser: Localiser, **overrides: Any) -> ObstacleTracker:
    """The obstacle tracker of the localiser node for ``localiser``'s detector: a centroid
    noise of a third of the detector's ``outline_bound`` (the bound taken as three sigma; m),
    tracks dropped after ``MISS_TIMEOUT``; ``overrides``: any other
    :class:`~hierplan.vision.tracking.ObstacleTracker` parameter (e.g. ``accel_noise``).

    Raises:
        VisionError: a parameter out of range.
    """
    params: dict[str, Any] = {
        "measurement_sigma": max(float(localiser.obstacles.outline_bound) / 3.0, 1e-4),
        "miss_timeout": MISS_TIMEOUT,
    }
    params.update(overrides)
    return ObstacleTracker(**params)


@dataclass(frozen=True)
class LocaliserRules:
    """When to detect and publish obstacles (m, s, frames).

    Raises:
        VisionError: a value out of range (the message names it).
    """

    obstacle_tolerance: float = 0.02
    obstacle_period: float = 1.0
    obstacle_every: int = 1
    #: No frame (good or bad) for this long (s): STALE_INPUT.
    stale_timeout: float = 1.0
    #: Bit-identical frames for longer than this (s): STALE_INPUT "frozen" and no pose (a real
    #: sensor's noise never repeats an image; a hung driver that resends its last one does).
    #: 0: off (a noise-free simulated camera repeats frames while the robot stands).
    frozen_timeout: float = 0.25

    def __post_init__(self) -> None:
        if not (math.isfinite(self.obstacle_tolerance) and self.obstacle_tolerance >= 0):
            raise VisionError(f"obstacle_tolerance must be >= 0 m, got {self.obstacle_tolerance}")
        if not (math.isfinite(self.obstacle_period) and self.obstacle_period > 0):
            raise VisionError(f"obstacle_period must be > 0 s, got {self.obstacle_period}")
        if self.obstacle_every < 1:
            raise VisionError(f"obstacle_every must be >= 1, got {self.obstacle_every}")
        if not (math.isfinite(self.stale_timeout) and self.stale_timeout > 0):
            raise VisionError(f"stale_timeout must be > 0 s, got {self.stale_timeout}")
        if not (math.isfinite(self.frozen_timeout) and self.frozen_timeout >= 0):
            raise VisionError(f"frozen_timeout must be >= 0 s, got {self.frozen_timeout}")


@dataclass(frozen=True)
class FrameOutput:
    """What one frame gave: the robot's pose (``None``: not found), the obstacle list to
    publish now (``None``: nothing to publish), the localiser's health, and the confirmed
    obstacle tracks at this frame's stamp (``None``: the tracker did not run on it)."""

    pose: RobotPose | None
    obstacles: list[TrackedObstacle] | None
    status: Status
    message: str
    tracks: list[Track] | None = None


class LocaliserExecutive:
    """Per-frame decisions of the localiser (see the module docstring)."""

    def __init__(
        self,
        localiser: Localiser,
        rules: LocaliserRules | None = None,
        tracker: ObstacleTracker | None = None,
        started: float = 0.0,
    ) -> None:
        self.localiser = localiser
        self.rules = rules or LocaliserRules()
        self._tracker = tracker or tracker_for(localiser)
        self._published: list[TrackedObstacle] | None = None
        self._published_at = -math.inf
        self._frames = 0
        self._started = started  # s, the clock of ``now``
        self._last_frame: float | None = None
        self._previous: Any = None  # the last frame (a copy), for the frozen check
        self._previous_at = started
        self._frozen_since: float | None = None

    @property
    def published(self) -> list[TrackedObstacle] | None:
        """The obstacle list last published (``None``: none yet)."""
        return self._published

    @property
    def tracker(self) -> ObstacleTracker:
        """The obstacle tracker (its :meth:`~ObstacleTracker.tracks` are the latest)."""
        return self._tracker

    def on_frame(self, image: Any, now: float, stamp: float | None = None) -> FrameOutput:
        """Localise one frame received at ``now`` (s) and taken at ``stamp`` (s, the camera's
        clock; ``None``: ``now``)."""
        self._last_frame = now
        frozen = self._frozen(image, now)
        if frozen is not None:
            return FrameOutput(None, None, Status.STALE_INPUT, frozen)
        try:
            want_obstacles = (
                self._published is None or self._frames % self.rules.obstacle_every == 0
            )
            result = self.localiser.process(image, with_obstacles=want_obstacles)
        except ImageError as exc:
            return FrameOutput(None, None, Status.INVALID_INPUT, f"image: {exc}")
        self._frames += 1
        tracks: list[Track] | None = None
        obstacles: list[TrackedObstacle] | None = None
        if want_obstacles:
            before = self._tracker.updates
            obstacles = self._update(
                list(result.obstacles), list(result.groups), now, now if stamp is None else stamp
            )
            if self._tracker.updates > before and self._tracker.primed:
                tracks = self._tracker.tracks()
        if result.robot is None:
            return FrameOutput(
                None, obstacles, Status.NO_POSE, f"robot not found: {result.reason}", tracks
            )
        return FrameOutput(result.robot, obstacles, Status.OK, "localising", tracks)

    def _frozen(self, image: Any, now: float) -> str | None:
        """Why the stream counts as frozen at ``now``, else ``None``; remembers ``image``."""
        limit = self.rules.frozen_timeout
        if limit <= 0.0:
            return None
        prev = self._previous
        same = (
            isinstance(image, np.ndarray)
            and isinstance(prev, np.ndarray)
            and image.shape == prev.shape
            and np.array_equal(image, prev)
        )
        if not same:
            self._frozen_since = None
            self._previous = np.array(image, copy=True) if isinstance(image, np.ndarray) else None
            self._previous_at = now
            return None
        if self._frozen_since is None:
            self._frozen_since = self._previous_at
        held = now - self._frozen_since
        if held <= limit:
            return None
        return f"image_raw frozen: the same image for {held:.2f} s (frozen_timeout {limit:g} s)"

    def on_bad_frame(self, now: float, fault: str, topic: str = "image_raw") -> FrameOutput:
        """A frame that arrived at ``now`` (s) but could not be read (``fault``): it counts as
        input for the stale check, and the status is INVALID_INPUT naming ``topic``."""
        self._last_frame = now
        return FrameOutput(None, None, Status.INVALID_INPUT, f"{topic}: {fault}")

    def check_input(self, now: float) -> tuple[Status, str] | None:
        """STALE_INPUT and why when no frame arrived for ``stale_timeout`` (since ``started``
        when none has yet), else ``None`` (the status stands)."""
        timeout = self.rules.stale_timeout
        last = self._last_frame
        if last is None:
            if now - self._started > timeout:
                return Status.STALE_INPUT, "no image received yet"
        elif now - last > timeout:
            return Status.STALE_INPUT, f"no image for more than {timeout:g} s"
        return None

    @property
    def outline_bound(self) -> float:
        """How far (m) a real obstacle may reach beyond its published pieces (the obstacle
        detector's ``outline_bound``); consumers grow the obstacles by it."""
        return float(self.localiser.obstacles.outline_bound)

    def _update(
        self, polygons: list[Any], groups: list[int], now: float, stamp: float
    ) -> list[TrackedObstacle] | None:
        before = self._tracker.updates
        tracked = self._tracker.update(polygons, groups, stamp)
        if self._tracker.updates == before:
            return None  # an old or repeated stamp: nothing new
        if not self._tracker.primed:
            return None  # an obstacle needs ``confirm`` frames: no list is complete yet
        last = self._published
        tol = self.rules.obstacle_tolerance
        changed = (
            last is None
            or [t.id for t in last] != [t.id for t in tracked]
            or any(
                polygons_differ(a.polygon, b.polygon, tol)
                for a, b in zip(last, tracked, strict=True)
            )
        )
        if not changed and now - self._published_at < self.rules.obstacle_period:
            return None
        if changed:
            self._published = tracked
        self._published_at = now
        return self._published
