"""The surface model: Lambert diffuse + GGX specular (numpy twin of shaders/include/brdf.glsl).

It lives in the baker so the bake can bounce specular energy too; the viewer imports it.

    f(n, l, v) = (1 - metallic) albedo / pi + D(h) G(l) G(v) F(v.h) / (4 (n.l)(n.v))

- D: GGX / Trowbridge-Reitz with alpha = roughness^2 (glTF 2.0 Appendix B; Walter et al. 2007).
- G: separable Smith G1 for GGX (Walter et al. 2007, eq. 34), the form Mitsuba's `roughconductor`
  uses, so the ground truth and the viewer share one lobe (viewer/reference.py maps it).
- F: Schlick with F0 = mix(0.04, albedo, metallic) (glTF's dielectric IOR 1.5).
- Diffuse is plain Lambert (no 1 - F weighting): the lightmap delivers irradiance, and the
  reference renders exactly this sum (see reference.py's "Materials").

roughness is clamped to MIN_ROUGHNESS so that a delta light never makes an infinite highlight.
Shapes: vectors (..., 3) unit, scalars broadcast; results (...,) or (..., 3).
"""

from __future__ import annotations

import numpy as np

MIN_ROUGHNESS = 0.045  # perceptual roughness floor (Filament's, for half-float safety)
DIELECTRIC_F0 = 0.04  # glTF's IOR 1.5
SPEC_LUT_SIZE = 32  # (n.v, roughness) table of the specular directional albedo
LUT_QUADRATURE = 64  # per axis (theta, phi) Gauss-Legendre points used to build the table


def alpha(roughness) -> np.ndarray:
    r = np.maximum(np.asarray(roughness, np.float64), MIN_ROUGHNESS)
    return r * r


def ggx_d(nh, a) -> np.ndarray:
    a2 = a * a
    t = nh * nh * (a2 - 1.0) + 1.0
    return a2 / (np.pi * t * t)


def smith_g1(nx, a) -> np.ndarray:
    nx = np.maximum(nx, 1e-8)
    a2 = a * a
    return 2.0 * nx / (nx + np.sqrt(a2 + (1.0 - a2) * nx * nx))


def fresnel_schlick(vh, f0) -> np.ndarray:
    return f0 + (1.0 - f0) * (1.0 - np.clip(vh, 0.0, 1.0)) ** 5


def specular(n, wi, v, roughness, f0) -> np.ndarray:
    """Specular BRDF value (without the cosine), 0 where l or v is below the surface.

    n, wi (light), v (view) (..., 3) unit; roughness (...,); f0 (...,) or (..., 3) -> (...,) or (..., 3)."""
    n, wi, v = (np.asarray(x, np.float64) for x in (n, wi, v))
    h = wi + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    nl, nv = np.sum(n * wi, -1), np.sum(n * v, -1)
    nh, vh = np.clip(np.sum(n * h, -1), 0.0, 1.0), np.sum(v * h, -1)
    a = alpha(roughness)
    value = ggx_d(nh, a) * smith_g1(nl, a) * smith_g1(nv, a) / (4.0 * np.maximum(nl, 1e-8) * np.maximum(nv, 1e-8))
    ok = (nl > 0) & (nv > 0)
    f0 = np.asarray(f0, np.float64)
    if f0.ndim and f0.shape[-1] == 3:
        return np.where(ok[..., None], value[..., None] * fresnel_schlick(vh[..., None], f0), 0.0)
    return np.where(ok, value * fresnel_schlick(vh, f0), 0.0)


def _gauss(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return lo + (x + 1) * (hi - lo) / 2, w * (hi - lo) / 2


def specular_albedo_scale_bias(nv, roughness, n: int = LUT_QUADRATURE) -> tuple[np.ndarray, np.ndarray]:
    """Directional albedo of the specular lobe split as f0 * A + B (Karis 2013, split sum):
    A = int D G (1 - Fc) / (4 nl nv) nl dl, B = int D G Fc / (4 nl nv) nl dl, Fc = (1 - v.h)^5.

    Integrated over l by quadrature in the half-vector parametrisation (dl = 4 (v.h) dh), which
    follows the lobe at every roughness. nv, roughness (k,) -> A, B (k,)."""
    nv = np.clip(np.atleast_1d(np.asarray(nv, np.float64)), 1e-4, 1.0)
    a = alpha(np.broadcast_to(roughness, nv.shape))
    # h = (sin t cos p, sin t sin p, cos t) around n = z; v in the xz plane.
    u, wu = _gauss(n, 0.0, 1.0)  # u = t / (pi / 2) ... mapped below so the lobe peak is resolved
    p, wp = _gauss(2 * n, 0.0, 2 * np.pi)
    out_a = np.zeros(nv.shape)
    out_b = np.zeros(nv.shape)
    for i in range(len(nv)):
        # Sample cos t through the GGX CDF: cos^2 t = (1 - x) / (1 + (a^2 - 1) x), x in (0, 1);
        # the Jacobian makes the integrand D cos t smooth (Walter et al. 2007 eq. 35-36).
        a2 = a[i] ** 2
        x = u
        ct = np.sqrt((1 - x) / (1 + (a2 - 1) * x))
        st = np.sqrt(np.maximum(1 - ct * ct, 0))
        # pdf of x uniform: D(h) cos t dh = dx dphi / (2 pi)  ->  dh = dx dphi / (2 pi D cos t)
        h = np.stack([st[:, None] * np.cos(p)[None], st[:, None] * np.sin(p)[None], np.broadcast_to(ct[:, None], (n, 2 * n))], -1)
        v = np.array([np.sqrt(1 - nv[i] ** 2), 0.0, nv[i]])
        vh = h @ v
        wi = 2 * vh[..., None] * h - v
        nl = wi[..., 2]
        ok = (nl > 0) & (vh > 0)
        # integrand f nl dl with dl = 4 vh dh and D dh = dx dphi / (2 pi cos t):
        g = smith_g1(nl, a[i]) * smith_g1(nv[i], a[i])
        val = np.where(ok, g * vh / (nv[i] * ct[:, None]) / (2 * np.pi), 0.0)
        wts = wu[:, None] * wp[None, :]
        fc = (1 - np.clip(vh, 0, 1)) ** 5
        out_a[i] = np.sum(wts * val * (1 - fc))
        out_b[i] = np.sum(wts * val * fc)
    return out_a, out_b


def specular_lut(size: int = SPEC_LUT_SIZE) -> np.ndarray:
    """(size, size, 2) float32 table of (A, B); row = roughness, column = n.v, texel centres at
    (i + 0.5) / size (sampled with GL_LINEAR + CLAMP_TO_EDGE by the shader)."""
    c = (np.arange(size) + 0.5) / size
    out = np.zeros((size, size, 2), np.float32)
    for j, r in enumerate(c):
        a, b = specular_albedo_scale_bias(c, np.full(size, r))
        out[j, :, 0], out[j, :, 1] = a, b
    return out


def lut_lookup(lut: np.ndarray, nv, roughness) -> np.ndarray:
    """Bilinear, clamp-to-edge lookup of `lut` (size, size, C) at (n.v, roughness) (...,) -> (..., C):
    the numpy twin of texture(u_spec_lut, vec2(nv, roughness))."""
    size = lut.shape[0]
    x = np.clip(np.asarray(nv, np.float64) * size - 0.5, 0, size - 1)
    y = np.clip(np.asarray(roughness, np.float64) * size - 0.5, 0, size - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, size - 1), np.minimum(y0 + 1, size - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    top = lut[y0, x0] * (1 - fx) + lut[y0, x1] * fx
    bot = lut[y1, x0] * (1 - fx) + lut[y1, x1] * fx
    return top * (1 - fy) + bot * fy


def specular_albedo(nv, roughness, f0, lut: np.ndarray | None = None) -> np.ndarray:
    """int f_spec (n.l) dl for light from the whole hemisphere; f0 (...,) or (..., 3)."""
    ab = lut_lookup(specular_lut() if lut is None else lut, nv, roughness)
    f0 = np.asarray(f0, np.float64)
    if f0.ndim and f0.shape[-1] == 3:
        return f0 * ab[..., :1] + ab[..., 1:2]
    return f0 * ab[..., 0] + ab[..., 1]
