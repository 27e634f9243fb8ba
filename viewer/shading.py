"""Shading modes from the lightmaps: the numpy twins of shaders/include/shading.glsl.

Every mode writes linear radiance = diffuse + specular (+ emission, added by the caller), with the
surface model of baker/brdf.py (glTF 2.0 Appendix B + KHR_materials_specular):

  spec(l) = f_spec(n, l, v) max(0, n.l), the specular layer ((1 - m) F_d + m F_m) Vis D;
  W(l) = (1 - m)(1 - max3 F_d(v.h)), h = normalize(l + v): the diffuse base's weight for light along
  l (exact for a delta light);
  (A, B, C) = the (n.v, roughness) LUT: S(v) = (1 - m)(f0_d A + k B) + m (albedo A + B) the specular
  albedo and W_amb(v) = (1 - m)(1 - max3(f0_d)(1 - C) - k C) the diffuse base's share, both under
  uniform light (C = the cosine-weighted mean of (1 - v.h)^5 over the hemisphere).
Every mode takes the material as (albedo, metallic, roughness) and keywords specular_factor k and
specular_color c (KHR_materials_specular, default 1; k = 0 = pure Lambert for a dielectric), like
make_surface in the GLSL.

  flat           E = irradiance map (at the geometric normal: no normal mapping, n = n0), taken as
                 uniform ambient radiance E / pi: (W_amb albedo + S(v)) E / pi
  sh             diffuse = W_amb albedo / pi max(0, E_SH(n)), specular = S(v) max(0, sum h_l L_lm Y_lm(R))
  dominant       Unity-style directional lightmap: E0 = irradiance map, d = direction map,
                 diffuse = W(d) albedo / pi E0 (0.5 + 0.5 n.d) / max(0.5 + 0.5 n0.d, 1e-4),
                 specular = E0 / max(n0.d, 0.1) spec(d)
  ad             the talk's pair: ambient part (W_amb albedo + S(v)) a, directional part
                 W(d) albedo / pi c max(0, n.d) + c spec(d)
  ad-unfiltered  the same with the pair fitted along the unfiltered direction
  ad+probes      ad with the specular from the baked reflection probes (docs/reflections.md):
                 ambient part W_amb albedo a + S(v) (P + (1 - w) a), directional part
                 W(d) albedo / pi c max(0, n.d) + k c spec(d), k = 1 - w + w h(roughness), with
                 P, w the probes' blended normalised radiance and weight (baker.reflections
                 probe_radiance, faded out with roughness: PROBE_ROUGHNESS_FADE) and h the share
                 of the pair's highlight kept under a probe (PROBE_HIGHLIGHT: none)

The sun layer (docs/sun.md; baker/sunmask.py): with it every mode reads its maps without the sun's
direct light (the "_nosun" maps) and adds the sun per pixel, shade_sun:
  (W(l) albedo / pi max(0, n.l) + spec(l)) E_sun mask, l the sun's direction, n normal-mapped
(flat: n = n0), mask the decoded shadow mask (baker.sunmask.decode_*).

Shapes: vectors (..., 3), scalars (...,); colours (..., 3). Everything is float64 here; the GLSL
twin is float32, and tests/test_shading.py renders one against the other.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from baker import brdf, sh
from baker.variant import Base, Variant

# the share of the pair's directional highlight kept where a probe covers a pixel, at roughness 0
# and 1 (linear between): measured in docs/reflections.md ("replace" (0, 0), "add" (1, 1))
PROBE_HIGHLIGHT = (0.0, 0.0)
# clamp of the probes' normalisation ratio E_pixel / E_probe: it darkens a probe where the pixel's
# light is dimmer than the capture point's (the point of Unreal's normalisation), never brightens it
PROBE_NORM_RANGE = (0.25, 1.0)
PROBE_NORM_AT_R = False  # both irradiances of the normalisation at the normal (True: along the reflection vector)
# the probes' share fades to 0 over this roughness range (smoothstep): the glossy materials'
# threshold of baker.reflections.glossy_materials (0.6) in its middle
PROBE_ROUGHNESS_FADE = (0.5, 0.7)
# the lookup's roughness x min(1, t / l), t the pixel's and l the capture point's distance to the
# box (Lagarde & Zanuttini 2012's distance-based roughness, sharpening only)
PROBE_DISTANCE_ROUGHNESS = True
# lightmaps each base samples (Bake.maps keys; "sh" = the SH texture array); +probes reads the ad maps
MODE_MAPS = {
    Base.FLAT: ("irradiance",),
    Base.SH: ("sh",),
    Base.DOMINANT: ("irradiance", "direction"),
    Base.AD: ("ambient", "directional", "direction"),
    Base.AD_UNFILTERED: ("ambient_unfiltered", "directional_unfiltered", "direction_unfiltered"),
}
# bytes per texel of each map as the bake folder stores it (RGB16F colour, RGB8 direction, 27 halves of SH) ...
MAP_STORAGE_BYTES = {"irradiance": 6, "ambient": 6, "directional": 6, "direction": 3, "sh": 54}
# ... and as uploaded to the GPU (RGBA16F colour; the ambient + directional pair as RGBA16F
# (a.rgb, c.r) + RG16F (c.gb); RGBA8 direction; the SH's 27 halves packed into 7 RGBA16F layers:
# viewer.resources.lightmap_upload, pack_sh)
MAP_GPU_BYTES = {"irradiance": 8, "ambient": 8, "directional": 4, "direction": 4, "sh": 56}
SH_F4_GPU_BYTES = 7 * 16  # the packed SH as RGBA32F, when its values are not exactly halves
DIRECTION_EPS = 1e-3  # a decoded (interpolated) direction shorter than this falls back to n0
DOMINANT_MIN_NDOTL = 0.1  # the dominant mode's max(n0.d, 0.1) divisor
DOMINANT_MIN_WRAP = 1e-4  # and its max(0.5 + 0.5 n0.d, 1e-4)
FRAME_EPS = 1e-4  # a tangent or perturbed normal shorter than this has no direction (above float32 noise)


SUN_MASK = "sun_mask"  # the sun layer's mask: Bake.maps name; uploaded as "sun_mask:ENCODING"
NOSUN = "_nosun"  # the suffix of the maps without the sun's direct light


def map_base(name: str) -> str:
    """"ambient_unfiltered_nosun" -> "ambient" (the storage format of a map)."""
    return name.removesuffix(NOSUN).removesuffix("_unfiltered")


def layer_maps(variant: Variant, encoding: str | None = None) -> tuple[str, ...]:
    """The textures `variant` reads: its base's MODE_MAPS, or with the sun layer their _nosun
    twins and the mask in `encoding` ("sun_mask:distance")."""
    names = MODE_MAPS[variant.base]
    if not variant.sun:
        return names
    from baker.sunmask import DEFAULT_ENCODING, check_encoding

    enc = check_encoding(encoding or DEFAULT_ENCODING)
    return (*(n + NOSUN for n in names), f"{SUN_MASK}:{enc}")


def _mask_bytes(variant: Variant, encoding: str | None) -> int:
    if not variant.sun:
        return 0
    from baker.sunmask import BYTES, DEFAULT_ENCODING, check_encoding

    return BYTES[check_encoding(encoding or DEFAULT_ENCODING)]


def storage_bytes(variant: Variant, encoding: str | None = None) -> int:
    """Packed bytes per texel of the lightmaps `variant` reads (flat 6, dominant 9, ad 15, sh 54),
    + the sun layer's mask (1 byte as visibility, 2 as distance + penumbra)."""
    return sum(MAP_STORAGE_BYTES[map_base(m)] for m in MODE_MAPS[variant.base]) + _mask_bytes(variant, encoding)


def gpu_bytes(variant: Variant, sh_dtype: str = "f2", encoding: str | None = None) -> int:
    """Bytes per texel as uploaded (RGBA padding; SH as RGBA32F when it is not exactly half; the
    mask as R8 or RG8)."""
    per = {**MAP_GPU_BYTES, "sh": MAP_GPU_BYTES["sh"] if sh_dtype == "f2" else SH_F4_GPU_BYTES}
    return sum(per[map_base(m)] for m in MODE_MAPS[variant.base]) + _mask_bytes(variant, encoding)


@lru_cache(maxsize=1)
def spec_lut() -> np.ndarray:
    """baker.brdf.specular_lut() (A, B, C), computed once per process (about 0.5 s); read-only."""
    lut = brdf.specular_lut()
    lut.setflags(write=False)
    return lut


def _dot(a, b) -> np.ndarray:
    return np.sum(a * b, -1)


def _normalize(v, fallback, eps: float = 1e-12) -> np.ndarray:
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = length > eps
    return np.where(ok, v / np.where(ok, length, 1.0), fallback)


# ---------------------------------------------------------------- surface
def clamp_roughness(roughness) -> np.ndarray:
    return np.clip(np.asarray(roughness, np.float64), brdf.MIN_ROUGHNESS, 1.0)


def perturb_normal(n0, tangent, texel, scale) -> np.ndarray:
    """Tangent-space normal map: n0 (..., 3) unit interpolated normal, tangent (..., 4) (xyz, w),
    texel (..., 3) in [0, 1], scale (...,) -> unit n = normalize(T m.x + B m.y + n0 m.z) with
    m = (2 texel - 1) (scale, scale, 1), T = tangent Gram-Schmidt against n0, B = cross(n0, T) sign(w)."""
    n0 = np.asarray(n0, np.float64)
    t4 = np.asarray(tangent, np.float64)
    t = t4[..., :3] - n0 * _dot(n0, t4[..., :3])[..., None]
    t = _normalize(t, 0.0, FRAME_EPS)
    b = np.cross(n0, t) * np.where(t4[..., 3:] < 0.0, -1.0, 1.0)
    s = np.asarray(scale, np.float64)[..., None]
    m = (2.0 * np.asarray(texel, np.float64) - 1.0) * np.concatenate([s, s, np.ones_like(s)], -1)
    return _normalize(t * m[..., :1] + b * m[..., 1:2] + n0 * m[..., 2:], n0, FRAME_EPS)


def decode_direction(rgb, fallback) -> np.ndarray:
    """RGBA8 direction texel rgb (..., 3) in [0, 1] -> unit direction; fallback (..., 3) where the
    (filtered) vector is too short to have one."""
    v = 2.0 * np.asarray(rgb, np.float64) - 1.0
    length = np.linalg.norm(v, axis=-1, keepdims=True)
    ok = length > DIRECTION_EPS
    return np.where(ok, v / np.where(ok, length, 1.0), fallback)


def encode_direction(d) -> np.ndarray:
    """Unit directions (..., 3) -> the RGBA8 direction map's RGB bytes (..., 3) uint8: the bytes the
    bake folder stores (baker.bakefolder.encode_direction_bytes)."""
    from baker.bakefolder import encode_direction_bytes

    return encode_direction_bytes(d)


def specular_light(n, light, v, albedo, metallic, roughness, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """spec(l) = f_spec(n, l, v) max(0, n.l): reflected radiance per unit irradiance from the
    direction `light` (..., 3)."""
    r = clamp_roughness(roughness)
    f = brdf.specular(n, light, v, r, metallic, albedo, specular_factor, specular_color)
    return f * np.maximum(_dot(n, light), 0.0)[..., None]


def diffuse_light_weight(n, light, v, metallic, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """W(l) = (1 - m)(1 - max3 F_d(v.h)), h = normalize(l + v) (n where l = -v): (...,)."""
    h = _normalize(np.asarray(light, np.float64) + v, n)
    return brdf.diffuse_weight(_dot(v, h), metallic, specular_factor, specular_color)


def ambient_terms(n, v, roughness) -> np.ndarray:
    """The LUT's (A, B, C) at n.v clamped to [0, 1] and the clamped roughness: (..., 3)."""
    return brdf.lut_lookup(spec_lut(), np.clip(_dot(n, v), 0.0, 1.0), clamp_roughness(roughness))


def specular_ambient(n, v, albedo, metallic, roughness, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """S(v): specular directional albedo at n.v clamped to [0, 1], from the LUT (..., 3)."""
    return brdf.combine_terms(ambient_terms(n, v, roughness), metallic, np.asarray(albedo, np.float64),
                              specular_factor, specular_color)


def diffuse_ambient_weight(n, v, metallic, roughness, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    """W_amb(v): the diffuse base's share of uniform light, from the LUT's C (...,)."""
    return brdf.combine_diffuse(ambient_terms(n, v, roughness), metallic, specular_factor, specular_color)


# ---------------------------------------------------------------- SH specular
def phong_exponent(roughness) -> np.ndarray:
    """The Phong exponent s that matches GGX alpha = roughness^2: s = max(2 / alpha^2 - 2, 0)
    (Walter et al. 2007's Beckmann-Phong correspondence, used for GGX as is customary)."""
    a = brdf.alpha(clamp_roughness(roughness))
    return np.maximum(2.0 / (a * a) - 2.0, 0.0)


def phong_sh_bands(roughness) -> np.ndarray:
    """(...,) -> (..., 3) per-band attenuation h_l = exp(-l^2 / (2 s)) of a normalised Phong lobe of
    exponent s (Ramamoorthi & Hanrahan 2001, "A signal-processing framework for inverse rendering",
    the Phong BRDF's SH coefficients ~ exp(-l^2 / 2s)); s = 0 keeps only band 0."""
    s = phong_exponent(roughness)[..., None]
    l2 = np.array([0.0, 1.0, 4.0])
    with np.errstate(divide="ignore"):
        return np.where(s > 0, np.exp(-l2 / (2.0 * np.where(s > 0, s, 1.0))), (l2 == 0).astype(np.float64))


def sh_lobe_radiance(coeffs, r, roughness) -> np.ndarray:
    """Radiance prefiltered by the Phong lobe around r: max(0, sum_l h_l L_lm Y_lm(r)).
    coeffs (..., 9, 3), r (..., 3) unit, roughness (...,) -> (..., 3)."""
    h = phong_sh_bands(roughness)[..., sh.BAND]  # (..., 9)
    y = sh.basis(np.asarray(r, np.float64)) * h
    return np.maximum(np.einsum("...k,...kc->...c", y, np.asarray(coeffs, np.float64)), 0.0)


def reflect(i, n) -> np.ndarray:
    """GLSL reflect(i, n) = i - 2 (n.i) n."""
    return i - 2.0 * _dot(n, i)[..., None] * n


# ---------------------------------------------------------------- the modes
# albedo (..., 3), metallic, roughness, specular_factor (...,) and specular_color scalar or (..., 3):
# the material, as make_surface takes it.
def _ambient(albedo, metallic, roughness, n, v, k, c) -> tuple[np.ndarray, np.ndarray]:
    """(W_amb albedo, S(v)), each (..., 3)."""
    w = diffuse_ambient_weight(n, v, metallic, roughness, k, c)
    return w[..., None] * np.asarray(albedo, np.float64), specular_ambient(n, v, albedo, metallic, roughness, k, c)


def shade_flat(albedo, metallic, roughness, n, v, irradiance, *, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    e = np.asarray(irradiance, np.float64)
    dif, spec = _ambient(albedo, metallic, roughness, n, v, specular_factor, specular_color)
    return (dif + spec) / np.pi * e


def shade_sh(albedo, metallic, roughness, n, v, coeffs, *, specular_factor=1.0, specular_color=1.0) -> np.ndarray:
    e = np.maximum(sh.irradiance(np.asarray(coeffs, np.float64), n), 0.0)
    lobe = sh_lobe_radiance(coeffs, reflect(-v, n), roughness)
    dif, spec = _ambient(albedo, metallic, roughness, n, v, specular_factor, specular_color)
    return dif / np.pi * e + spec * lobe


def shade_dominant(albedo, metallic, roughness, n, n0, v, irradiance, d, *, specular_factor=1.0,
                   specular_color=1.0) -> np.ndarray:
    e = np.asarray(irradiance, np.float64)
    wrap = (0.5 + 0.5 * _dot(n, d)) / np.maximum(0.5 + 0.5 * _dot(n0, d), DOMINANT_MIN_WRAP)
    spec = specular_light(n, d, v, albedo, metallic, roughness, specular_factor, specular_color)
    spec = e / np.maximum(_dot(n0, d), DOMINANT_MIN_NDOTL)[..., None] * spec
    w = diffuse_light_weight(n, d, v, metallic, specular_factor, specular_color)
    return (w * wrap)[..., None] * np.asarray(albedo, np.float64) / np.pi * e + spec


def ad_parts(albedo, metallic, roughness, n, v, ambient, directional, d, *, specular_factor=1.0,
             specular_color=1.0) -> tuple[np.ndarray, np.ndarray]:
    """The ad pair's ambient part (W_amb albedo + S(v)) a and directional part
    W(d) albedo / pi c max(0, n.d) + c spec(d), each (..., 3): the occluder passes dim them
    separately; shade_ad is their sum."""
    a, c = np.asarray(ambient, np.float64), np.asarray(directional, np.float64)
    dif, spec = _ambient(albedo, metallic, roughness, n, v, specular_factor, specular_color)
    lit_ambient = (dif + spec) * a
    w = diffuse_light_weight(n, d, v, metallic, specular_factor, specular_color) * np.maximum(_dot(n, d), 0.0)
    lit_directional = (w[..., None] * np.asarray(albedo, np.float64) / np.pi * c
                       + c * specular_light(n, d, v, albedo, metallic, roughness, specular_factor, specular_color))
    return lit_ambient, lit_directional


def shade_sun(albedo, metallic, roughness, n, v, light, irradiance, mask, *, specular_factor=1.0,
              specular_color=1.0) -> np.ndarray:
    """The sun layer: (W(l) albedo / pi max(0, n.l) + spec(l)) E mask, light (..., 3) unit
    towards the sun, irradiance E (3,) or (..., 3) at normal incidence, mask (...,) in [0, 1]."""
    w = diffuse_light_weight(n, light, v, metallic, specular_factor, specular_color) * np.maximum(_dot(n, light), 0.0)
    lit = (w[..., None] * np.asarray(albedo, np.float64) / np.pi
           + specular_light(n, light, v, albedo, metallic, roughness, specular_factor, specular_color))
    return lit * np.asarray(irradiance, np.float64) * np.asarray(mask, np.float64)[..., None]


def shade_ad(albedo, metallic, roughness, n, v, ambient, directional, d, *, specular_factor=1.0,
             specular_color=1.0) -> np.ndarray:
    lit_ambient, lit_directional = ad_parts(albedo, metallic, roughness, n, v, ambient, directional, d,
                                            specular_factor=specular_factor, specular_color=specular_color)
    return lit_ambient + lit_directional


def ad_probe_parts(albedo, metallic, roughness, n, v, ambient, directional, d, probe, weight, *,
                   highlight=PROBE_HIGHLIGHT, specular_factor=1.0, specular_color=1.0) -> tuple[np.ndarray, np.ndarray]:
    """ad+probes: the pair's parts with the probes' specular (module doc; shaders/include/reflections.glsl
    ad_probe_parts). probe (..., 3), weight (...,) from baker.reflections.probe_radiance."""
    a, c = np.asarray(ambient, np.float64), np.asarray(directional, np.float64)
    w = np.asarray(weight, np.float64)[..., None]
    dif, spec = _ambient(albedo, metallic, roughness, n, v, specular_factor, specular_color)
    lit_ambient = dif * a + spec * (np.asarray(probe, np.float64) + (1 - w) * a)
    h = highlight[0] + (highlight[1] - highlight[0]) * clamp_roughness(roughness)[..., None]
    keep = 1 - w + w * h
    wd = diffuse_light_weight(n, d, v, metallic, specular_factor, specular_color) * np.maximum(_dot(n, d), 0.0)
    lit_directional = (wd[..., None] * np.asarray(albedo, np.float64) / np.pi * c
                       + keep * c * specular_light(n, d, v, albedo, metallic, roughness, specular_factor, specular_color))
    return lit_ambient, lit_directional
