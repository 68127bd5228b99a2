"""Rendering of the overhead camera's view (the simulated camera of the closed loop).

Shapes are drawn with sub-pixel coordinates on a supersampled canvas and area-averaged down,
so edges are anti-aliased like a real camera's; discs are polygons projected through the
calibration's homography, so perspective is exact. Then, in the order light reaches the
sensor: a linear lighting gradient (uneven illumination), Gaussian blur (optics) and Gaussian
noise (sensor). Images are BGR ``uint8``, ``height x width x 3``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtri

from hierplan.motion import ObstacleMotion
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError
from hierplan.vision.scene import BGR, MarkerSpec, SceneStyle
from hierplan.world import World

__all__ = ["RenderOptions", "Renderer", "render_frame"]

ImageU8 = NDArray[np.uint8]
_SHIFT = 4  # fixed-point bits of cv2.fillPoly coordinates (1/16 px)


#: Uniform draws per noise sample: 2^16 quantiles of the noise distribution.
_NOISE_LEVELS = 1 << 16


@dataclass(frozen=True)
class RenderOptions:
    """Image degradations. ``noise``: std of Gaussian noise (grey levels); ``blur``: std of the
    Gaussian blur (px, 0 = none); ``lighting``: relative brightness change from the image centre
    to the farthest corner along ``lighting_angle`` (rad, image axes), e.g. 0.3 = +-30 %;
    ``supersample``: canvas oversampling factor for anti-aliasing.

    Raises:
        VisionError: a negative or non-finite value, or ``lighting`` >= 1.
    """

    noise: float = 0.0
    blur: float = 0.0
    lighting: float = 0.0
    lighting_angle: float = 0.6
    supersample: int = 4

    def __post_init__(self) -> None:
        for name in ("noise", "blur", "lighting", "lighting_angle"):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise VisionError(f"render option {name} must be finite, got {v}")
        if self.noise < 0 or self.blur < 0 or not 0 <= self.lighting < 1:
            raise VisionError(
                f"render options: noise and blur must be >= 0 and lighting in [0, 1), got "
                f"noise={self.noise}, blur={self.blur}, lighting={self.lighting}"
            )
        if not 1 <= self.supersample <= 8:
            raise VisionError(f"supersample must be in [1, 8], got {self.supersample}")


def _disc(cx: float, cy: float, r: float, n: int = 48) -> NDArray[np.float64]:
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


class Renderer:
    """Renders a world's field as seen through ``calibration``, with the robot at any pose and
    the obstacles where they are at the frame's world time ``t`` (:meth:`World.at`).

    The static layer (floor and the obstacles that stand still from t = 0) is drawn once; each
    frame only redraws the neighbourhood of the robot and of the moving (or later appearing)
    obstacles, so a 320 x 240 frame of a static world takes about half a millisecond, 1.8 ms
    with noise 2 and blur 0.7 (CPU, this machine).
    """

    def __init__(
        self,
        world: World,
        calibration: Calibration,
        options: RenderOptions | None = None,
        markers: MarkerSpec | None = None,
        style: SceneStyle | None = None,
        body_radius: float | None = None,
    ) -> None:
        self.world = world
        self.calibration = calibration
        self.options = options or RenderOptions()
        self.markers = markers or MarkerSpec()
        self.style = style or SceneStyle()
        self.body_radius = world.robot.radius if body_radius is None else float(body_radius)
        if self.body_radius < self.markers.spacing / 2 + self.markers.diameter / 2:
            raise VisionError(
                f"robot top radius {self.body_radius} m too small for the markers "
                f"(spacing/2 + diameter/2 = {self.markers.spacing / 2 + self.markers.diameter / 2} m)"
            )
        w, h = calibration.image_size
        s = self.options.supersample
        self._s = s
        big = np.empty((h * s, w * s, 3), np.uint8)
        big[:] = self.style.surround_bgr
        fw, fh = world.field_size
        self._fill(big, [(0, 0), (fw, 0), (fw, fh), (0, fh)], self.style.floor_bgr)
        motions = world.motions or tuple(ObstacleMotion() for _ in world.outlines)
        for poly, m in zip(world.outlines, motions, strict=True):
            if m.static:  # any simple polygon: fillPoly fills concave loops
                self._fill(big, poly.vertices, self.style.obstacle_bgr)
        #: Whether any obstacle moves or appears: then each frame redraws them at its time.
        self._dynamic = any(not m.static for m in motions)
        self._motions = motions
        self._big = big
        self._static = np.asarray(cv2.resize(big, (w, h), interpolation=cv2.INTER_AREA), np.uint8)
        # Lighting gain: linear ramp from 1 - lighting to 1 + lighting across the image.
        u, v = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
        cu, cv = (w - 1) / 2.0, (h - 1) / 2.0
        ca, sa = math.cos(self.options.lighting_angle), math.sin(self.options.lighting_angle)
        ramp = (u - cu) * ca + (v - cv) * sa
        ramp /= max(float(np.abs(ramp).max()), 1e-9)
        self._gain = (1.0 + self.options.lighting * ramp)[:, :, None].astype(np.float32)
        # Sensor noise by inverse transform: entry k is the (k + 1/2) / 2^16 quantile of
        # N(0, noise^2) rounded to a grey level, indexed by uniform 16-bit draws. This is
        # round(N(0, noise^2)) with the tails beyond 4.3 standard deviations cut, at about a
        # fifth of the CPU of drawing floats (render with noise 2 and blur 0.7 at 320 x 240: 5.3 ms -> 1.8 ms CPU here).
        q = (np.arange(_NOISE_LEVELS, dtype=np.float64) + 0.5) / _NOISE_LEVELS
        self._noise_table = np.round(self.options.noise * ndtri(q)).astype(np.int16)

    def _to_canvas(self, xy: Sequence[Sequence[float]] | NDArray[np.float64]) -> NDArray[np.int32]:
        uv = self.calibration.world_to_pixel(np.asarray(xy, dtype=np.float64))
        big = (uv + 0.5) * self._s - 0.5  # pixel-centre convention on the supersampled canvas
        return np.round(big * (1 << _SHIFT)).astype(np.int32)

    def _fill(
        self,
        img: ImageU8,
        xy: Sequence[Sequence[float]] | NDArray[np.float64],
        color: BGR,
        offset: tuple[int, int] = (0, 0),
    ) -> None:
        pts = self._to_canvas(xy)
        pts -= np.array(offset, dtype=np.int32) * (1 << _SHIFT)
        cv2.fillPoly(img, [pts], tuple(int(c) for c in color), cv2.LINE_8, _SHIFT)

    def clean(self, pose: Sequence[float] | None, t: float = 0.0) -> ImageU8:
        """The noise-free, blur-free, evenly lit frame with the robot at ``pose`` (x, y, theta;
        ``None``: no robot in view) and the obstacles where they are at world time ``t`` (s).

        Raises:
            VisionError: the pose or ``t`` is not finite.
        """
        out = self._static.copy()
        if not math.isfinite(t):
            raise VisionError(f"frame time must be finite, got {t!r}")
        shapes: list[tuple[NDArray[np.float64], BGR]] = []
        if self._dynamic:
            for poly, m in zip(self.world.outlines, self._motions, strict=True):
                if not m.static and m.present(t):
                    moved = poly.vertices + np.asarray(m.offset(t))
                    shapes.append((moved, self.style.obstacle_bgr))
        if pose is not None:
            x, y, th = (float(c) for c in pose)
            if not all(math.isfinite(c) for c in (x, y, th)):
                raise VisionError(f"robot pose must be finite, got {tuple(pose)!r}")
            body = _disc(x, y, self.body_radius)
            with np.errstate(over="ignore", invalid="ignore"):
                seen = bool(np.isfinite(self.calibration.world_to_pixel(body)).all())
            if seen:  # else so far from the field that no pixel sees it
                mk = self.markers
                c, sn = math.cos(th), math.sin(th)
                half = mk.spacing / 2.0
                r = mk.diameter / 2.0
                shapes.append((body, self.style.body_bgr))
                shapes.append((_disc(x + half * c, y + half * sn, r), mk.front_bgr))
                shapes.append((_disc(x - half * c, y - half * sn, r), mk.rear_bgr))
        if not shapes:
            return out
        w, h = self.calibration.image_size
        s = self._s
        uv = self.calibration.world_to_pixel(np.vstack([xy for xy, _ in shapes]))
        u0 = max(math.floor(uv[:, 0].min()) - 2, 0)
        v0 = max(math.floor(uv[:, 1].min()) - 2, 0)
        u1 = min(math.ceil(uv[:, 0].max()) + 3, w)
        v1 = min(math.ceil(uv[:, 1].max()) + 3, h)
        if u1 <= u0 or v1 <= v0:
            return out  # everything drawn is outside the image
        patch = self._big[v0 * s : v1 * s, u0 * s : u1 * s].copy()
        off = (u0 * s, v0 * s)
        for xy, color in shapes:  # obstacles first, the robot on top
            self._fill(patch, xy, color, off)
        out[v0:v1, u0:u1] = cv2.resize(patch, (u1 - u0, v1 - v0), interpolation=cv2.INTER_AREA)
        return out

    def render(
        self,
        pose: Sequence[float] | None,
        rng: np.random.Generator | None = None,
        t: float = 0.0,
    ) -> ImageU8:
        """A camera frame with the robot at ``pose`` (or none) and the obstacles at world time
        ``t`` (s), degraded per the options.

        ``rng`` draws the noise (pass a seeded generator for reproducible frames).

        Raises:
            VisionError: the pose or ``t`` is not finite.
        """
        img = self.clean(pose, t)
        o = self.options
        if o.lighting == 0 and o.blur == 0 and o.noise == 0:
            return img
        if o.lighting > 0:
            f = img.astype(np.float32) * self._gain
            if o.blur > 0:
                f = np.asarray(cv2.GaussianBlur(f, (0, 0), o.blur), dtype=np.float32)
            base: ImageU8 = np.clip(f + 0.5, 0, 255).astype(np.uint8)
        elif o.blur > 0:
            base = np.asarray(cv2.GaussianBlur(img, (0, 0), o.blur), dtype=np.uint8)
        else:
            base = img
        if o.noise == 0:
            return base
        gen = rng if rng is not None else np.random.default_rng()
        draws = gen.integers(0, _NOISE_LEVELS, size=base.shape, dtype=np.uint16)
        noisy = base.astype(np.int16) + np.take(self._noise_table, draws)
        out: ImageU8 = np.clip(noisy, 0, 255).astype(np.uint8)
        return out


def render_frame(
    world: World,
    pose: Sequence[float] | None,
    calibration: Calibration,
    options: RenderOptions | None = None,
    markers: MarkerSpec | None = None,
    seed: int | None = None,
    t: float = 0.0,
) -> ImageU8:
    """One frame of ``world`` with the robot at ``pose`` and the obstacles at world time ``t``
    (s; see :class:`Renderer`)."""
    r = Renderer(world, calibration, options, markers)
    return r.render(pose, np.random.default_rng(seed), t)
