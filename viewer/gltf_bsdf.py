"""glTF 2.0 Appendix B (+ KHR_materials_specular) as a Mitsuba 3 BSDF plugin, "gltf_appendix_b".

The Mitsuba reference (viewer/reference.py) renders every glTF material through this plugin; it
transcribes the numpy oracle baker/brdf.py (formulas and sources in its docstring):

    f = (1 - m)(1 - max3 F_d) baseColor / pi + ((1 - m) F_d + m F_m) Vis D
    F_d = f0_d + (f90_d - f0_d) w,  F_m = baseColor + (1 - baseColor) w,  w = (1 - |wi.h|)^5
    D = GGX(alpha), Vis = height-correlated Smith / (4 |n.l| |n.v|), alpha = max(roughness, MIN_ROUGHNESS)^2

One-sided, as Mitsuba's own BSDFs: 0 unless both directions are above the shading frame.
tests/test_brdf_appendix_b.py checks eval against baker.brdf.evaluate, and sample/pdf by Monte Carlo.

Parameters (mi.load_dict keys):
  base_color          texture (RGB, raw bitmap or rgb): linear baseColorFactor x baseColorTexture
  roughness_metallic  texture (RGB, raw): (roughness, metallic, unused), factors x texture
  f0_r, f0_g, f0_b    float: the dielectric F0, min(0.04 specularColor, 1) specular (0.04 default)
  f90                 float: the dielectric F90, specularFactor (1 default)
  vertex_color        bool: multiply the base colour by the shape's "vertex_color" attribute (COLOR_0)

Sampling: with probability p_spec (a Fresnel-based estimate of the layer's share at wi, in
[0.1, 0.9]) a GGX visible normal (Mitsuba's MicrofacetDistribution) reflected, else the cosine
hemisphere; pdf is the mixture's, so eval / pdf is unbiased for the whole f.
"""

from __future__ import annotations

import math

from baker.brdf import DIELECTRIC_F0, MIN_ROUGHNESS

PLUGIN = "gltf_appendix_b"
P_SPEC_MIN, P_SPEC_MAX = 0.1, 0.9  # bounds of the specular sampling probability
_registered: set[str] = set()


def register(mi) -> str:
    """Register the plugin for Mitsuba's current variant (once per variant); returns its name."""
    if mi.variant() in _registered:
        return PLUGIN
    plugin = _plugin_class(mi)
    mi.register_bsdf(PLUGIN, lambda props: plugin(props))
    _registered.add(mi.variant())
    return PLUGIN


def _plugin_class(mi) -> type:
    """The mi.BSDF subclass of the current variant; its arithmetic is the functions below, which
    take the variant's modules (mi, dr) as arguments."""
    import drjit as dr

    class GltfAppendixB(mi.BSDF):
        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            self.base_color = props["base_color"]
            self.roughness_metallic = props["roughness_metallic"]
            self.f0 = mi.Color3f(props.get("f0_r", DIELECTRIC_F0), props.get("f0_g", DIELECTRIC_F0),
                                 props.get("f0_b", DIELECTRIC_F0))
            self.f0_max = float(max(props.get("f0_r", DIELECTRIC_F0), props.get("f0_g", DIELECTRIC_F0),
                                    props.get("f0_b", DIELECTRIC_F0)))
            self.f90 = float(props.get("f90", 1.0))
            self.vertex_color = bool(props.get("vertex_color", False))
            diffuse = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide | mi.BSDFFlags.SpatiallyVarying
            glossy = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide | mi.BSDFFlags.SpatiallyVarying
            self.m_components = [diffuse, glossy]
            self.m_flags = diffuse | glossy

        def sample(self, ctx, si, sample1, sample2, active=True):
            return _sample(mi, dr, self, si, sample1, sample2, active)

        def eval(self, ctx, si, wo, active=True):
            base, a, metal = _material(mi, dr, self, si, active)
            return _eval(mi, dr, self, si, wo, base, a, metal, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            base, a, metal = _material(mi, dr, self, si, active)
            return _pdf(mi, dr, si, wo, a, _p_spec(dr, self, base, metal, mi.Frame3f.cos_theta(si.wi)), active)

        def eval_pdf(self, ctx, si, wo, active=True):
            base, a, metal = _material(mi, dr, self, si, active)
            value = _eval(mi, dr, self, si, wo, base, a, metal, active)[0]
            return value, _pdf(mi, dr, si, wo, a, _p_spec(dr, self, base, metal, mi.Frame3f.cos_theta(si.wi)), active)

        def traverse(self, callback):
            pass

        def parameters_changed(self, keys):
            pass

        def to_string(self):
            return f"GltfAppendixB[f0 = {self.f0}, f90 = {self.f90}, vertex_color = {self.vertex_color}]"

    return GltfAppendixB


def _material(mi, dr, bsdf, si, active):
    """(base colour (Color3f), alpha = max(roughness, MIN_ROUGHNESS)^2, metallic) at si."""
    base = mi.Color3f(bsdf.base_color.eval(si, active))
    if bsdf.vertex_color:
        base *= mi.Color3f(si.shape.eval_attribute_3("vertex_color", si, active))
    rm = bsdf.roughness_metallic.eval(si, active)
    r = dr.maximum(rm[0], MIN_ROUGHNESS)
    return base, r * r, dr.clip(rm[1], 0.0, 1.0)


def _p_spec(dr, bsdf, base, metal, cos_i):
    """The probability of sampling the specular lobe at cos_i (module docstring)."""
    w = dr.power(1.0 - dr.minimum(dr.abs(cos_i), 1.0), 5)
    fd = bsdf.f0_max + (bsdf.f90 - bsdf.f0_max) * w
    fm = dr.mean(base + (1.0 - base) * w)
    spec = (1.0 - metal) * fd + metal * fm
    dif = (1.0 - metal) * (1.0 - fd) * dr.mean(base)
    return dr.clip(spec / dr.maximum(spec + dif, 1e-8), P_SPEC_MIN, P_SPEC_MAX)


def _eval(mi, dr, bsdf, si, wo, base, a, metal, active):
    """(f cos_o, the active lanes) for the directions si.wi, wo (module docstring's f)."""
    wi = si.wi
    cos_i, cos_o = mi.Frame3f.cos_theta(wi), mi.Frame3f.cos_theta(wo)
    active = active & (cos_i > 0) & (cos_o > 0)
    h = dr.normalize(wi + wo)
    nh, vh = mi.Frame3f.cos_theta(h), dr.dot(wi, h)
    a2 = a * a
    # (n.h)^2 (a^2 - 1) + 1 written as (n.h)^2 a^2 + |n x h|^2: float32 keeps the sharp peak
    t = nh * nh * a2 + (h.x * h.x + h.y * h.y)
    d = dr.select(nh > 0, a2 / (math.pi * t * t), 0.0)
    den = cos_i * dr.sqrt(a2 + (1.0 - a2) * cos_o * cos_o) + cos_o * dr.sqrt(a2 + (1.0 - a2) * cos_i * cos_i)
    vis = 0.5 / dr.maximum(den, 1e-16)
    w = dr.power(1.0 - dr.minimum(dr.abs(vh), 1.0), 5)
    f_d = bsdf.f0 + (bsdf.f90 - bsdf.f0) * w
    f_m = base + (1.0 - base) * w
    spec = ((1.0 - metal) * f_d + metal * f_m) * (d * vis)
    dif = (1.0 - metal) * (1.0 - (bsdf.f0_max + (bsdf.f90 - bsdf.f0_max) * w)) * base / math.pi
    return dr.select(active, (dif + spec) * cos_o, 0.0), active


def _pdf(mi, dr, si, wo, a, p_spec, active):
    """The sampling mixture's pdf of wo: p_spec x the GGX visible-normal reflection's + the rest x cosine's."""
    wi = si.wi
    cos_o = mi.Frame3f.cos_theta(wo)
    h = dr.normalize(wi + wo)
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, a, True)
    p_h = distr.pdf(wi, h) / dr.maximum(4.0 * dr.dot(wo, h), 1e-16)
    p_h = dr.select(dr.dot(wo, h) > 0, p_h, 0.0)
    pdf = p_spec * p_h + (1.0 - p_spec) * dr.maximum(cos_o, 0.0) / math.pi
    return dr.select(active & (cos_o > 0) & (mi.Frame3f.cos_theta(wi) > 0), pdf, 0.0)


def _sample(mi, dr, bsdf, si, sample1, sample2, active):
    """(BSDFSample3f, f cos / pdf) of one sample of the mixture (module docstring's Sampling)."""
    base, a, metal = _material(mi, dr, bsdf, si, active)
    cos_i = mi.Frame3f.cos_theta(si.wi)
    active = active & (cos_i > 0)
    p_spec = _p_spec(dr, bsdf, base, metal, cos_i)
    glossy = sample1 < p_spec
    distr = mi.MicrofacetDistribution(mi.MicrofacetType.GGX, a, True)
    m, _ = distr.sample(si.wi, sample2)
    wo = dr.select(glossy, mi.reflect(si.wi, m), mi.warp.square_to_cosine_hemisphere(sample2))
    value, ok = _eval(mi, dr, bsdf, si, wo, base, a, metal, active)
    pdf = _pdf(mi, dr, si, wo, a, p_spec, active)
    bs = dr.zeros(mi.BSDFSample3f)
    bs.wo = wo
    bs.pdf = pdf
    bs.eta = 1.0
    bs.sampled_component = dr.select(glossy, mi.UInt32(1), mi.UInt32(0))
    bs.sampled_type = dr.select(glossy, mi.UInt32(+mi.BSDFFlags.GlossyReflection),
                                mi.UInt32(+mi.BSDFFlags.DiffuseReflection))
    ok = ok & (pdf > 0)
    return bs, dr.select(ok, value / dr.select(ok, pdf, 1.0), 0.0)
