// The viewer's surface model: glTF 2.0 Appendix B with KHR_materials_specular. The numpy oracle is
// baker/brdf.py (the formulas transcribed in its docstring): specular_brdf = Vis D (GGX D with
// alpha = roughness^2, height-correlated Smith Vis), the dielectric layer weighted by
// F_d = mix(f0_d, f90_d, (1 - |v.h|)^5) with f0_d = min(0.04 specularColor, 1) specular and
// f90_d = specular, its diffuse base by 1 - max3(F_d), the metal by Schlick toward the base colour;
// material = mix(dielectric, metal, metallic). tests/test_shading.py renders these against it.
#ifndef BRDF_GLSL
#define BRDF_GLSL

#include "common.glsl"

const float MIN_ROUGHNESS = 0.045;  // baker.brdf.MIN_ROUGHNESS
const float DIELECTRIC_F0 = 0.04;   // baker.brdf.DIELECTRIC_F0: fresnel_mix's f0 for ior 1.5

float ggx_alpha(float roughness)
{
    float r = max(roughness, MIN_ROUGHNESS);
    return r * r;
}

// D(h) = a^2 / (pi ((n.h)^2 (a^2 - 1) + 1)^2), written with 1 - (n.h)^2 = |n x h|^2: the
// subtraction 1 - (n.h)^2 loses every digit in float32 near the peak of a sharp lobe (Filament).
float ggx_d(vec3 n, vec3 h, float a)
{
    vec3 nxh = cross(n, h);
    float nh = max(dot(n, h), 0.0);
    float t = nh * nh * a * a + dot(nxh, nxh);
    return a * a / (PI * t * t);
}

// Vis = 1 / (2 (|n.v| sqrt(a^2 + (1 - a^2) (n.l)^2) + |n.l| sqrt(a^2 + (1 - a^2) (n.v)^2))).
float smith_vis(float nl, float nv, float a)
{
    nl = abs(nl);
    nv = abs(nv);
    float a2 = a * a;
    float den = nv * sqrt(a2 + (1.0 - a2) * nl * nl) + nl * sqrt(a2 + (1.0 - a2) * nv * nv);
    return 0.5 / max(den, 1e-16);
}

// fresnel_w = (1 - |v.h|)^5
float fresnel_w(float vh)
{
    float k = 1.0 - min(abs(vh), 1.0);
    float k2 = k * k;
    return k2 * k2 * k;
}

float max3(vec3 c)
{
    return max(c.r, max(c.g, c.b));
}

// KHR_materials_specular: dielectric_f0 = min(0.04 specularColor, 1) specular (f90 = specular).
vec3 dielectric_f0(float specular_factor, vec3 specular_color)
{
    return min(DIELECTRIC_F0 * specular_color, vec3(1.0)) * specular_factor;
}

// The specular layer's Fresnel: mix(F_d, Schlick toward the albedo, metallic).
vec3 fresnel(float vh, float metallic, vec3 albedo, vec3 f0_d, float f90_d)
{
    float w = fresnel_w(vh);
    return mix(f0_d + (f90_d - f0_d) * w, albedo + (1.0 - albedo) * w, metallic);
}

// The diffuse base's weight (1 - metallic) (1 - max3(F_d)); max3(F_d) = max3(f0_d) (1 - w) + f90_d w.
float diffuse_weight(float vh, float metallic, vec3 f0_d, float f90_d)
{
    float f0 = max3(f0_d);
    return (1.0 - metallic) * (1.0 - (f0 + (f90_d - f0) * fresnel_w(vh)));
}

// Specular layer value (no cosine); 0 where l or v is below the surface. n, l, v unit.
vec3 brdf_specular(vec3 n, vec3 l, vec3 v, float roughness, float metallic, vec3 albedo, vec3 f0_d, float f90_d)
{
    float nl = dot(n, l);
    float nv = dot(n, v);
    if (nl <= 0.0 || nv <= 0.0) {
        return vec3(0.0);
    }
    vec3 hv = l + v;
    float len = length(hv);
    vec3 h = len > 1e-12 ? hv / len : n;
    float a = ggx_alpha(roughness);
    return ggx_d(n, h, a) * smith_vis(nl, nv, a) * fresnel(dot(v, h), metallic, albedo, f0_d, f90_d);
}

// The split-sum terms (A, B, C) from baker.brdf.specular_lut() uploaded as RGB32F (x = n.v,
// y = roughness, texel centres at (i + 0.5) / size, LINEAR + CLAMP_TO_EDGE).
vec3 split_sum_terms(sampler2D lut, float nv, float roughness)
{
    return texture(lut, vec2(nv, roughness)).rgb;
}

// Directional albedo of the specular layer, mix(f0_d A + f90_d B, albedo A + B, metallic).
vec3 specular_albedo(vec3 abc, float metallic, vec3 albedo, vec3 f0_d, float f90_d)
{
    return mix(f0_d * abc.x + f90_d * abc.y, albedo * abc.x + abc.y, metallic);
}

// The diffuse base's share of uniform light: (1 - metallic) (1 - max3(f0_d) (1 - C) - f90_d C).
float diffuse_albedo_weight(vec3 abc, float metallic, vec3 f0_d, float f90_d)
{
    return (1.0 - metallic) * (1.0 - max3(f0_d) * (1.0 - abc.z) - f90_d * abc.z);
}

#endif
