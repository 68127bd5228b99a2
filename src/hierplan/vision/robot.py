"""Robot detection: the two coloured top discs -> pose (x, y, heading) with a covariance.

Colour segmentation uses a chroma signal per marker colour: the smallest of the channels that
are high in the marker colour minus the largest of those that are low (for green
``G - max(B, R)``, for yellow ``min(G, R) - B``). Grey, white and black (floor, robot top,
obstacles) give about 0 whatever the brightness, so uneven lighting only scales the signal.
Marker colours should therefore be saturated primaries or secondaries (each of B, G, R clearly
high or low). Candidates are the strongest peaks of the signal (found with ``cv2.minMaxLoc``,
suppressing each found disc before looking for the next); each disc centre is then refined to sub-pixel precision with a signal-weighted centroid on a small
window, checked for size and roundness (a partly hidden disc is refused rather than trusted),
and front/rear candidates are paired by their world distance.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from hierplan.vision import native as _native
from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError
from hierplan.vision.scene import BGR, MarkerSpec

__all__ = ["UNOBSERVED_VARIANCE", "Blob", "RobotDetector", "RobotPose"]

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]
#: cv2 without its stubs, for the scalar-operand calls the stubs do not describe.
_CV: Any = cv2
#: ``cv2.split`` of a BGR image.
Channels = Sequence[Any]
#: Variance (m^2, rad^2) given to z, roll and pitch in a 6 x 6 pose covariance: the camera
#: does not observe them. Large rather than zero (the usual ROS practice for an unmeasured
#: component), so that a fusing filter ignores them instead of trusting a made-up zero.
UNOBSERVED_VARIANCE = 1.0e6


@dataclass(frozen=True)
class RobotPose:
    """A detected pose in ``map``: x, y (m), theta (rad, in (-pi, pi]) and the 3 x 3
    covariance of (x, y, theta) (m^2, m rad, rad^2); ``front_px``/``rear_px`` are the disc
    centres in the image (u, v)."""

    x: float
    y: float
    theta: float
    covariance: FloatArray
    front_px: tuple[float, float]
    rear_px: tuple[float, float]

    def covariance_6x6(self, unobserved: float = UNOBSERVED_VARIANCE) -> list[float]:
        """The covariance as ``geometry_msgs/PoseWithCovariance`` wants it: 36 floats, row
        major over (x, y, z, roll, pitch, yaw); (x, y, yaw) from :attr:`covariance`, the
        diagonal of z, roll and pitch ``unobserved``, their cross terms 0."""
        out = [0.0] * 36
        for i, k in enumerate((0, 1, 5)):
            for j, m in enumerate((0, 1, 5)):
                out[6 * k + m] = float(self.covariance[i, j])
        for k in (2, 3, 4):
            out[7 * k] = float(unobserved)
        return out


@dataclass(frozen=True)
class Blob:
    """One refined marker candidate: centre (px), centroid covariance per unit pixel-noise
    variance (px^2 per grey level^2), the area (px^2) of its half-maximum region, and its
    weighted second moments (px^2)."""

    u: float
    v: float
    cov: tuple[float, float, float]  # c_uu, c_uv, c_vv
    area: float
    moments: tuple[float, float, float]  # muu, mvv, muv


def _channel_split(bgr: BGR) -> tuple[list[int], list[int]]:
    """The channels (0 = B, 1 = G, 2 = R) that are high and low in the marker colour ``bgr``."""
    lo, hi = min(bgr), max(bgr)
    mid = (lo + hi) / 2.0
    high = [k for k in range(3) if bgr[k] > mid]
    return high, [k for k in range(3) if k not in high]


def _chroma_signal(ch: Channels, high: list[int], low: list[int]) -> ImageU8:
    """min(high channels) - max(low channels) of the split image ``ch``, saturated to [0, 255]."""
    top = ch[high[0]] if len(high) == 1 else cv2.min(ch[high[0]], ch[high[1]])
    bot = ch[low[0]] if len(low) == 1 else cv2.max(ch[low[0]], ch[low[1]])
    return np.asarray(cv2.subtract(top, bot), dtype=np.uint8)


def _sandwich(
    j: list[list[float]], c: tuple[float, float, float], scale: float
) -> tuple[float, float, float]:
    """(a, b, d) of the symmetric 2 x 2 matrix J C' J^T with C' = scale * C + f I, where
    C = [[c00, c01], [c01, c11]] and f = (0.03 px)^2 for the part of a centroid's error that
    is not noise (pixel sampling, the weighting's cut at ``floor_chroma``): with it the mean
    squared error over random poses matches the reported variance (see the tests)."""
    floor = 0.03**2
    c00, c01, c11 = scale * c[0] + floor, scale * c[1], scale * c[2] + floor
    (j00, j01), (j10, j11) = j
    p00, p01 = j00 * c00 + j01 * c01, j00 * c01 + j01 * c11
    p10, p11 = j10 * c00 + j11 * c01, j10 * c01 + j11 * c11
    return p00 * j00 + p01 * j01, p00 * j10 + p01 * j11, p10 * j10 + p11 * j11


class RobotDetector:
    """Finds the robot's markers in BGR frames taken through ``calibration``.

    ``min_chroma``: signal (grey levels) a pixel needs to seed a disc candidate; ``floor_chroma``:
    signal subtracted before weighting (rejects noise on grey); ``spacing_tolerance``: accepted
    relative error of the disc distance; ``area_range``: accepted ratio of measured to expected
    disc area; ``max_elongation``: accepted principal-moment ratio (a disc is 1; half a disc
    about 3.5).

    Raises:
        VisionError: a non-positive threshold or an empty range.
    """

    def __init__(
        self,
        calibration: Calibration,
        markers: MarkerSpec | None = None,
        min_chroma: float = 40.0,
        floor_chroma: float = 15.0,
        spacing_tolerance: float = 0.25,
        area_range: tuple[float, float] = (0.45, 2.2),
        max_elongation: float = 1.8,
        native: bool | None = None,
    ) -> None:
        if not 0 < floor_chroma < min_chroma <= 255:
            raise VisionError(
                f"need 0 < floor_chroma < min_chroma <= 255, got {floor_chroma}, {min_chroma}"
            )
        if (
            not 0 < area_range[0] < 1 < area_range[1]
            or max_elongation < 1
            or spacing_tolerance <= 0
        ):
            raise VisionError("robot detector: invalid area_range, max_elongation or tolerance")
        self.calibration = calibration
        self.markers = markers or MarkerSpec()
        self.min_chroma = float(min_chroma)
        self.floor_chroma = float(floor_chroma)
        self._floor_u8 = round(self.floor_chroma)
        self.track_radius = 0.1
        w, h = calibration.image_size
        corners = calibration.pixel_to_world([[0, 0], [w - 1, 0], [0, h - 1], [w - 1, h - 1]])
        self._px_per_m_max = max(calibration.pixels_per_metre(c) for c in corners)
        self.spacing_tolerance = float(spacing_tolerance)
        self.area_range = area_range
        self.max_elongation = float(max_elongation)
        self._front = _channel_split(self.markers.front_bgr)
        self._rear = _channel_split(self.markers.rear_bgr)
        if self._front == self._rear:
            raise VisionError(
                f"front {self.markers.front_bgr} and rear {self.markers.rear_bgr} marker colours "
                "are the same hue class; they must differ"
            )
        self._hinv = [[float(c) for c in row] for row in calibration.H_inv]
        self._det_hinv = float(np.linalg.det(calibration.H_inv))
        self._h = np.ascontiguousarray(calibration.H_inv, dtype=np.float64)
        self._lib = None if native is False else _native.load()
        if native and self._lib is None:
            raise VisionError(
                f"the native marker kernel {_native.LIBRARY_PATH.name} cannot be built or "
                "loaded (no C compiler?); use native=None or False"
            )
        self._rows = np.empty(calibration.image_size[1], np.int32)
        self._out = np.empty(9 * 3, np.float64)  # up to 3 blobs of 9 numbers
        #: Addresses for the C kernel of the arrays above (kept alive by ``self``).
        self._addr = (self._h.ctypes.data, self._rows.ctypes.data, self._out.ctypes.data)
        self.reason = ""

    def signal(self, image: ImageU8, bgr: BGR) -> ImageU8:
        """The chroma signal (uint8) of ``image`` for marker colour ``bgr``."""
        return _chroma_signal(cv2.split(image), *_channel_split(bgr))

    def _radius_px(self, u: float, v: float) -> float:
        """Expected disc radius (px) around pixel (u, v).

        For a homography the area scale is ``|det(H_inv)| / w^3`` with ``w`` the third
        homogeneous coordinate of ``H_inv @ (u, v, 1)``: plain float arithmetic, no arrays.
        """
        h = self._hinv
        q = h[2][0] * u + h[2][1] * v + h[2][2]
        m2_per_px2 = abs(self._det_hinv / (q * q * q))
        return self.markers.diameter / 2.0 / math.sqrt(m2_per_px2)

    def _candidates(
        self, sig: ImageU8, off: tuple[int, int] = (0, 0), count: int = 3
    ) -> list[Blob]:
        """Up to ``count`` refined blobs at the strongest peaks of ``sig`` (modified in place:
        each found window is cleared so the next peak is a different blob). ``sig`` may be a
        crop whose top-left pixel is ``off`` (u, v) of the full frame; a blob touching the
        crop's border is refused (the caller then searches the whole frame). The blobs'
        ``cov`` is per unit pixel-noise variance (see :meth:`_refine`)."""
        h, w = sig.shape
        out: list[Blob] = []
        for _ in range(count):
            _, peak_val, _, (pu, pv) = cv2.minMaxLoc(sig)
            if peak_val < self.min_chroma:
                break
            half = math.ceil(self._radius_px(pu + off[0], pv + off[1]) * 1.6) + 2
            u0, v0 = pu - half, pv - half
            u1, v1 = pu + half + 1, pv + half + 1
            if u0 < 0 or v0 < 0 or u1 > w or v1 > h:
                # A disc cut by the image border would give a biased centre: refuse it.
                sig[max(v0, 0) : v1, max(u0, 0) : u1] = 0
                continue
            blob = self._refine(sig, u0, v0, u1, v1, peak_val - self._floor_u8, off)
            sig[v0:v1, u0:u1] = 0
            if blob is not None:
                out.append(blob)
        return out

    def _refine(
        self,
        sig: ImageU8,
        u0: int,
        v0: int,
        u1: int,
        v1: int,
        peak: float,
        off: tuple[int, int] = (0, 0),
    ) -> Blob | None:
        """The blob in window [u0, u1) x [v0, v1) of ``sig`` whose largest weight is ``peak``
        (the window holds the signal's maximum). Its ``cov`` is the centroid covariance for a
        pixel noise of one grey level (scaled by the frame's noise variance once a pair is
        accepted, so that rejected candidates cost no noise estimate)."""
        # Weights: the signal above ``floor_chroma`` (cv2.subtract saturates at 0); image
        # moments of the window in C (cv2.moments) give the weighted centroid and spread.
        win = _CV.subtract(sig[v0:v1, u0:u1], self._floor_u8)
        m = cv2.moments(win)
        total = m["m00"]
        if total <= 0:
            return None
        cu_w, cv_w = m["m10"] / total, m["m01"] / total  # window coordinates
        muu, mvv, muv = m["mu20"] / total, m["mu02"] / total, m["mu11"] / total
        half_area = float(cv2.countNonZero(_CV.compare(win, 0.5 * peak, cv2.CMP_GE)))
        # Centroid covariance under i.i.d. pixel noise of std sigma on the weights:
        # var(cu) = sigma^2 * sum over weighted pixels of (u - cu)^2 / total^2. The sums over
        # the weighted pixels come from the binary moments, shifted to the weighted centroid.
        mb = cv2.moments(win, binaryImage=True)
        nb = mb["m00"]
        ou, ov = mb["m10"] / nb - cu_w, mb["m01"] / nb - cv_w
        k2 = 1.0 / (total * total)
        suu = k2 * (mb["mu20"] + nb * ou * ou)
        svv = k2 * (mb["mu02"] + nb * ov * ov)
        suv = k2 * (mb["mu11"] + nb * ou * ov)
        return Blob(
            off[0] + u0 + cu_w, off[1] + v0 + cv_w, (suu, suv, svv), half_area, (muu, mvv, muv)
        )

    def noise_level(self, green: ImageU8) -> float:
        """The frame's pixel noise std (grey levels), from one channel of the whole frame.

        Horizontal differences of neighbouring pixels on about ten rows spread over the
        image: on flat areas (floor, robot top) they are N(0, 2 sigma^2), so sigma^2 is half
        their mean square; the few that straddle an edge are trimmed (see below). A frame-wide
        estimate is far steadier than one from the few pixels next to a marker, which often
        straddle the edge of the robot's top; it assumes the noise does not depend much on
        the brightness (true of the simulated camera; a real camera's shot noise makes it a
        little conservative on the darker markers). At least 0.5 level.
        """
        block = green[2 :: max(green.shape[0] // 10, 1)]  # ~10 rows, a view
        d = cv2.absdiff(block[:, 1:], block[:, :-1])
        # |N(0, 2 s^2)| has mean 1.13 s = 0.80 of its std; the edges inflate the plain mean a
        # little, so a cap at 5 times it is at least 4 stds of pure noise (trims < 0.2 % of
        # its variance) yet drops the large differences across edges.
        cap = 5.0 * cv2.mean(d)[0] + 2.0
        keep = _CV.compare(d, cap, cv2.CMP_LE)
        mean, sd = cv2.meanStdDev(d, mask=keep)
        var_d = float(mean[0, 0]) ** 2 + float(sd[0, 0]) ** 2  # E[d^2]; E[d] = 0
        return max(0.5, math.sqrt(var_d / 2.0))

    def _expected_area(self, uv: tuple[float, float]) -> float:
        r = self._radius_px(*uv)
        return math.pi * r * r

    def elongation(self, b: Blob) -> float:
        """Ratio of the principal second moments of ``b`` measured on the floor plane (the
        pixel moments whitened by the local pixel -> world Jacobian, so that perspective
        foreshortening does not count): 1 for a whole disc, about 3.5 for half a disc."""
        _, _, j = self._to_world(b.u, b.v)
        muu, mvv, muv = b.moments
        # M_world = J M J^T, 2 x 2, by hand.
        a00 = j[0][0] * muu + j[0][1] * muv
        a01 = j[0][0] * muv + j[0][1] * mvv
        a10 = j[1][0] * muu + j[1][1] * muv
        a11 = j[1][0] * muv + j[1][1] * mvv
        m00 = a00 * j[0][0] + a01 * j[0][1]
        m11 = a10 * j[1][0] + a11 * j[1][1]
        m01 = a00 * j[1][0] + a01 * j[1][1]
        tr, det = m00 + m11, m00 * m11 - m01 * m01
        disc = math.sqrt(max(tr * tr / 4 - det, 0.0))
        lmin, lmax = tr / 2 - disc, tr / 2 + disc
        return lmax / lmin if lmin > 0 else math.inf

    def _plausible(self, b: Blob) -> bool:
        ratio = b.area / self._expected_area((b.u, b.v))
        lo, hi = self.area_range
        return lo <= ratio <= hi and self.elongation(b) <= self.max_elongation

    def _to_world(self, u: float, v: float) -> tuple[float, float, list[list[float]]]:
        """World point of pixel (u, v) and the 2 x 2 Jacobian d(world)/d(pixel) (floats)."""
        h = self._hinv
        q = h[2][0] * u + h[2][1] * v + h[2][2]
        x = (h[0][0] * u + h[0][1] * v + h[0][2]) / q
        y = (h[1][0] * u + h[1][1] * v + h[1][2]) / q
        jac = [
            [(h[0][0] - x * h[2][0]) / q, (h[0][1] - x * h[2][1]) / q],
            [(h[1][0] - y * h[2][0]) / q, (h[1][1] - y * h[2][1]) / q],
        ]
        return x, y, jac

    def detect(
        self,
        image: ImageU8,
        channels: Channels | None = None,
        hint: tuple[float, float] | None = None,
    ) -> RobotPose | None:
        """The robot's pose in ``image`` (BGR uint8 of the calibration's size), or ``None``
        when no valid marker pair is visible (``self.reason`` then says why). ``channels``:
        ``cv2.split(image)`` if the caller already has it (the Python path reads it; the C
        kernel reads ``image``). ``hint``: the robot's pixel position in the previous frame;
        the search then starts in a window around it (``track_radius`` m beyond the markers)
        and falls back to the whole frame."""
        h, w = image.shape[:2]
        ch = channels if channels is not None else cv2.split(image)
        if hint is not None:
            u, v = hint
            half = math.ceil(
                (self.markers.spacing / 2 + self.markers.diameter + self.track_radius)
                * self._px_per_m_max
            )
            u0, v0 = max(int(u) - half, 0), max(int(v) - half, 0)
            u1, v1 = min(int(u) + half + 1, w), min(int(v) + half + 1, h)
            if u1 - u0 > 4 and v1 - v0 > 4:
                # One candidate per colour: if it is not the robot's, the whole frame is
                # searched (with several candidates) anyway.
                pose = self._search(image, ch, (u0, v0, u1, v1), 1)
                if pose is not None:
                    return pose
        return self._search(image, ch, (0, 0, w, h), 3)

    def _search(
        self, image: ImageU8, ch: Channels, region: tuple[int, int, int, int], count: int
    ) -> RobotPose | None:
        """The pose from up to ``count`` candidates per colour in ``region`` (u0, v0, u1, v1)
        of the frame ``image`` split into ``ch``."""
        u0, v0, u1, v1 = region
        crop = [c[v0:v1, u0:u1] for c in ch]  # views: no copy
        sig_f = _chroma_signal(crop, *self._front)
        sig_r = _chroma_signal(crop, *self._rear)
        lib = self._lib
        if lib is None:
            fronts = self._candidates(sig_f, (u0, v0), count)
            rears = self._candidates(sig_r, (u0, v0), count)
        else:
            fronts = self._native_blobs(lib, sig_f, (u0, v0), count)
            rears = self._native_blobs(lib, sig_r, (u0, v0), count)
        if lib is not None and image.strides[1:] == (3, 1):
            return self._detect(fronts, rears, lambda: _native.noise_level(lib, image))
        green = cast(ImageU8, ch[1])
        return self._detect(fronts, rears, lambda: self.noise_level(green))

    def _native_blobs(self, lib: Any, sig: ImageU8, off: tuple[int, int], count: int) -> list[Blob]:
        """:meth:`_candidates` by the C kernel (the same blobs to rounding)."""
        out = self._out
        n = _native.marker_blobs(
            lib,
            sig,
            off,
            math.ceil(self.min_chroma),
            self._floor_u8,
            count,
            self._addr[0],
            self._det_hinv,
            self.markers.diameter / 2.0,
            self._addr[1],
            self._addr[2],
        )
        rows = out[: 9 * n].tolist()
        return [
            Blob(r[0], r[1], (r[2], r[3], r[4]), r[5], (r[6], r[7], r[8]))
            for r in (rows[9 * k : 9 * k + 9] for k in range(n))
        ]

    def _detect(
        self, fronts: list[Blob], rears: list[Blob], noise: Callable[[], float]
    ) -> RobotPose | None:
        """The pose from the candidate blobs of the two colours; ``noise()``: the frame's
        pixel noise std (called only once a pair is accepted)."""
        if not fronts or not rears:
            missing = "front" if not fronts else "rear"
            self.reason = f"{missing} marker not in view"
            return None
        fw = [self._to_world(b.u, b.v) for b in fronts]
        rw = [self._to_world(b.u, b.v) for b in rears]
        s = self.markers.spacing
        best: tuple[float, int, int, float] | None = None
        for i, (fx, fy, _) in enumerate(fw):
            for j, (rx, ry, _) in enumerate(rw):
                d = math.hypot(fx - rx, fy - ry)
                err = abs(d - s) / s
                if best is None or err < best[0]:
                    best = (err, i, j, d)
        assert best is not None
        err, i, j, dist = best
        if err > self.spacing_tolerance:
            self.reason = f"no front/rear marker pair at {s} m spacing (closest {dist:.3f} m)"
            return None
        f, r = fronts[i], rears[j]
        if not (self._plausible(f) and self._plausible(r)):
            self.reason = "a marker is partly hidden or malformed"
            return None
        fx, fy, jf = fw[i]
        rx, ry, jr = rw[j]
        dx, dy = fx - rx, fy - ry
        theta = math.atan2(dy, dx)
        # Propagate the centroid covariances: world = J * pixel for each disc; the midpoint
        # takes half of each, the heading d(theta)/d(front) = n = (-dy, dx) / d^2 = -d/d(rear).
        # (Plain float arithmetic: a handful of 2 x 2 products costs less than numpy calls.)
        s2 = noise() ** 2
        fa, fb, fd = _sandwich(jf, f.cov, s2)
        ra, rb, rd = _sandwich(jr, r.cov, s2)
        n0, n1 = -dy / (dist * dist), dx / (dist * dist)
        sa, sb, sd = fa + ra, fb + rb, fd + rd
        da, db, dd = fa - ra, fb - rb, fd - rd
        ct_x = (da * n0 + db * n1) / 2.0
        ct_y = (db * n0 + dd * n1) / 2.0
        ctt = n0 * n0 * sa + 2.0 * n0 * n1 * sb + n1 * n1 * sd
        cov = np.array([[sa / 4.0, sb / 4.0, ct_x], [sb / 4.0, sd / 4.0, ct_y], [ct_x, ct_y, ctt]])
        self.reason = ""
        return RobotPose((fx + rx) / 2.0, (fy + ry) / 2.0, theta, cov, (f.u, f.v), (r.u, r.v))
