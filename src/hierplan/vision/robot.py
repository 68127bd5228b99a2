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
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from hierplan.vision.calibration import Calibration
from hierplan.vision.errors import VisionError
from hierplan.vision.scene import BGR, MarkerSpec

__all__ = ["Blob", "RobotDetector", "RobotPose"]

FloatArray = NDArray[np.float64]
ImageU8 = NDArray[np.uint8]
#: cv2 without its stubs, for the scalar-operand calls the stubs do not describe.
_CV: Any = cv2
#: ``cv2.split`` of a BGR image.
Channels = Sequence[Any]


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


@dataclass(frozen=True)
class Blob:
    """One refined marker candidate: centre (px), centroid covariance (px^2), the area (px^2)
    of its half-maximum region, and its weighted second moments (px^2)."""

    u: float
    v: float
    cov: FloatArray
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


def _sandwich(j: list[list[float]], c: FloatArray) -> tuple[float, float, float]:
    """(a, b, d) of the symmetric 2 x 2 matrix J C J^T, C = [[c00, c01], [c01, c11]]."""
    c00, c01, c11 = float(c[0, 0]), float(c[0, 1]), float(c[1, 1])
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
        self, sig: ImageU8, image: ImageU8, off: tuple[int, int] = (0, 0), count: int = 3
    ) -> list[Blob]:
        """Up to ``count`` refined blobs at the strongest peaks of ``sig`` (modified in place:
        each found window is cleared so the next peak is a different blob). ``sig`` and
        ``image`` may be a crop whose top-left pixel is ``off`` (u, v) of the full frame; a
        blob touching the crop's border is refused (the caller then searches the whole frame)."""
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
            blob = self._refine(sig, image, u0, v0, u1, v1, off)
            sig[v0:v1, u0:u1] = 0
            if blob is not None:
                out.append(blob)
        return out

    def _refine(
        self,
        sig: ImageU8,
        image: ImageU8,
        u0: int,
        v0: int,
        u1: int,
        v1: int,
        off: tuple[int, int] = (0, 0),
    ) -> Blob | None:
        # Weights: the signal above ``floor_chroma`` (cv2.subtract saturates at 0); image
        # moments of the window in C (cv2.moments) give the weighted centroid and spread.
        win = _CV.subtract(sig[v0:v1, u0:u1], self._floor_u8)
        m = cv2.moments(win)
        total = m["m00"]
        if total <= 0:
            return None
        cu_w, cv_w = m["m10"] / total, m["m01"] / total  # window coordinates
        muu, mvv, muv = m["mu20"] / total, m["mu02"] / total, m["mu11"] / total
        peak = float(win.max())
        half_area = float(cv2.countNonZero(_CV.compare(win, 0.5 * peak, cv2.CMP_GE)))
        # Centroid covariance under i.i.d. pixel noise of std sigma on the weights:
        # var(cu) = sigma^2 * sum over weighted pixels of (u - cu)^2 / total^2. The sums over
        # the weighted pixels come from the binary moments, shifted to the weighted centroid.
        mb = cv2.moments(win, binaryImage=True)
        nb = mb["m00"]
        ou, ov = mb["m10"] / nb - cu_w, mb["m01"] / nb - cv_w
        suu = mb["mu20"] + nb * ou * ou
        svv = mb["mu02"] + nb * ov * ov
        suv = mb["mu11"] + nb * ou * ov
        sig_n = self._noise_estimate(image, u0, v0, u1, v1)
        k2 = sig_n * sig_n / (total * total)
        floor = 0.01**2  # residual sampling bias (px^2)
        cov = np.array([[k2 * suu + floor, k2 * suv], [k2 * suv, k2 * svv + floor]])
        return Blob(off[0] + u0 + cu_w, off[1] + v0 + cv_w, cov, half_area, (muu, mvv, muv))

    @staticmethod
    def _noise_estimate(image: ImageU8, u0: int, v0: int, u1: int, v1: int) -> float:
        # Next to the disc lies the robot's grey top (and maybe the floor): the median absolute
        # horizontal difference of one channel there (robust to the edge between the two)
        # estimates the pixel noise std (levels); median |N(0, 2 s^2)| = 0.954 s. (The chroma
        # signal mixes channels, but on a saturated marker the low channels sit at 0 and are
        # clipped, so its noise is close to one channel's.) At least 0.5 level.
        w = image.shape[1]
        strip = image[v0:v1, max(u0 - 4, 0) : u0, 1].astype(np.int16)
        if strip.shape[1] < 2:
            strip = image[v0:v1, u1 : min(u1 + 4, w), 1].astype(np.int16)
        if strip.shape[1] < 2:
            return 3.0
        d = np.abs(strip[:, 1:] - strip[:, :-1]).ravel()
        k = d.size // 2
        return max(0.5, float(np.partition(d, k)[k]) / 0.954)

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
        ``cv2.split(image)`` if the caller already has it. ``hint``: the robot's pixel
        position in the previous frame; the search then starts in a window around it
        (``track_radius`` m beyond the markers) and falls back to the whole frame."""
        if hint is not None:
            u, v = hint
            half = math.ceil(
                (self.markers.spacing / 2 + self.markers.diameter + self.track_radius)
                * self._px_per_m_max
            )
            h, w = image.shape[:2]
            u0, v0 = max(int(u) - half, 0), max(int(v) - half, 0)
            u1, v1 = min(int(u) + half + 1, w), min(int(v) + half + 1, h)
            if u1 - u0 > 4 and v1 - v0 > 4:
                crop = image[v0:v1, u0:u1]
                pose = self._detect(crop, cv2.split(crop), (u0, v0))
                if pose is not None:
                    return pose
        return self._detect(image, channels if channels is not None else cv2.split(image))

    def _detect(
        self, image: ImageU8, ch: Channels, off: tuple[int, int] = (0, 0)
    ) -> RobotPose | None:
        fronts = self._candidates(_chroma_signal(ch, *self._front), image, off)
        rears = self._candidates(_chroma_signal(ch, *self._rear), image, off)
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
        fa, fb, fd = _sandwich(jf, f.cov)
        ra, rb, rd = _sandwich(jr, r.cov)
        n0, n1 = -dy / (dist * dist), dx / (dist * dist)
        sa, sb, sd = fa + ra, fb + rb, fd + rd
        da, db, dd = fa - ra, fb - rb, fd - rd
        ct_x = (da * n0 + db * n1) / 2.0
        ct_y = (db * n0 + dd * n1) / 2.0
        ctt = n0 * n0 * sa + 2.0 * n0 * n1 * sb + n1 * n1 * sd
        cov = np.array([[sa / 4.0, sb / 4.0, ct_x], [sb / 4.0, sd / 4.0, ct_y], [ct_x, ct_y, ctt]])
        self.reason = ""
        return RobotPose((fx + rx) / 2.0, (fy + ry) / 2.0, theta, cov, (f.u, f.v), (r.u, r.v))
