/* Marker blobs of the overhead-camera localiser (hierplan.vision.robot), in C.
 *
 * The same steps as RobotDetector._candidates / _refine / noise_level in Python (which stay
 * the reference and the fallback; the tests compare the two), without their per-call
 * overhead: some ten OpenCV calls per marker candidate become one call per marker colour.
 * The chroma signal itself stays with OpenCV (SIMD on the colour planes).
 */
#include <math.h>
#include <stdint.h>
#include <string.h>

static int row_max(const uint8_t *row, int32_t w) {
    int m = 0;
    for (int32_t u = 0; u < w; ++u) m = row[u] > m ? row[u] : m;
    return m;
}

/* Up to `count` blobs of one marker colour in the chroma signal `sig` (w x ht bytes, row
 * stride `stride`; modified: each window is cleared), whose pixel (0, 0) is pixel
 * (off_u, off_v) of the image, as RobotDetector._candidates: the strongest remaining peak
 * (first in row-major order, as cv2.minMaxLoc) at least min_chroma seeds a window of
 * half-size ceil(1.6 r) + 2, r the expected disc radius (px) there from the homography h
 * (pixel -> world, 3 x 3 row major, determinant det_h) and the disc radius radius_m; a window
 * leaving `sig` is cleared and skipped; else the signal above `floor_` weights the centroid.
 * Per blob 9 doubles: u, v (image px), the centroid covariance per unit pixel-noise variance
 * (c_uu, c_uv, c_vv), the half-maximum area (px^2) and the weighted second moments (mu_uu,
 * mu_vv, mu_uv). Returns the number of blobs. rmax: scratch of ht ints (row maxima, so that
 * each further peak costs a scan of the rows a window touched, not of the whole signal). */
int32_t hp_marker_blobs(uint8_t *sig, int64_t stride, int32_t w, int32_t ht, int32_t off_u,
                        int32_t off_v, int32_t min_chroma, int32_t floor_, int32_t count,
                        const double *h, double det_h, double radius_m, double *out,
                        int32_t *rmax) {
    for (int32_t v = 0; v < ht; ++v) rmax[v] = row_max(sig + v * stride, w);
    int32_t found = 0;
    for (int32_t it = 0; it < count; ++it) {
        int best = -1;
        int32_t pv = 0;
        for (int32_t v = 0; v < ht; ++v) {
            if (rmax[v] > best) {
                best = rmax[v];
                pv = v;
            }
        }
        if (best < min_chroma) break;
        int32_t pu = 0;
        const uint8_t *prow = sig + pv * stride;
        while (prow[pu] != best) ++pu;
        const double fu = pu + off_u, fv = pv + off_v;
        const double q = h[6] * fu + h[7] * fv + h[8];
        const double m2 = fabs(det_h / (q * q * q));
        const double r = radius_m / sqrt(m2);
        const int32_t half = (int32_t)ceil(r * 1.6) + 2;
        const int32_t a0 = pu - half, b0 = pv - half, a1 = pu + half + 1, b1 = pv + half + 1;
        const int32_t c0 = a0 > 0 ? a0 : 0, d0 = b0 > 0 ? b0 : 0;
        const int32_t c1 = a1 < w ? a1 : w, d1 = b1 < ht ? b1 : ht;
        if (a0 < 0 || b0 < 0 || a1 > w || b1 > ht) {
            for (int32_t v = d0; v < d1; ++v) {
                memset(sig + v * stride + c0, 0, (size_t)(c1 - c0));
                rmax[v] = row_max(sig + v * stride, w);
            }
            continue;
        }
        /* weighted and binary sums over the window, in window coordinates */
        double s0 = 0, su = 0, sv = 0, suu = 0, svv = 0, suv = 0;
        double n0 = 0, nu = 0, nv = 0, nuu = 0, nvv = 0, nuv = 0, nhalf = 0;
        const double thr = 0.5 * (best - floor_);
        for (int32_t v = b0; v < b1; ++v) {
            uint8_t *row = sig + v * stride;
            const double y = v - b0;
            for (int32_t u = a0; u < a1; ++u) {
                const int wt = row[u] - floor_;
                row[u] = 0;
                if (wt <= 0) continue;
                const double x = u - a0;
                s0 += wt;
                su += wt * x;
                sv += wt * y;
                suu += wt * x * x;
                svv += wt * y * y;
                suv += wt * x * y;
                n0 += 1;
                nu += x;
                nv += y;
                nuu += x * x;
                nvv += y * y;
                nuv += x * y;
                if (wt >= thr) nhalf += 1;
            }
            rmax[v] = row_max(row, w);
        }
        if (s0 <= 0) continue;
        const double cu = su / s0, cv = sv / s0;
        const double muu = suu / s0 - cu * cu, mvv = svv / s0 - cv * cv, muv = suv / s0 - cu * cv;
        /* sums of (x - cu)^2 etc. over the weighted pixels, divided by the total weight^2 */
        const double k2 = 1.0 / (s0 * s0);
        const double buu = nuu - 2 * cu * nu + n0 * cu * cu;
        const double bvv = nvv - 2 * cv * nv + n0 * cv * cv;
        const double buv = nuv - cu * nv - cv * nu + n0 * cu * cv;
        double *o = out + 9 * found;
        o[0] = off_u + a0 + cu;
        o[1] = off_v + b0 + cv;
        o[2] = k2 * buu;
        o[3] = k2 * buv;
        o[4] = k2 * bvv;
        o[5] = nhalf;
        o[6] = muu;
        o[7] = mvv;
        o[8] = muv;
        found++;
    }
    return found;
}

/* RobotDetector.noise_level on channel 1 (green) of the BGR image: horizontal absolute
 * differences on rows 2, 2 + s, ... (s = max(height / 10, 1)), trimmed at 5 times their mean
 * plus 2, sigma = sqrt(mean of the kept squared differences / 2), at least 0.5. */
double hp_noise_level(const uint8_t *bgr, int64_t stride, int32_t w, int32_t h) {
    const int32_t step = h / 10 > 1 ? h / 10 : 1;
    double sum = 0;
    int64_t n = 0;
    for (int32_t v = 2; v < h; v += step) {
        const uint8_t *row = bgr + v * stride + 1;
        for (int32_t u = 1; u < w; ++u) {
            const int d = (int)row[3 * u] - (int)row[3 * (u - 1)];
            sum += d < 0 ? -d : d;
        }
        n += w - 1;
    }
    if (n == 0) return 0.5;
    const double cap = 5.0 * (sum / (double)n) + 2.0;
    double sq = 0;
    int64_t kept = 0;
    for (int32_t v = 2; v < h; v += step) {
        const uint8_t *row = bgr + v * stride + 1;
        for (int32_t u = 1; u < w; ++u) {
            int d = (int)row[3 * u] - (int)row[3 * (u - 1)];
            if (d < 0) d = -d;
            if ((double)d <= cap) {
                sq += (double)d * d;
                kept++;
            }
        }
    }
    const double var_d = kept ? sq / (double)kept : 0.0;
    const double s = sqrt(var_d / 2.0);
    return s > 0.5 ? s : 0.5;
}
