"""Camera calibration: a plane-to-plane homography between image pixels and the field (``map``).

File format (YAML)::

    image_size: [320, 240]           # width, height in pixels
    field: [3.6576, 2.4384]          # optional: the field [0, w] x [0, h] (m); detection is
                                     # restricted to it when given
    points:                          # at least 4 correspondences, no three collinear
      - {pixel: [u, v], world: [x, y]}
      - ...

Pixel coordinates follow OpenCV: ``u`` grows to the right, ``v`` grows *downward*, and the
centre of the top-left pixel is (0, 0). World coordinates are metres in frame ``map`` (x right,
y up, REP 103). Because the homography is fitted from correspondences, a tilted camera (a
trapezoidal view of the field) works as well as one looking straight down.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml
from numpy.typing import ArrayLike, NDArray

from hierplan.vision.errors import CalibrationError

__all__ = [
    "Calibration",
    "default_calibration",
    "load_calibration",
    "parse_calibration",
    "save_calibration",
]

FloatArray = NDArray[np.float64]

#: Largest RMS reprojection error (px) accepted for a fitted homography.
MAX_REPROJECTION_PX = 2.0


def _apply(h: FloatArray, pts: FloatArray) -> FloatArray:
    q = pts @ h[:, :2].T + h[:, 2]
    out: FloatArray = np.asarray(q[:, :2] / q[:, 2:3], dtype=np.float64)
    return out


def _dlt_rank_ok(src: FloatArray, dst: FloatArray) -> bool:
    """Whether the correspondences determine a unique homography (DLT matrix of rank 8).

    Points are normalised first (Hartley) so the test is scale independent; three collinear
    points out of four, or all points on one line, make the rank drop.
    """

    def norm(p: FloatArray) -> FloatArray:
        c = p - p.mean(axis=0)
        s = math.sqrt(2.0) / max(float(np.sqrt((c**2).sum(axis=1)).mean()), 1e-300)
        out: FloatArray = c * s
        return out

    a, b = norm(src), norm(dst)
    rows = []
    for (x, y), (u, v) in zip(a, b, strict=True):
        rows.append([-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u])
        rows.append([0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v])
    sv = np.linalg.svd(np.array(rows), compute_uv=False)
    if len(sv) < 9:
        sv = np.concatenate([sv, np.zeros(9 - len(sv))])
    return bool(sv[7] > 1e-6 * sv[0])


class Calibration:
    """A validated pixel <-> world homography for images of ``image_size`` (width, height).

    Build one with :meth:`from_points` (or :func:`load_calibration`), which raises
    :class:`CalibrationError` for fewer than 4 points, non-finite values, degenerate
    (collinear) point sets, points on both sides of the horizon, or an inconsistent fit.
    """

    def __init__(
        self,
        image_size: tuple[int, int],
        pixels: FloatArray,
        world: FloatArray,
        world_to_pixel_h: FloatArray,
        field: tuple[float, float] | None,
    ) -> None:
        self.image_size = image_size
        self.pixels = pixels
        self.world = world
        self.H: FloatArray = world_to_pixel_h
        inv: FloatArray = np.asarray(np.linalg.inv(world_to_pixel_h), dtype=np.float64)
        self.H_inv: FloatArray = inv / inv[2, 2]
        self.field = field

    @classmethod
    def from_points(
        cls,
        image_size: Sequence[int],
        pixels: ArrayLike,
        world: ArrayLike,
        field: Sequence[float] | None = None,
    ) -> Calibration:
        """Fit the homography world -> pixel with ``cv2.findHomography`` and validate it.

        Raises:
            CalibrationError: see the class docstring; the message names the fault.
        """
        if len(image_size) != 2:
            raise CalibrationError(f"image_size: expected [width, height], got {image_size!r}")
        w, h = (int(s) for s in image_size)
        if w <= 0 or h <= 0 or w != image_size[0] or h != image_size[1]:
            raise CalibrationError(f"image_size: must be two positive integers, got {image_size!r}")
        try:
            px = np.array(pixels, dtype=np.float64)
            wd = np.array(world, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"points: coordinates are not numbers: {exc}") from exc
        if px.ndim != 2 or px.shape[1:] != (2,) or wd.shape != px.shape:
            raise CalibrationError(
                f"points: expected n pixel [u, v] and n world [x, y] pairs, got shapes "
                f"{px.shape} and {wd.shape}"
            )
        n = px.shape[0]
        if n < 4:
            raise CalibrationError(f"points: a homography needs at least 4 points, got {n}")
        if not (np.all(np.isfinite(px)) and np.all(np.isfinite(wd))):
            raise CalibrationError("points: a coordinate is NaN or infinite")
        if not _dlt_rank_ok(wd, px):
            raise CalibrationError(
                "points: degenerate correspondences (three of four points collinear, all points "
                "on one line, or repeated points); use at least 4 points in general position"
            )
        hmat, _ = cv2.findHomography(wd, px, 0)
        if hmat is None or not np.all(np.isfinite(hmat)) or abs(np.linalg.det(hmat)) < 1e-12:
            raise CalibrationError(
                "points: degenerate correspondences, cv2.findHomography found no valid "
                "homography (are three of the points collinear in the image or on the floor?)"
            )
        hmat = np.asarray(hmat, dtype=np.float64) / hmat[2, 2]
        q = wd @ hmat[2, :2] + hmat[2, 2]
        if not (np.all(q > 0) or np.all(q < 0)):
            raise CalibrationError("points: the points lie on both sides of the camera's horizon")
        err = float(np.sqrt(((_apply(hmat, wd) - px) ** 2).sum(axis=1).mean()))
        if err > MAX_REPROJECTION_PX:
            raise CalibrationError(
                f"points: inconsistent correspondences, RMS reprojection error {err:.2f} px "
                f"> {MAX_REPROJECTION_PX} px"
            )
        fld: tuple[float, float] | None = None
        if field is not None:
            if len(field) != 2:
                raise CalibrationError(f"field: expected [width, height], got {field!r}")
            fw, fh = float(field[0]), float(field[1])
            if not (math.isfinite(fw) and math.isfinite(fh) and fw > 0 and fh > 0):
                raise CalibrationError(f"field: must be two positive finite numbers, got {field!r}")
            fld = (fw, fh)
        return cls((w, h), px, wd, hmat, fld)

    def world_to_pixel(self, xy: ArrayLike) -> FloatArray:
        """Map world points (n x 2, m) to pixels (n x 2, u right, v down)."""
        return _apply(self.H, np.atleast_2d(np.asarray(xy, dtype=np.float64)))

    def pixel_to_world(self, uv: ArrayLike) -> FloatArray:
        """Map pixels (n x 2) to world points (n x 2, m) on the floor plane."""
        return _apply(self.H_inv, np.atleast_2d(np.asarray(uv, dtype=np.float64)))

    def jacobian_pixel_to_world(self, uv: ArrayLike) -> FloatArray:
        """d(world)/d(pixel) at pixel ``uv`` (2 x 2, m/px)."""
        u, v = (float(c) for c in np.asarray(uv, dtype=np.float64).ravel()[:2])
        h = self.H_inv
        q = h @ np.array([u, v, 1.0])
        x, y = q[0] / q[2], q[1] / q[2]
        return np.array(
            [
                [(h[0, 0] - x * h[2, 0]) / q[2], (h[0, 1] - x * h[2, 1]) / q[2]],
                [(h[1, 0] - y * h[2, 0]) / q[2], (h[1, 1] - y * h[2, 1]) / q[2]],
            ]
        )

    def pixels_per_metre(self, xy: ArrayLike) -> float:
        """Local linear scale (px/m) of the image at world point ``xy`` (geometric mean)."""
        uv = self.world_to_pixel(xy)[0]
        return 1.0 / math.sqrt(abs(float(np.linalg.det(self.jacobian_pixel_to_world(uv)))))

    def to_dict(self) -> dict[str, Any]:
        """The YAML-ready mapping of this calibration."""
        out: dict[str, Any] = {"image_size": [int(self.image_size[0]), int(self.image_size[1])]}
        if self.field is not None:
            out["field"] = [float(self.field[0]), float(self.field[1])]
        out["points"] = [
            {"pixel": [round(float(u), 4), round(float(v), 4)], "world": [float(x), float(y)]}
            for (u, v), (x, y) in zip(self.pixels, self.world, strict=True)
        ]
        return out


def parse_calibration(data: Any) -> Calibration:
    """Validate a calibration given as parsed YAML.

    Raises:
        CalibrationError: a missing key, a wrong type, or one of the faults of
            :meth:`Calibration.from_points`.
    """
    if not isinstance(data, Mapping):
        raise CalibrationError(
            f"calibration: expected a mapping with image_size and points, got {type(data).__name__}"
        )
    for key in ("image_size", "points"):
        if key not in data:
            raise CalibrationError(f"{key}: missing required key")
    size = data["image_size"]
    if (
        not isinstance(size, list | tuple)
        or len(size) != 2
        or not all(isinstance(s, int) and not isinstance(s, bool) for s in size)
    ):
        raise CalibrationError(f"image_size: expected [width, height] integers, got {size!r}")
    points = data["points"]
    if not isinstance(points, list):
        raise CalibrationError(f"points: expected a list, got {type(points).__name__}")
    px: list[list[float]] = []
    wd: list[list[float]] = []
    for i, p in enumerate(points):
        if not isinstance(p, Mapping):
            raise CalibrationError(f"points[{i}]: expected {{pixel: [u, v], world: [x, y]}}")
        for key, dest in (("pixel", px), ("world", wd)):
            if key not in p:
                raise CalibrationError(f"points[{i}].{key}: missing required key")
            val = p[key]
            if (
                not isinstance(val, list | tuple)
                or len(val) != 2
                or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in val)
            ):
                raise CalibrationError(f"points[{i}].{key}: expected two numbers, got {val!r}")
            if not all(math.isfinite(float(c)) for c in val):
                raise CalibrationError(f"points[{i}].{key}: NaN or infinite value {val!r}")
            dest.append([float(c) for c in val])
    field = data.get("field")
    if field is not None and (
        not isinstance(field, list | tuple)
        or not all(isinstance(c, int | float) and not isinstance(c, bool) for c in field)
    ):
        raise CalibrationError(f"field: expected [width, height] numbers, got {field!r}")
    return Calibration.from_points(
        size, np.array(px).reshape(-1, 2), np.array(wd).reshape(-1, 2), field
    )


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration YAML file.

    Raises:
        CalibrationError: the file is missing, unreadable, not YAML, or invalid.
    """
    p = Path(path)
    try:
        text = p.read_text()
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot read calibration file: {exc.strerror or exc}") from exc
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrationError(f"{p}: not valid YAML: {exc}") from exc
    try:
        return parse_calibration(data)
    except CalibrationError as exc:
        raise CalibrationError(f"{p}: {exc}") from exc


def save_calibration(calibration: Calibration, path: str | Path) -> None:
    """Write ``calibration`` as YAML to ``path``."""
    Path(path).write_text(yaml.safe_dump(calibration.to_dict(), sort_keys=False))


def default_calibration(
    field_size: Sequence[float],
    width: int = 320,
    height: int = 240,
    tilt: float = 0.0,
    margin_px: float = 4.0,
) -> Calibration:
    """The simulated camera's calibration: looking down at the field, fitted into the image.

    The field ``[0, w] x [0, h]`` (m) is centred in a ``width`` x ``height`` image with at least
    ``margin_px`` pixels around it, x to the right and y up (so world +y is image -v). ``tilt``
    in [0, 0.6] simulates a camera tilted towards the far (top, +y) edge: that edge appears
    shorter by the factor ``1 - tilt`` (a keystone, i.e. a true perspective homography).

    Raises:
        CalibrationError: a non-positive size or a tilt outside [0, 0.6].
    """
    fw, fh = float(field_size[0]), float(field_size[1])
    if not (fw > 0 and fh > 0 and math.isfinite(fw) and math.isfinite(fh)):
        raise CalibrationError(f"field size must be positive, got {field_size!r}")
    if width < 16 or height < 16:
        raise CalibrationError(f"image size too small: {width} x {height}")
    if not 0.0 <= tilt <= 0.6:
        raise CalibrationError(f"tilt must be in [0, 0.6], got {tilt}")
    s = min((width - 2 * margin_px) / fw, (height - 2 * margin_px) / fh)
    cu, cv = (width - 1) / 2.0, (height - 1) / 2.0
    hw, hh = s * fw / 2.0, s * fh / 2.0
    far = hw * (1.0 - tilt)
    corners_w = np.array([[0.0, 0.0], [fw, 0.0], [fw, fh], [0.0, fh]])
    corners_p = np.array(
        [[cu - hw, cv + hh], [cu + hw, cv + hh], [cu + far, cv - hh], [cu - far, cv - hh]]
    )
    h0: Any = cv2.getPerspectiveTransform(
        corners_w.astype(np.float32), corners_p.astype(np.float32)
    )
    gx, gy = np.meshgrid(np.linspace(0.0, fw, 3), np.linspace(0.0, fh, 3))
    world = np.column_stack([gx.ravel(), gy.ravel()])
    pixels = _apply(np.asarray(h0, dtype=np.float64), world)
    return Calibration.from_points((width, height), pixels, world, (fw, fh))
