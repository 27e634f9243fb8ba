"""The surface model: Lambert diffuse + GGX specular (numpy twin of shaders/include/brdf.glsl).

It lives in the baker so the bake can bounce specular energy too; the viewer imports it.

    f(n, l, v) = (1 - metallic) albedo / pi + D(h) G(l) G(v) F(v.h) / (4 (n.l)(n.v))

- D: GGX / Trowbridge-Reitz with alpha = roughness^2 (glTF 2.0 Appendix B; Walter et al. 2007).
- G: separable Smith G1 for GGX (Walter et al. 2007, eq. 34), the form Mitsuba's `roughconductor`
  uses, so the ground truth and the viewer share one lobe (viewer/reference.py maps it).
- F = mix(specular_factor F_dielectric(v.h), Schlick(v.h, F0 = albedo), metallic): dielectrics get
  the exact unpolarised Fresnel of IOR 1.5 (F0 = 0.04, glTF's), which is what the reference's
  roughconductor (eta 1.5, k 0) evaluates, so for metallic = 0 the two are one lobe; metals keep
  Schlick toward the base colour (their reference mapping is approximate anyway, see reference.py).
- specular_factor in [0, 1] is KHR_materials_specular's specularFactor (Material.specular): it
  scales the dielectric reflection, F0 and F90 alike, so 0 leaves pure Lambert; as the extension
  says, the metal part is not affected. Every function below that takes the material takes it,
  default 1 (no extension).
- Diffuse is plain Lambert (no 1 - F weighting): the lightmap delivers irradiance, and the
  reference renders exactly this sum (see reference.py's "Materials").

roughness is clamped to MIN_ROUGHNESS so that a delta light never makes an infinite highlight.
Shapes: vectors (..., 3) unit, scalars broadcast; results (...,) or (..., 3). An `albedo` of None
means a dielectric-only lobe (metallic must then be 0) and gives scalar results.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

MIN_ROUGHNESS = 0.045  # perceptual roughness floor (Filament's, for half-float safety)
DIELECTRIC_IOR = 1.5  # glTF's default index of refraction (air -> dielectric)
DIELECTRIC_F0 = ((DIELECTRIC_IOR - 1) / (DIELECTRIC_IOR + 1)) ** 2  # 0.04, F_dielectric at normal incidence
SPEC_LUT_SIZE = 32  # (n.v, roughness) table of the specular directional albedo
LUT_QUADRATURE = 64  # per axis (theta, phi) Gauss-Legendre points used to build the table
LUT_CHANNELS = 3  # (A, B, D): Schlick scale and bias, exact-dielectric albedo
HEMI_QUADRATURE = 32  # Gauss-Legendre points over mu = n.v for hemispherical_albedo ...
HEMI_LUT_QUADRATURE = 48  # ... per-axis points of each directional albedo it integrates ...
HEMI_TABLE_SIZE = 129  # ... and roughness nodes of its table, linearly interpolated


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


def fresnel_dielectric(cos_i, eta: float = DIELECTRIC_IOR) -> np.ndarray:
    """Unpolarised Fresnel reflectance from air into a dielectric of index eta > 1 (no total
    internal reflection on this side), cos_i the cosine to the (micro)normal, clamped to [0, 1]:

        g = sqrt(eta^2 - 1 + c^2),  F = 1/2 ((g - c) / (g + c))^2 (1 + ((c (g + c) - 1) / (c (g - c) + 1))^2)

    (Walter et al. 2007, eq. 22; Cook & Torrance 1982). F(1) = ((eta - 1) / (eta + 1))^2, F(0) = 1."""
    c = np.clip(np.asarray(cos_i, np.float64), 0.0, 1.0)
    g = np.sqrt(eta * eta - 1.0 + c * c)
    s = (g - c) / (g + c)
    p = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
    return 0.5 * s * s * (1.0 + p * p)


def _material(metallic, albedo) -> tuple[np.ndarray, np.ndarray | None]:
    m = np.asarray(metallic, np.float64)
    if albedo is None:
        if np.any(m != 0.0):
            raise ValueError("metallic > 0 needs the albedo (the metal's F0)")
        return m, None
    albedo = np.asarray(albedo, np.float64)
    if albedo.ndim and albedo.shape[-1] == 3:
        m = m[..., None]
    return m, albedo


def _factor(specular_factor, albedo) -> np.ndarray:
    k = np.asarray(specular_factor, np.float64)
    return k[..., None] if albedo is not None and albedo.ndim and albedo.shape[-1] == 3 and k.ndim else k


def fresnel(vh, metallic=0.0, albedo=None, specular_factor=1.0) -> np.ndarray:
    """F = mix(specular_factor F_dielectric(v.h), Schlick(v.h, albedo), metallic); vh (...,),
    specular_factor scalar or (...,), albedo None, (...,) or (..., 3) -> (...,) or (..., 3)."""
    m, albedo = _material(metallic, albedo)
    k = _factor(specular_factor, albedo)
    vh = np.asarray(vh, np.float64)
    if albedo is None:
        return k * fresnel_dielectric(vh)
    if albedo.ndim and albedo.shape[-1] == 3:
        vh = vh[..., None]
    return (1.0 - m) * k * fresnel_dielectric(vh) + m * fresnel_schlick(vh, albedo)


def specular(n, wi, v, roughness, metallic=0.0, albedo=None, specular_factor=1.0) -> np.ndarray:
    """Specular BRDF value (without the cosine), 0 where l or v is below the surface.

    n, wi (light), v (view) (..., 3) unit; roughness, metallic, specular_factor (...,); albedo
    None, (...,) or (..., 3) -> (...,) or (..., 3)."""
    n, wi, v = (np.asarray(x, np.float64) for x in (n, wi, v))
    h = wi + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    nl, nv = np.sum(n * wi, -1), np.sum(n * v, -1)
    nh, vh = np.clip(np.sum(n * h, -1), 0.0, 1.0), np.sum(v * h, -1)
    a = alpha(roughness)
    value = ggx_d(nh, a) * smith_g1(nl, a) * smith_g1(nv, a) / (4.0 * np.maximum(nl, 1e-8) * np.maximum(nv, 1e-8))
    value = np.where((nl > 0) & (nv > 0), value, 0.0)
    f = fresnel(vh, metallic, albedo, specular_factor)
    return (value[..., None] if f.ndim > value.ndim else value) * f


def _gauss(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return lo + (x + 1) * (hi - lo) / 2, w * (hi - lo) / 2


def specular_albedo_terms(nv, roughness, n: int = LUT_QUADRATURE, chunk: int = 32) -> np.ndarray:
    """Directional albedo of the specular lobe, int f_spec (n.l) dl, in three parts (k, 3):

        A = int D G (1 - Fc) / (4 nl nv) nl dl,  B = int D G Fc / (4 nl nv) nl dl,  Fc = (1 - v.h)^5
        D = int D G F_dielectric(v.h) / (4 nl nv) nl dl

    so that a Schlick lobe of F0 has albedo F0 A + B (Karis 2013, split sum) and the exact
    dielectric lobe has D. Integrated over l by quadrature in the half-vector parametrisation
    (dl = 4 (v.h) dh) through the GGX CDF, which follows the lobe at every roughness.
    nv, roughness (k,) -> (k, 3)."""
    nv = np.clip(np.atleast_1d(np.asarray(nv, np.float64)), 1e-4, 1.0)
    a = alpha(np.broadcast_to(roughness, nv.shape))
    x, wx = _gauss(n, 0.0, 1.0)
    p, wp = _gauss(2 * n, 0.0, 2 * np.pi)
    wts = wx[:, None] * wp[None, :]
    cp = np.cos(p)
    out = np.zeros((len(nv), 3))
    for s in range(0, len(nv), chunk):
        c, ai = nv[s : s + chunk, None, None], a[s : s + chunk, None, None]
        # Sample cos t through the GGX CDF: cos^2 t = (1 - x) / (1 + (a^2 - 1) x), x in (0, 1);
        # then D(h) cos t dh = dx dphi / (2 pi), and the integrand is smooth (Walter et al. 2007
        # eq. 35-36). h = (sin t cos p, sin t sin p, cos t) around n = z; v = (sqrt(1 - c^2), 0, c).
        a2 = ai * ai
        ct = np.sqrt((1 - x[None, :, None]) / (1 + (a2 - 1) * x[None, :, None]))
        st = np.sqrt(np.maximum(1 - ct * ct, 0))
        vh = st * cp[None, None, :] * np.sqrt(1 - c * c) + ct * c
        nl = 2 * vh * ct - c  # (2 (v.h) h - v).z
        ok = (nl > 0) & (vh > 0)
        # f nl dl with dl = 4 vh dh and D dh = dx dphi / (2 pi cos t):
        g = smith_g1(nl, ai) * smith_g1(c, ai)
        val = np.where(ok, g * vh / (c * ct) / (2 * np.pi), 0.0) * wts
        fc = (1 - np.clip(vh, 0, 1)) ** 5
        out[s : s + chunk, 0] = np.sum(val * (1 - fc), axis=(1, 2))
        out[s : s + chunk, 1] = np.sum(val * fc, axis=(1, 2))
        out[s : s + chunk, 2] = np.sum(val * fresnel_dielectric(vh), axis=(1, 2))
    return out


def specular_lut(size: int = SPEC_LUT_SIZE) -> np.ndarray:
    """(size, size, 3) float32 table of (A, B, D) (specular_albedo_terms); row = roughness,
    column = n.v, texel centres at (i + 0.5) / size (sampled with GL_LINEAR + CLAMP_TO_EDGE)."""
    c = (np.arange(size) + 0.5) / size
    nv, r = np.meshgrid(c, c)  # [row j = roughness, column i = n.v]
    return specular_albedo_terms(nv.ravel(), r.ravel()).reshape(size, size, LUT_CHANNELS).astype(np.float32)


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


def combine_terms(terms: np.ndarray, metallic=0.0, albedo=None, specular_factor=1.0) -> np.ndarray:
    """Specular albedo from (..., 3) (A, B, D): S = (1 - metallic) specular_factor D + metallic
    (albedo A + B); albedo None (dielectric) -> (...,), (...,) -> (...,), (..., 3) -> (..., 3)."""
    m, albedo = _material(metallic, albedo)
    k = _factor(specular_factor, albedo)
    t = np.asarray(terms, np.float64)
    if albedo is None:
        return k * t[..., 2]
    if albedo.ndim and albedo.shape[-1] == 3:
        t = t[..., None, :]  # (..., 1, 3): each colour channel against (A, B, D)
    return (1.0 - m) * k * t[..., 2] + m * (albedo * t[..., 0] + t[..., 1])


def specular_albedo(nv, roughness, metallic=0.0, albedo=None, lut: np.ndarray | None = None,
                    specular_factor=1.0) -> np.ndarray:
    """S(v) = int f_spec (n.l) dl for light from the whole hemisphere, from the (A, B, D) LUT
    (default specular_lut()); nv, roughness, specular_factor (...,); shapes as combine_terms."""
    terms = lut_lookup(specular_lut() if lut is None else lut, nv, roughness)
    return combine_terms(terms, metallic, albedo, specular_factor)


@lru_cache(maxsize=1)
def _hemispherical_table() -> tuple[np.ndarray, np.ndarray]:
    """Roughness nodes (HEMI_TABLE_SIZE,) and 2 int_0^1 (A, B, D)(mu) mu dmu at each (.., 3), by
    Gauss-Legendre over mu (HEMI_QUADRATURE) of specular_albedo_terms (HEMI_LUT_QUADRATURE per axis)."""
    r = np.linspace(0.0, 1.0, HEMI_TABLE_SIZE)
    mu, w = _gauss(HEMI_QUADRATURE, 0.0, 1.0)
    terms = specular_albedo_terms(np.tile(mu, len(r)), np.repeat(r, len(mu)), n=HEMI_LUT_QUADRATURE)
    table = 2.0 * np.einsum("m,kmc->kc", w * mu, terms.reshape(len(r), len(mu), LUT_CHANNELS))
    r.setflags(write=False)
    table.setflags(write=False)
    return r, table


def hemispherical_albedo(roughness, metallic=0.0, albedo=None, specular_factor=1.0) -> np.ndarray:
    """Specular albedo under cosine-weighted incidence, 2 int_0^1 S(mu) mu dmu: the fraction of
    uniform irradiance the lobe reflects (by reciprocity, also the fraction of a Lambertian-
    distributed incoming flux it sends back out). S is linear in (A, B, D), so their hemispherical
    means are tabulated once per process over roughness (Gauss-Legendre over mu of the quadrature
    of specular_albedo_terms, not the viewer's LUT; about 0.8 s) and interpolated linearly: within
    2e-4 relative of the direct integral, at any number of distinct roughnesses.
    roughness (k,); metallic, specular_factor scalar or (k,); albedo None, (k,) or (k, 3) / (3,) ->
    (k,) or (k, 3)."""
    r = np.clip(np.atleast_1d(np.asarray(roughness, np.float64)), 0.0, 1.0)
    nodes, table = _hemispherical_table()
    hemi = np.stack([np.interp(r, nodes, table[:, c]) for c in range(LUT_CHANNELS)], -1)
    return combine_terms(hemi, metallic, albedo, specular_factor)
