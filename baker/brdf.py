"""The surface model: glTF 2.0 Appendix B with KHR_materials_specular (the numpy oracle).

The viewer's GLSL (shaders/include/brdf.glsl, shading.glsl) and the Mitsuba reference's BSDF
plugin (viewer/reference.py) transcribe the same formulas; tests/test_brdf*.py, test_shading.py and
test_reference.py hold them to this module. It lives in the baker so the bake bounces the same
energy the viewer draws.

glTF 2.0, Appendix B ("BRDF Implementation"), transcribed (V = unit vector to the eye, L = to the
light, N = the normal, H = normalize(L + V)):

    specular_brdf(alpha) = Vis D                                          (B.3.2 "Specular BRDF")
      D   = alpha^2 chi+(N.H) / (pi ((N.H)^2 (alpha^2 - 1) + 1)^2)        Trowbridge-Reitz / GGX
      Vis = chi+(H.L) chi+(H.V) / (2 (|N.V| sqrt(alpha^2 + (1 - alpha^2) (N.L)^2)
                                       + |N.L| sqrt(alpha^2 + (1 - alpha^2) (N.V)^2)))
            (the height-correlated Smith masking-shadowing G divided by 4 |N.L| |N.V|)
    diffuse_brdf(color)  = color / pi                                    (B.3.3)
    conductor_fresnel(f0, bsdf) = bsdf (f0 + (1 - f0) (1 - |V.H|)^5)      (B.3.4 "Fresnel")
    fresnel_mix(ior, base, layer) = mix(base, layer, f0 + (1 - f0) (1 - |V.H|)^5),
                                    f0 = ((1 - ior) / (1 + ior))^2 = 0.04 for ior 1.5
    metal_brdf      = conductor_fresnel(f0 = baseColor, specular_brdf(alpha = roughness^2))
    dielectric_brdf = fresnel_mix(ior = 1.5, base = diffuse_brdf(baseColor), layer = specular_brdf)
    material        = mix(dielectric_brdf, metal_brdf, metallic)

KHR_materials_specular ("Implementation") replaces the dielectric Fresnel, with specular = k
(specularFactor, Material.specular) and specularColor = c (specularColorFactor, RGB):

    dielectric_f0      = min(0.04 c, 1) k,   dielectric_f90 = k
    dielectric_fresnel = mix(dielectric_f0, dielectric_f90, (1 - |V.H|)^5)          (RGB)
    dielectric_brdf    = dielectric_fresnel specular_brdf + (1 - max3(dielectric_fresnel)) diffuse_brdf

(k = 1, c = 1 is Appendix B itself; the metal part ignores both.) Put together, for metallic m:

    f = (1 - m) (1 - max3(F_d)) baseColor / pi + ((1 - m) F_d + m F_m) Vis D
    F_d = f0_d + (k - f0_d) w,  F_m = baseColor + (1 - baseColor) w,  w = (1 - |V.H|)^5

One-sided: f = 0 unless N.L > 0 and N.V > 0 (the lightmap and Mitsuba's BSDFs reflect above the
surface only; there the chi+ factors of D and Vis are 1, as H lies between L and V).
roughness is clamped to MIN_ROUGHNESS (alpha = 0 is a delta, Appendix B's note; a delta light
would give an infinite highlight).

Tables (the split sum, Karis 2013, for Appendix B's lobe):
    A(v) = int Vis D (1 - w) (N.L) dL,  B(v) = int Vis D w (N.L) dL          (specular albedo
    = f0 A + f90 B for a Schlick lobe of (f0, f90))
    C(v) = 1/pi int w(V.H) (N.L) dL                                          (roughness-free)
so that under uniform light the specular layer reflects (1 - m) (f0_d A + k B) + m (baseColor A + B)
and the diffuse base keeps 1/pi int (1 - max3 F_d) (N.L) dL = 1 - max3(f0_d) (1 - C) - k C (max3
of F_d = max3(f0_d) (1 - w) + k w because 1 - w and w are >= 0).

Shapes: vectors (..., 3) unit, scalars broadcast; results (...,) or (..., 3). An `albedo` of None
means a dielectric-only lobe (metallic must then be 0) and gives scalar results.
"""

from __future__ import annotations

import hashlib
from functools import cache, lru_cache
from pathlib import Path

import numpy as np

from baker import atomic

MIN_ROUGHNESS = 0.045  # perceptual roughness floor (Filament's, for half-float safety)
DIELECTRIC_IOR = 1.5  # Appendix B's fixed index of refraction (air -> dielectric)
DIELECTRIC_F0 = ((1 - DIELECTRIC_IOR) / (1 + DIELECTRIC_IOR)) ** 2  # 0.04, fresnel_mix's f0
SPEC_LUT_SIZE = 32  # (n.v, roughness) table of the split-sum terms
LUT_QUADRATURE = 64  # per axis (theta, phi) Gauss-Legendre points used to build the table
LUT_CHANNELS = 3  # (A, B, C): Schlick scale and bias of the specular albedo, diffuse Fresnel mean
HEMI_QUADRATURE = 32  # Gauss-Legendre points over mu = n.v for the hemispherical means ...
HEMI_LUT_QUADRATURE = 48  # ... per-axis points of each directional albedo they integrate ...
HEMI_TABLE_SIZE = 129  # ... and roughness nodes of their table, linearly interpolated


def alpha(roughness) -> np.ndarray:
    """Appendix B's alpha = roughness^2, with roughness clamped to MIN_ROUGHNESS."""
    r = np.maximum(np.asarray(roughness, np.float64), MIN_ROUGHNESS)
    return r * r


def ggx_d(nh, a) -> np.ndarray:
    """D = alpha^2 chi+(N.H) / (pi ((N.H)^2 (alpha^2 - 1) + 1)^2)."""
    nh = np.asarray(nh, np.float64)
    a2 = a * a
    t = nh * nh * (a2 - 1.0) + 1.0
    return np.where(nh > 0, a2 / (np.pi * t * t), 0.0)


def smith_vis(nl, nv, a) -> np.ndarray:
    """Vis = 1 / (2 (|N.V| sqrt(a^2 + (1 - a^2) (N.L)^2) + |N.L| sqrt(a^2 + (1 - a^2) (N.V)^2))): the
    height-correlated Smith G over 4 |N.L| |N.V| (the chi+(H.L) chi+(H.V) factors are the caller's)."""
    nl, nv = np.abs(np.asarray(nl, np.float64)), np.abs(np.asarray(nv, np.float64))
    a2 = a * a
    den = nv * np.sqrt(a2 + (1.0 - a2) * nl * nl) + nl * np.sqrt(a2 + (1.0 - a2) * nv * nv)
    return 0.5 / np.maximum(den, 1e-16)


def fresnel_w(vh) -> np.ndarray:
    """fresnel_w = (1 - |V.H|)^5, |V.H| clamped to 1."""
    return (1.0 - np.minimum(np.abs(np.asarray(vh, np.float64)), 1.0)) ** 5


def fresnel_schlick(vh, f0, f90=1.0) -> np.ndarray:
    """f0 + (f90 - f0) (1 - |V.H|)^5."""
    return f0 + (f90 - f0) * fresnel_w(vh)


def dielectric_f0(specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """KHR_materials_specular: dielectric_f0 = min(0.04 specularColor, 1) specular (0.04 without it)."""
    return np.minimum(DIELECTRIC_F0 * np.asarray(specular_color, np.float64), 1.0) * np.asarray(specular_factor,
                                                                                                np.float64)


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


def _rgb(albedo) -> bool:
    return albedo is not None and albedo.ndim > 0 and albedo.shape[-1] == 3


def _per_sample(x, albedo) -> np.ndarray:
    """A per-sample scalar (...,) next to an (..., 3) albedo becomes (..., 1)."""
    x = np.asarray(x, np.float64)
    return x[..., None] if _rgb(albedo) and x.ndim else x


def _dielectric(specular_factor, specular_color, albedo) -> tuple[np.ndarray, np.ndarray]:
    """(f0_d, f90_d) shaped against the albedo: specular_color scalar, (3,) or (..., 3)."""
    k = _per_sample(specular_factor, albedo)
    c = np.asarray(specular_color, np.float64)
    if not (c.ndim and c.shape[-1] == 3):
        c = _per_sample(c, albedo)
    elif not _rgb(albedo):
        raise ValueError("an RGB specular_color needs an RGB albedo")
    return dielectric_f0(k, c), k


def _max3(x) -> np.ndarray:
    x = np.asarray(x, np.float64)
    return x.max(-1, keepdims=True) if x.ndim and x.shape[-1] == 3 else x


def fresnel(vh, metallic=0.0, albedo=None, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The specular layer's Fresnel (1 - m) F_d + m F_m at V.H (...,); albedo None, (...,) or
    (..., 3) -> (...,) or (..., 3)."""
    m, albedo = _material(metallic, albedo)
    f0, f90 = _dielectric(specular_factor, specular_color, albedo)
    vh = np.asarray(vh, np.float64)
    if _rgb(albedo):
        vh = vh[..., None]
    f_d = fresnel_schlick(vh, f0, f90)
    if albedo is None:
        return f_d
    return (1.0 - m) * f_d + m * fresnel_schlick(vh, albedo)


def max_dielectric_f0(specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """max3(dielectric_f0): specular_color scalar or (..., 3) (a trailing 3 is RGB) -> (...,)."""
    c = np.asarray(specular_color, np.float64)
    f0 = np.minimum(DIELECTRIC_F0 * c, 1.0)
    if c.ndim and c.shape[-1] == 3:
        f0 = f0.max(-1)
    return f0 * np.asarray(specular_factor, np.float64)


def diffuse_weight(vh, metallic=0.0, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The diffuse base's weight (1 - m) (1 - max3(F_d(V.H))): vh (...,) -> (...,). max3(F_d) =
    max3(f0_d) (1 - w) + k w, as both weights are >= 0."""
    m, k = np.asarray(metallic, np.float64), np.asarray(specular_factor, np.float64)
    return (1.0 - m) * (1.0 - fresnel_schlick(vh, max_dielectric_f0(k, specular_color), k))


def _geometry(n, wi, v) -> tuple[np.ndarray, ...]:
    n, wi, v = (np.asarray(x, np.float64) for x in (n, wi, v))
    h = wi + v
    h = h / np.maximum(np.linalg.norm(h, axis=-1, keepdims=True), 1e-12)
    return np.sum(n * wi, -1), np.sum(n * v, -1), np.sum(n * h, -1), np.sum(v * h, -1)


def specular_brdf(n, wi, v, roughness) -> np.ndarray:
    """Appendix B's specular_brdf = Vis D (no Fresnel), 0 unless n.l > 0 and n.v > 0: (...,)."""
    nl, nv, nh, _ = _geometry(n, wi, v)
    a = alpha(roughness)
    return np.where((nl > 0) & (nv > 0), smith_vis(nl, nv, a) * ggx_d(nh, a), 0.0)


def specular(n, wi, v, roughness, metallic=0.0, albedo=None, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The specular layer ((1 - m) F_d + m F_m) Vis D (without the cosine), 0 where l or v is below
    the surface. n, wi (light), v (view) (..., 3) unit; roughness, metallic, specular_factor (...,);
    albedo None, (...,) or (..., 3) -> (...,) or (..., 3)."""
    value = specular_brdf(n, wi, v, roughness)
    f = fresnel(_geometry(n, wi, v)[3], metallic, albedo, specular_factor, specular_color)
    return (value[..., None] if f.ndim > value.ndim else value) * f


def diffuse(n, wi, v, albedo, metallic=0.0, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The diffuse base (1 - m) (1 - max3 F_d) albedo / pi, 0 where l or v is below: (..., 3)."""
    nl, nv, _, vh = _geometry(n, wi, v)
    wgt = np.where((nl > 0) & (nv > 0), diffuse_weight(vh, metallic, specular_factor, specular_color), 0.0)
    return wgt[..., None] * np.asarray(albedo, np.float64) / np.pi


def evaluate(n, wi, v, albedo, roughness, metallic=0.0, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The whole material f(l, v) (without the cosine): diffuse + specular, (..., 3)."""
    albedo = np.broadcast_to(np.asarray(albedo, np.float64), np.broadcast_shapes(np.shape(albedo), np.shape(n)))
    return (diffuse(n, wi, v, albedo, metallic, specular_factor, specular_color)
            + specular(n, wi, v, roughness, metallic, albedo, specular_factor, specular_color))


# ---------------------------------------------------------------- tables
def _gauss(n: int, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return lo + (x + 1) * (hi - lo) / 2, w * (hi - lo) / 2


def diffuse_fresnel_mean(nv, n: int = LUT_QUADRATURE) -> np.ndarray:
    """C(v) = 1/pi int_hemisphere (1 - V.H)^5 (N.L) dL, H = normalize(L + V): the cosine-weighted
    mean over light directions of Schlick's Fresnel weight, for a view at n.v (k,) -> (k,).
    Gauss-Legendre in theta_l, the midpoint rule in phi_l (periodic and smooth)."""
    nv = np.clip(np.atleast_1d(np.asarray(nv, np.float64)), 0.0, 1.0)
    t, wt = _gauss(n, 0.0, np.pi / 2)
    p = (np.arange(2 * n) + 0.5) * np.pi / (2 * n)  # [0, pi]: the integrand is even in phi
    st, ct = np.sin(t)[:, None], np.cos(t)[:, None]
    out = np.empty(len(nv))
    for i, c in enumerate(nv):
        vl = np.sqrt(1 - c * c) * st * np.cos(p)[None, :] + c * ct  # v = (sqrt(1 - c^2), 0, c)
        vh = np.sqrt(np.maximum((1 + vl) / 2, 0.0))  # |l + v| / 2 = V.H
        val = (1 - vh) ** 5 * ct * st  # dL = sin t dt dphi
        out[i] = np.sum(wt[:, None] * val) * (np.pi / (2 * n)) * 2 / np.pi
    return out


def specular_albedo_terms(nv, roughness, n: int = LUT_QUADRATURE, chunk: int = 32) -> np.ndarray:
    """The split-sum terms (k, 3) = (A, B, C) at n.v, roughness (k,) (module docstring):

        A = int Vis D (1 - w) nl dl,  B = int Vis D w nl dl,  C = diffuse_fresnel_mean(nv)

    A and B by quadrature in the half-vector parametrisation (dl = 4 (v.h) dh) through the GGX CDF,
    which follows the lobe at every roughness."""
    nv = np.clip(np.atleast_1d(np.asarray(nv, np.float64)), 1e-4, 1.0)
    a = alpha(np.broadcast_to(roughness, nv.shape))
    x, wx = _gauss(n, 0.0, 1.0)
    p, wp = _gauss(2 * n, 0.0, 2 * np.pi)
    wts = wx[:, None] * wp[None, :]
    cp = np.cos(p)
    out = np.zeros((len(nv), 3))
    for s in range(0, len(nv), chunk):
        c, ai = nv[s : s + chunk, None, None], a[s : s + chunk, None, None]
        # cos^2 t = (1 - x) / (1 + (a^2 - 1) x), x in (0, 1): D(h) cos t dh = dx dphi / (2 pi)
        # (Walter et al. 2007 eq. 35-36). h = (sin t cos p, sin t sin p, cos t) around n = z;
        # v = (sqrt(1 - c^2), 0, c); l = 2 (v.h) h - v.
        a2 = ai * ai
        ct = np.sqrt((1 - x[None, :, None]) / (1 + (a2 - 1) * x[None, :, None]))
        st = np.sqrt(np.maximum(1 - ct * ct, 0))
        vh = st * cp[None, None, :] * np.sqrt(1 - c * c) + ct * c
        nl = 2 * vh * ct - c
        ok = (nl > 0) & (vh > 0)
        # Vis D nl dl = Vis nl 4 vh D dh = Vis nl 4 vh dx dphi / (2 pi cos t)
        val = np.where(ok, smith_vis(nl, c, ai) * nl * 4 * vh / (2 * np.pi * ct), 0.0) * wts
        w = fresnel_w(vh)
        out[s : s + chunk, 0] = np.sum(val * (1 - w), axis=(1, 2))
        out[s : s + chunk, 1] = np.sum(val * w, axis=(1, 2))
    uniq, inv = np.unique(nv, return_inverse=True)
    out[:, 2] = diffuse_fresnel_mean(uniq, n)[inv.ravel()]
    return out


TABLE_CACHE = Path(__file__).resolve().parent / "__pycache__"  # beside numba's cache: one .npy per table


@cache
def _table_key(name: str) -> str:
    """disk_cached's key for `name`: this file's source and numpy's version (read once a process)."""
    return hashlib.sha256(Path(__file__).read_bytes() + f"{name} {np.__version__}".encode()).hexdigest()[:20]


def disk_cached(name: str, compute, shape: tuple[int, ...], dtype) -> np.ndarray:
    """compute() -> array (shape, dtype), kept in TABLE_CACHE under a key of this file's source,
    numpy's version and name: a table is computed once per install and per edit of this file, not
    once per process (the viewer's LUT took 0.4 s of every start, the bake's table 0.5-0.8 s). A
    missing, damaged or unwritable cache file only means computing it afresh."""
    path = TABLE_CACHE / f"dirlight-{name}-{_table_key(name)}.npy"
    try:
        table = np.load(path, allow_pickle=False)
        if table.shape == tuple(shape) and table.dtype == dtype:
            return table
    except (OSError, ValueError, EOFError):
        pass
    table = np.asarray(compute(), dtype)
    try:
        TABLE_CACHE.mkdir(exist_ok=True)
        atomic.write_file(path, lambda tmp: np.save(tmp, table))  # whole or not at all, also with two processes writing at once
    except OSError:
        pass  # an unwritable cache: computed again next time
    return table


def specular_lut(size: int = SPEC_LUT_SIZE) -> np.ndarray:
    """(size, size, 3) float32 table of (A, B, C) (specular_albedo_terms); row = roughness,
    column = n.v, texel centres at (i + 0.5) / size (sampled with GL_LINEAR + CLAMP_TO_EDGE).
    C does not depend on roughness: every row holds the same values. Computed once, then read
    from disk (disk_cached)."""
    def compute():
        c = (np.arange(size) + 0.5) / size
        nv, r = np.meshgrid(c, c)  # [row j = roughness, column i = n.v]
        return specular_albedo_terms(nv.ravel(), r.ravel()).reshape(size, size, LUT_CHANNELS).astype(np.float32)

    return disk_cached(f"specular_lut_{size}", compute, (size, size, LUT_CHANNELS), np.float32)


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


def combine_terms(terms: np.ndarray, metallic=0.0, albedo=None, specular_factor=1.0,
                  specular_color=1.0) -> np.ndarray:
    """Specular albedo from (..., 3) (A, B, C): S = (1 - m) (f0_d A + k B) + m (albedo A + B);
    albedo None (dielectric) -> (...,), (...,) -> (...,), (..., 3) -> (..., 3)."""
    m, albedo = _material(metallic, albedo)
    f0, f90 = _dielectric(specular_factor, specular_color, albedo)
    t = np.asarray(terms, np.float64)
    if _rgb(albedo):
        t = t[..., None, :]  # (..., 1, 3): each colour channel against (A, B, C)
    s_d = f0 * t[..., 0] + f90 * t[..., 1]
    if albedo is None:
        return s_d
    return (1.0 - m) * s_d + m * (albedo * t[..., 0] + t[..., 1])


def combine_diffuse(terms: np.ndarray, metallic=0.0, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The diffuse base's weight under uniform light, (1 - m) (1 - max3(f0_d) (1 - C) - k C),
    from (..., 3) (A, B, C) -> (...,)."""
    c = np.asarray(terms, np.float64)[..., 2]
    m, k = np.asarray(metallic, np.float64), np.asarray(specular_factor, np.float64)
    return (1.0 - m) * (1.0 - max_dielectric_f0(k, specular_color) * (1.0 - c) - k * c)


def specular_albedo(nv, roughness, metallic=0.0, albedo=None, lut: np.ndarray | None = None,
                    specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """S(v) = int f_spec (n.l) dl for light from the whole hemisphere, from the (A, B, C) LUT
    (default specular_lut()); nv, roughness, specular_factor (...,); shapes as combine_terms."""
    terms = lut_lookup(specular_lut() if lut is None else lut, nv, roughness)
    return combine_terms(terms, metallic, albedo, specular_factor, specular_color)


def diffuse_albedo_weight(nv, metallic=0.0, lut: np.ndarray | None = None, specular_factor=1.0,
                          specular_color=1.0) -> np.ndarray:
    """1/pi int (1 - m)(1 - max3 F_d) (n.l) dl: the diffuse base's share of uniform light at n.v,
    from the LUT's C channel (roughness-free, so row 0 is read); (...,) -> (...,)."""
    terms = lut_lookup(specular_lut() if lut is None else lut, nv, np.zeros(np.shape(nv)))
    return combine_diffuse(terms, metallic, specular_factor, specular_color)


@lru_cache(maxsize=1)
def _hemispherical_table() -> tuple[np.ndarray, np.ndarray]:
    """Roughness nodes (HEMI_TABLE_SIZE,) and 2 int_0^1 (A, B, C)(mu) mu dmu at each (.., 3), by
    Gauss-Legendre over mu (HEMI_QUADRATURE) of specular_albedo_terms (HEMI_LUT_QUADRATURE per axis)."""
    r = np.linspace(0.0, 1.0, HEMI_TABLE_SIZE)

    def compute():
        mu, w = _gauss(HEMI_QUADRATURE, 0.0, 1.0)
        terms = specular_albedo_terms(np.tile(mu, len(r)), np.repeat(r, len(mu)), n=HEMI_LUT_QUADRATURE)
        return 2.0 * np.einsum("m,kmc->kc", w * mu, terms.reshape(len(r), len(mu), LUT_CHANNELS))

    table = disk_cached("hemispherical", compute, (HEMI_TABLE_SIZE, LUT_CHANNELS), np.float64)
    r.setflags(write=False)
    table.setflags(write=False)
    return r, table


def _hemispherical_terms(roughness) -> np.ndarray:
    r = np.clip(np.atleast_1d(np.asarray(roughness, np.float64)), 0.0, 1.0)
    nodes, table = _hemispherical_table()
    return np.stack([np.interp(r, nodes, table[:, c]) for c in range(LUT_CHANNELS)], -1)


def hemispherical_albedo(roughness, metallic=0.0, albedo=None, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """Specular albedo under cosine-weighted incidence, 2 int_0^1 S(mu) mu dmu: the fraction of
    uniform irradiance the specular layer reflects (by reciprocity, also the fraction of a
    Lambertian-distributed incoming flux it sends back out). S is linear in (A, B), so their
    hemispherical means are tabulated once per process over roughness (Gauss-Legendre over mu of
    the quadrature of specular_albedo_terms, not the viewer's LUT; about 1 s) and interpolated
    linearly. roughness (k,); metallic, specular_factor scalar or (k,); albedo None, (k,) or
    (k, 3) / (3,) -> (k,) or (k, 3)."""
    return combine_terms(_hemispherical_terms(roughness), metallic, albedo, specular_factor, specular_color)


def hemispherical_diffuse(metallic=0.0, albedo=None, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """The diffuse base's share of cosine-weighted incidence, (1 - m)(1 - max3(f0_d)(1 - C_h) - k C_h)
    with C_h = 2 int C(mu) mu dmu, times the albedo when given: metallic, specular_factor (k,) or
    scalar, albedo (k, 3) / (3,) -> (k,) or (k, 3)."""
    terms = _hemispherical_terms(0.5)[0]
    w = combine_diffuse(terms, metallic, specular_factor, specular_color)
    return w if albedo is None else np.asarray(w)[..., None] * np.asarray(albedo, np.float64)
