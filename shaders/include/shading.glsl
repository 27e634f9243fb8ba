// Shading modes from the lightmaps; the numpy twin is viewer/shading.py (formulas and the list
// of modes in its docstring), tests/test_shading.py renders one against the other.
// Each shade_* returns linear radiance diffuse + specular (emission is the caller's). The diffuse base
// carries Appendix B's 1 - max3(F_d) weight: exact, with h = normalize(d + v), for light along d;
// its cosine-weighted mean over the hemisphere (the LUT's C) for the ambient (uniform) part.
#ifndef SHADING_GLSL
#define SHADING_GLSL

#include "common.glsl"
#include "brdf.glsl"
#include "sh.glsl"

const float DIRECTION_EPS = 1e-3;      // shorter decoded directions fall back to n0
const float DOMINANT_MIN_NDOTL = 0.1;  // the dominant mode's max(n0.d, 0.1)
const float DOMINANT_MIN_WRAP = 1e-4;  // and its max(0.5 + 0.5 n0.d, 1e-4)
// A tangent (after Gram-Schmidt) or perturbed normal shorter than this has no direction; above
// float32 rounding (a tangent parallel to n0 leaves ~1e-7), so both twins take the same branch.
const float FRAME_EPS = 1e-4;

struct Surface {
    vec3 n0;          // interpolated vertex normal, unit
    vec3 n;           // normal-mapped normal, unit
    vec3 v;           // unit vector to the eye
    vec3 albedo;      // base colour: the diffuse colour and the metal's F0
    float metallic;   // in [0, 1]
    float roughness;  // perceptual, clamped to [MIN_ROUGHNESS, 1]
    vec3 f0_d;        // the dielectric layer's F0, min(0.04 specularColor, 1) specular (KHR_materials_specular)
    float f90_d;      // and its F90, specularFactor (1 without the extension; 0 = pure Lambert)
};

Surface make_surface(vec3 n0, vec3 n, vec3 v, vec3 albedo, float roughness, float metallic, float specular,
                     vec3 specular_color)
{
    Surface s;
    s.n0 = n0;
    s.n = n;
    s.v = v;
    s.albedo = albedo;
    s.metallic = metallic;
    s.roughness = clamp(roughness, MIN_ROUGHNESS, 1.0);
    s.f0_d = dielectric_f0(specular, specular_color);
    s.f90_d = specular;
    return s;
}

// Without specularColorFactor (white).
Surface make_surface(vec3 n0, vec3 n, vec3 v, vec3 albedo, float roughness, float metallic, float specular)
{
    return make_surface(n0, n, v, albedo, roughness, metallic, specular, vec3(1.0));
}

// Tangent-space normal map (glTF: +X = +u, +Y = +v): m = (2 texel - 1) (scale, scale, 1),
// n = normalize(T m.x + B m.y + n0 m.z), T Gram-Schmidt against n0, B = cross(n0, T) sign(w).
vec3 perturb_normal(vec3 n0, vec4 tangent, vec3 texel, float scale)
{
    vec3 t = tangent.xyz - n0 * dot(n0, tangent.xyz);
    float tl = length(t);
    t = tl > FRAME_EPS ? t / tl : vec3(0.0);
    vec3 b = cross(n0, t) * (tangent.w < 0.0 ? -1.0 : 1.0);
    vec3 m = (2.0 * texel - 1.0) * vec3(scale, scale, 1.0);
    vec3 n = t * m.x + b * m.y + n0 * m.z;
    float nl = length(n);
    return nl > FRAME_EPS ? n / nl : n0;
}

// The RGBA8 direction map stores d * 0.5 + 0.5; bilinear filtering shortens it between texels.
vec3 decode_direction(vec3 rgb, vec3 fallback)
{
    vec3 d = 2.0 * rgb - 1.0;
    float len = length(d);
    return len > DIRECTION_EPS ? d / len : fallback;
}

// spec(l) = f_spec(n, l, v) max(0, n.l): reflected radiance per unit irradiance arriving along l.
vec3 specular_light(Surface s, vec3 l)
{
    return brdf_specular(s.n, l, s.v, s.roughness, s.metallic, s.albedo, s.f0_d, s.f90_d) * max(dot(s.n, l), 0.0);
}

// The diffuse base's weight for light along l: (1 - metallic) (1 - max3 F_d(v.h)), h = normalize(l + v).
float diffuse_light_weight(Surface s, vec3 l)
{
    vec3 hv = l + s.v;
    float len = length(hv);
    vec3 h = len > 1e-12 ? hv / len : s.n;
    return diffuse_weight(dot(s.v, h), s.metallic, s.f0_d, s.f90_d);
}

vec3 ambient_terms(Surface s, sampler2D lut)
{
    return split_sum_terms(lut, clamp(dot(s.n, s.v), 0.0, 1.0), s.roughness);
}

// S(v): the reflectance of the specular layer under uniform light.
vec3 specular_ambient(Surface s, vec3 abc)
{
    return specular_albedo(abc, s.metallic, s.albedo, s.f0_d, s.f90_d);
}

// The diffuse base's share of uniform light.
float diffuse_ambient_weight(Surface s, vec3 abc)
{
    return diffuse_albedo_weight(abc, s.metallic, s.f0_d, s.f90_d);
}

// Phong exponent matching GGX alpha: s = max(2 / alpha^2 - 2, 0); per-band SH attenuation of the
// normalised Phong lobe h_l = exp(-l^2 / (2 s)) (Ramamoorthi & Hanrahan 2001); s = 0: band 0 only.
// h_2 = exp(-4 / 2s) = h_1^4: one exp, not two.
vec3 phong_sh_bands(float roughness)
{
    float a = ggx_alpha(roughness);
    float s = max(2.0 / (a * a) - 2.0, 0.0);
    float h1 = s > 0.0 ? exp(-0.5 / s) : 0.0;
    float h1_2 = h1 * h1;
    return vec3(1.0, h1, h1_2 * h1_2);
}

// Radiance prefiltered by that lobe around r: max(0, sum_l h_l L_lm Y_lm(r)).
vec3 sh_lobe_radiance(vec3 L[9], vec3 r, float roughness)
{
    return max(sh_eval(L, r, phong_sh_bands(roughness)), vec3(0.0));
}

vec3 shade_flat(Surface s, vec3 irradiance, sampler2D lut)
{
    vec3 abc = ambient_terms(s, lut);
    return (diffuse_ambient_weight(s, abc) * s.albedo + specular_ambient(s, abc)) / PI * irradiance;
}

// Diffuse irradiance at n and the specular lobe around r = reflect(-v, n) in one pass (sh_eval2).
vec3 shade_sh(Surface s, vec3 L[9], sampler2D lut)
{
    vec3 e, lobe;
    sh_eval2(L, s.n, SH_A_HAT, reflect(-s.v, s.n), phong_sh_bands(s.roughness), e, lobe);
    vec3 abc = ambient_terms(s, lut);
    return diffuse_ambient_weight(s, abc) * s.albedo / PI * max(e, vec3(0.0)) + specular_ambient(s, abc) * max(lobe, vec3(0.0));
}

vec3 shade_dominant(Surface s, vec3 irradiance, vec3 d)
{
    float wrap = (0.5 + 0.5 * dot(s.n, d)) / max(0.5 + 0.5 * dot(s.n0, d), DOMINANT_MIN_WRAP);
    vec3 spec = irradiance / max(dot(s.n0, d), DOMINANT_MIN_NDOTL) * specular_light(s, d);
    return diffuse_light_weight(s, d) * s.albedo / PI * irradiance * wrap + spec;
}

// The ad pair's two parts, which the occluder passes dim separately (the ambient part by the
// occluders' share of the hemisphere, the directional part by their share of the cone around d):
// ambient = W_amb albedo a + a S(v), directional = W(d) albedo / pi c max(0, n.d) + c spec(d);
// shade_ad = their sum.
void ad_parts(Surface s, vec3 ambient, vec3 directional, vec3 d, sampler2D lut, out vec3 lit_ambient,
              out vec3 lit_directional)
{
    vec3 abc = ambient_terms(s, lut);
    lit_ambient = (diffuse_ambient_weight(s, abc) * s.albedo + specular_ambient(s, abc)) * ambient;
    lit_directional = diffuse_light_weight(s, d) * s.albedo / PI * directional * max(dot(s.n, d), 0.0)
                      + directional * specular_light(s, d);
}

// The sun layer: radiance from a delta light of irradiance E (normal incidence) along l, before
// the mask: (W(l) albedo / pi max(0, n.l) + spec(l)) E (twin viewer/shading.py shade_sun).
vec3 sun_light(Surface s, vec3 l, vec3 irradiance)
{
    return (diffuse_light_weight(s, l) * s.albedo / PI * max(dot(s.n, l), 0.0) + specular_light(s, l)) * irradiance;
}

vec3 shade_ad(Surface s, vec3 ambient, vec3 directional, vec3 d, sampler2D lut)
{
    vec3 lit_ambient, lit_directional;
    ad_parts(s, ambient, directional, d, lut, lit_ambient, lit_directional);
    return lit_ambient + lit_directional;
}

#endif
