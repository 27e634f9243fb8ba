"""Directional lightmaps (the talk's §2; docs/design.md §3.3): SH -> dominant direction -> low-pass
filter -> least-squares ambient + directional pair.

Per texel, with L (9, 3) the SH radiance coefficients and n0 the surface normal:
- direction d: the luminance-weighted band-1 vector (L11, L1-1, L10) normalised (Sloan 2008,
  "Stupid spherical harmonics tricks", §"extracting a dominant direction"); where it vanishes
  (uniform light, or light from two opposite directions) d falls back to n0, never NaN.
- the filter blurs that band-1 *vector* (not the unit direction) within each chart, so a texel
  where one light dominates keeps its direction and a shadow edge blends smoothly.
- the fit: ambient radiance a >= 0 and directional intensity c >= 0 per channel so that a
  constant radiance a plus a delta light of intensity c along d reproduces the lighting:
    "sh":         min |L - a U - c Y(d)|^2 over the 9 coefficients, U = 2 sqrt(pi) e_00
                  (a constant a projects to L00 = 2 sqrt(pi) a; a delta light to c Y(d)).
    "irradiance": min over the hemisphere of normals around n0 of
                  (max(0, E_SH(n)) - pi a - c max(0, n.d))^2,
                  which is what normal-mapped shading reads back.
  Both are 2 x 2 normal equations; the non-negative optimum is the unconstrained one when it is
  feasible, else the better of the two one-variable optima on the boundary (convexity).
    "irradiance" (the default) is "irradiance-lsq" under one equality constraint: the pair
                  reproduces the bake's exact irradiance at the surface normal,
                  pi a + c max(0, n0.d) = E(n0) (Silvennoinen & Sloan 2018 "preserve irradiance";
                  Roughton et al. 2024 "exact irradiance along the normal"), so an unperturbed
                  normal reads what a flat lightmap reads and the least squares shape the rest.
"""

from __future__ import annotations

from functools import lru_cache

import numba
import numpy as np

from baker import sh
from baker.color import luminance

BAND1_EPS = 1e-6  # |band 1| below this x |L00| (luminance) means "no direction": fall back to n0
FITS = ("irradiance", "irradiance-lsq", "sh")  # the first is the default (docs/directional.md: measured)
HEMI_THETA, HEMI_PHI = 16, 32  # Gauss-Legendre points of the hemisphere quadrature (theta, phi)
CHUNK = 4096  # texels per quadrature block (memory ~ CHUNK x 512 x 9 floats)
SQRT_4PI = 2.0 * np.sqrt(np.pi)  # L00 of a constant radiance 1


def band1_vector(coeffs: np.ndarray) -> np.ndarray:
    """(n, 9, 3) SH -> (n, 3) luminance-weighted band-1 vector (x, y, z) = (L11, L1-1, L10).

    With this project's basis (Y11 = +0.4886 x, no Condon-Shortley sign), a light from +x gives a
    vector along +x (tests/test_directional.py pins the sign)."""
    lum = luminance(coeffs)  # (n, 9): Rec. 709 weights for the band-1 direction
    return np.stack([lum[:, 3], lum[:, 1], lum[:, 2]], axis=1)


def normalize_or(v: np.ndarray, fallback: np.ndarray, scale: np.ndarray | None = None) -> np.ndarray:
    """Unit v (n, 3); rows with |v| <= BAND1_EPS * scale (or not finite) become `fallback` (n, 3)."""
    v = np.asarray(v, np.float64)
    length = np.linalg.norm(v, axis=1)
    limit = BAND1_EPS * (np.abs(scale) if scale is not None else 0.0)
    ok = np.isfinite(length) & (length > limit) & (length > 0)
    out = np.array(fallback, np.float64, copy=True)
    out[ok] = v[ok] / length[ok, None]
    return out


def dominant_direction(coeffs: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(n, 9, 3) SH, (n, 3) unit normals -> (n, 3) unit dominant light direction."""
    l00 = luminance(coeffs[:, 0])
    return normalize_or(band1_vector(coeffs), normals, l00)


@lru_cache(maxsize=4)
def hemisphere_quadrature(n_theta: int = HEMI_THETA, n_phi: int = HEMI_PHI) -> tuple[np.ndarray, np.ndarray]:
    """Directions (Q, 3) on the z >= 0 hemisphere and weights (Q,) summing to 2 pi: Gauss-Legendre
    in cos(theta) x in phi (exact for polynomials; the kink of max(0, n.d) costs ~1e-3)."""
    t, wt = np.polynomial.legendre.leggauss(n_theta)
    ct, wt = (t + 1) / 2, wt / 2
    phi = (np.arange(n_phi) + 0.5) * 2 * np.pi / n_phi
    st = np.sqrt(1 - ct * ct)
    d = np.stack([st[:, None] * np.cos(phi)[None], st[:, None] * np.sin(phi)[None],
                  np.broadcast_to(ct[:, None], (n_theta, n_phi))], -1).reshape(-1, 3)
    w = (wt[:, None] * np.full(n_phi, 2 * np.pi / n_phi)[None]).reshape(-1)
    return d, w


def tangent_frames(normals: np.ndarray) -> np.ndarray:
    """(n, 3) unit normals -> (n, 3, 3) rotations R with R @ z = n (columns t, b, n; Duff et al. 2017,
    baker.sampling.frame). The bake's hemisphere quadrature takes its frames from here."""
    from baker.sampling import frame

    normals = np.asarray(normals, np.float64)
    t, bt = frame(normals)
    return np.stack([t, bt, normals], 2)


def _solve_nonneg(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """min x^T M x - 2 b^T x over x >= 0 for 2 x 2 SPD(-ish) M (k, 2, 2), b (k, 2) -> x (k, 2)."""
    m00, m01, m11 = m[:, 0, 0], m[:, 0, 1], m[:, 1, 1]
    det = m00 * m11 - m01 * m01
    ok = det > 1e-12 * np.maximum(m00 * m11, 1e-30)
    safe = np.where(ok, det, 1.0)
    x_free = np.stack([(m11 * b[:, 0] - m01 * b[:, 1]) / safe, (m00 * b[:, 1] - m01 * b[:, 0]) / safe], 1)
    xa = np.stack([np.maximum(b[:, 0], 0) / np.maximum(m00, 1e-30), np.zeros(len(b))], 1)
    xc = np.stack([np.zeros(len(b)), np.where(m11 > 1e-12 * np.maximum(m00, 1e-30),
                                              np.maximum(b[:, 1], 0) / np.maximum(m11, 1e-30), 0.0)], 1)

    def f(x):
        return np.einsum("ki,kij,kj->k", x, m, x) - 2 * np.einsum("ki,ki->k", b, x)

    best = np.where((f(xa) <= f(xc))[:, None], xa, xc)
    free_ok = ok & np.all(x_free >= 0, axis=1)
    return np.where(free_ok[:, None], x_free, best)


def fit_sh(coeffs: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Coefficient-space fit. coeffs (n, 9, 3), d (n, 3) unit -> ambient a (n, 3), directional c (n, 3).

    Normal equations [[U.U, U.Y], [U.Y, Y.Y]] = [[4 pi, 1], [1, 9 / (4 pi)]] (Y.Y by the addition
    theorem), right side [2 sqrt(pi) L00, Y(d).L]."""
    y = sh.basis(d)  # (n, 9)
    n = len(d)
    m = np.broadcast_to(np.array([[4 * np.pi, 1.0], [1.0, 9 / (4 * np.pi)]]), (n * 3, 2, 2))
    rhs = np.stack([SQRT_4PI * coeffs[:, 0, :], np.einsum("nk,nkc->nc", y, coeffs)], -1)  # (n, 3, 2)
    x = _solve_nonneg(np.ascontiguousarray(m), rhs.reshape(-1, 2)).reshape(n, 3, 2)
    return x[..., 0], x[..., 1]


@numba.njit(cache=True, fastmath=True, parallel=True)
def _hemisphere_moments(ahat_l, frames, d, q, w):
    """Per texel, over the hemisphere of normals n around its normal (quadrature q (Q, 3) in the
    local frame, weights w (Q,)): g1 = int max(0, n.d), g2 = int max(0, n.d)^2,
    e0 = int E+(n), e1 = int E+(n) max(0, n.d), e2 = int E+(n)^2 with E+ = max(0, E_SH) per
    channel. ahat_l (k, 9, 3) irradiance SH (A_hat L), frames (k, 3, 3) tangent_frames of the
    normals (columns t, b, n), d (k, 3) -> g (k, 2), e (k, 3, 3)."""
    k = ahat_l.shape[0]
    g = np.zeros((k, 2))
    e = np.zeros((k, 3, 3))
    for t in numba.prange(k):
        tx, ty, tz = frames[t, 0, 0], frames[t, 1, 0], frames[t, 2, 0]
        bx, by, bz = frames[t, 0, 1], frames[t, 1, 1], frames[t, 2, 1]
        nx, ny, nz = frames[t, 0, 2], frames[t, 1, 2], frames[t, 2, 2]
        for j in range(q.shape[0]):
            x = q[j, 0] * tx + q[j, 1] * bx + q[j, 2] * nx
            y = q[j, 0] * ty + q[j, 1] * by + q[j, 2] * ny
            z = q[j, 0] * tz + q[j, 1] * bz + q[j, 2] * nz
            cd = max(0.0, x * d[t, 0] + y * d[t, 1] + z * d[t, 2])
            wj = w[j]
            g[t, 0] += wj * cd
            g[t, 1] += wj * cd * cd
            y0, y1, y2, y3 = sh.K00, sh.K1 * y, sh.K1 * z, sh.K1 * x
            y4, y5, y6 = sh.K2 * x * y, sh.K2 * y * z, sh.K20 * (3 * z * z - 1)
            y7, y8 = sh.K2 * x * z, sh.K22 * (x * x - y * y)
            for c in range(3):
                lt = ahat_l[t]
                ev = (y0 * lt[0, c] + y1 * lt[1, c] + y2 * lt[2, c] + y3 * lt[3, c] + y4 * lt[4, c]
                      + y5 * lt[5, c] + y6 * lt[6, c] + y7 * lt[7, c] + y8 * lt[8, c])
                ev = max(ev, 0.0)
                e[t, 0, c] += wj * ev
                e[t, 1, c] += wj * ev * cd
                e[t, 2, c] += wj * ev * ev
    return g, e


def _moments(coeffs: np.ndarray, d: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    q, w = hemisphere_quadrature()
    ahat_l = np.ascontiguousarray(coeffs * sh.A_HAT[None, :, None], np.float64)
    return _hemisphere_moments(ahat_l, np.ascontiguousarray(tangent_frames(normals)),
                               np.ascontiguousarray(d, np.float64), q, w)


def fit_irradiance(coeffs: np.ndarray, d: np.ndarray, normals: np.ndarray,
                   moments: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Hemisphere-irradiance fit (see the module docstring). coeffs (n, 9, 3), d, normals (n, 3)
    -> a, c (n, 3). Normal equations [[2 pi^3, pi g1], [pi g1, g2]] (a, c) = (pi e0, e1).
    moments: _moments(coeffs, d, normals) when the caller has them."""
    g, e = _moments(coeffs, d, normals) if moments is None else moments
    k = len(d)
    m = np.stack([np.stack([np.full(k, 2 * np.pi ** 3), np.pi * g[:, 0]], -1),
                  np.stack([np.pi * g[:, 0], g[:, 1]], -1)], -2)  # (k, 2, 2)
    rhs = np.stack([np.pi * e[:, 0], e[:, 1]], -1)  # (k, 3, 2)
    x = _solve_nonneg(np.repeat(m, 3, axis=0), rhs.reshape(-1, 2)).reshape(k, 3, 2)
    return x[..., 0], x[..., 1]


def fit_irradiance_exact(coeffs: np.ndarray, d: np.ndarray, normals: np.ndarray,
                         e0: np.ndarray, moments: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The hemisphere fit with pi a + c k = e0 at the normal (k = max(0, n0.d)); e0 (n, 3).

    With a = (e0 - c k) / pi the objective is a convex quadratic in c alone; its minimiser
    c* = (alpha (beta M00 - M01) - beta b0 + b1) / (beta^2 M00 - 2 beta M01 + M11), alpha = e0/pi,
    beta = k/pi, clamped to [0, e0 / k] keeps both a and c non-negative."""
    g, e = _moments(coeffs, d, normals) if moments is None else moments
    k = np.maximum(np.sum(normals * d, axis=1), 0.0)[:, None]  # (n, 1)
    m00, m01, m11 = 2 * np.pi ** 3, np.pi * g[:, :1], g[:, 1:]
    b0, b1 = np.pi * e[:, 0], e[:, 1]
    e0 = np.maximum(np.asarray(e0, np.float64), 0.0)
    alpha, beta = e0 / np.pi, k / np.pi
    den = beta * beta * m00 - 2 * beta * m01 + m11
    ok = den > 1e-12 * m00
    c = np.where(ok, (alpha * (beta * m00 - m01) - beta * b0 + b1) / np.where(ok, den, 1.0), 0.0)
    c = np.maximum(c, 0.0)
    c = np.where(k > 1e-9, np.minimum(c, e0 / np.maximum(k, 1e-9)), c)
    a = np.maximum((e0 - c * k) / np.pi, 0.0)
    return a, c


def fit(coeffs: np.ndarray, d: np.ndarray, normals: np.ndarray, measure: str = "irradiance",
        e0: np.ndarray | None = None, moments: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The pair for one measure (FITS); "irradiance" needs e0 (n, 3), the irradiance at the normal
    (default: max(0, E_SH(n0))). moments: _moments(coeffs, d, normals) when the caller has them."""
    if measure == "sh":
        return fit_sh(coeffs, d)
    if measure == "irradiance-lsq":
        return fit_irradiance(coeffs, d, normals, moments)
    if measure == "irradiance":
        if e0 is None:
            e0 = np.maximum(sh.irradiance(coeffs, normals), 0.0)
        return fit_irradiance_exact(coeffs, d, normals, e0, moments)
    raise ValueError(f"fit measure must be one of {FITS}, got {measure!r}")


def hemisphere_error(coeffs: np.ndarray, normals: np.ndarray, a: np.ndarray, c: np.ndarray,
                     d: np.ndarray, moments: tuple | None = None) -> float:
    """Relative RMS error of the pair's irradiance pi a + c max(0, n.d) against max(0, E_SH(n))
    over the hemisphere of normals around each texel's normal, pooled over texels and channels,
    as a fraction of the mean irradiance. Expanded from the moments:
    int (pi a + c cos - E)^2 = 2 pi^3 a^2 + c^2 g2 + e2 + 2 pi a c g1 - 2 pi a e0 - 2 c e1.
    moments: _moments(coeffs, d, normals) when the caller has them."""
    g, e = _moments(coeffs, d, normals) if moments is None else moments
    g1, g2 = g[:, :1], g[:, 1:]
    err2 = (2 * np.pi ** 3 * a * a + c * c * g2 + e[:, 2] + 2 * np.pi * a * c * g1
            - 2 * np.pi * a * e[:, 0] - 2 * c * e[:, 1])
    area = 2 * np.pi * a.size
    mean = e[:, 0].sum() / area
    return float(np.sqrt(max(err2.sum(), 0.0) / area) / max(mean, 1e-30))


def directional_texels(coeffs: np.ndarray, normals: np.ndarray, index: np.ndarray, size: tuple[int, int],
                       valid_map: np.ndarray, labels: np.ndarray, normal_map: np.ndarray,
                       sigma: float, measure: str = "irradiance",
                       irradiance: np.ndarray | None = None) -> tuple[dict[str, np.ndarray], dict]:
    """The directional stage for n texels.

    coeffs (n, 9, 3) SH, normals (n, 3), index (n,) flat texel index into the (W, H) = size map;
    valid_map (H, W) bool texels whose values count, labels (H, W) chart ids, normal_map (H, W, 3)
    for the within-chart filter (baker/post.py chart_filter), sigma in texels (0 = no filter).
    -> per-texel (n, 3) arrays "direction", "ambient", "directional" (filtered direction) and the
    same three with "_unfiltered", plus stats (hemisphere RMS error of each fit, fallbacks).
    irradiance (n, 3): the exact irradiance at the normal that the "irradiance" fit preserves.
    """
    from baker.post import chart_filter, to_map

    coeffs = np.asarray(coeffs, np.float64)
    l00 = luminance(coeffs[:, 0])
    b = band1_vector(coeffs)
    raw = dominant_direction(coeffs, normals)
    if sigma > 0:
        b_map = chart_filter(to_map(b.astype(np.float32), index, size), valid_map, labels, normal_map, sigma)
        filtered = normalize_or(b_map.reshape(-1, 3)[index], normals, l00)
    else:
        filtered = raw
    out: dict[str, np.ndarray] = {}
    stats: dict = {"fit": measure, "direction_sigma": float(sigma),
                   "fallback_texels": int(np.sum(~(np.linalg.norm(b, axis=1) > BAND1_EPS * np.abs(l00))))}
    ok = valid_map.ravel()[index]  # rejected texels are refilled later: keep them out of the error
    for suffix, d in (("", filtered), ("_unfiltered", raw)):
        # the hemisphere moments once for the fit and its error (per texel: a subset's are its rows)
        g, e = _moments(coeffs, d, normals)
        a, c = fit(coeffs, d, normals, measure, irradiance, moments=(g, e))
        out["direction" + suffix], out["ambient" + suffix], out["directional" + suffix] = d, a, c
        stats["hemisphere_rms" + suffix] = round(hemisphere_error(coeffs[ok], normals[ok], a[ok], c[ok], d[ok],
                                                                  moments=(g[ok], e[ok])), 5)
    return out, stats
