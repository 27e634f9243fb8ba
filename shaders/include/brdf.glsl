// The viewer's surface model: Lambert diffuse + GGX specular. The numpy twin is baker/brdf.py
// (same formulas, sources there: GGX D with alpha = roughness^2, separable Smith G1, and
// F = mix(specular_factor x exact dielectric Fresnel of IOR 1.5, Schlick toward the albedo,
// metallic), specular_factor being KHR_materials_specular's, which leaves metals alone);
// tests/test_shading.py renders these against it.
#ifndef BRDF_GLSL
#define BRDF_GLSL

#include "common.glsl"

const float MIN_ROUGHNESS = 0.045;  // baker.brdf.MIN_ROUGHNESS
const float DIELECTRIC_IOR = 1.5;  // baker.brdf.DIELECTRIC_IOR (glTF's; F0 = 0.04)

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

float smith_g1(float nx, float a)
{
    nx = max(nx, 1e-8);
    float a2 = a * a;
    return 2.0 * nx / (nx + sqrt(a2 + (1.0 - a2) * nx * nx));
}

vec3 fresnel_schlick(float vh, vec3 f0)
{
    float k = 1.0 - clamp(vh, 0.0, 1.0);
    float k2 = k * k;
    return f0 + (1.0 - f0) * (k2 * k2 * k);
}

// Unpolarised Fresnel reflectance, air -> dielectric of index eta > 1 (baker.brdf.fresnel_dielectric):
// g = sqrt(eta^2 - 1 + c^2), F = 1/2 ((g - c) / (g + c))^2 (1 + ((c (g + c) - 1) / (c (g - c) + 1))^2).
float fresnel_dielectric(float c, float eta)
{
    c = clamp(c, 0.0, 1.0);
    float g = sqrt(eta * eta - 1.0 + c * c);
    float s = (g - c) / (g + c);
    float p = (c * (g + c) - 1.0) / (c * (g - c) + 1.0);
    return 0.5 * s * s * (1.0 + p * p);
}

// The specular Fresnel: dielectrics exact (x specular_factor), metals Schlick toward the base colour.
vec3 fresnel(float vh, float metallic, vec3 albedo, float specular_factor)
{
    return mix(vec3(specular_factor * fresnel_dielectric(vh, DIELECTRIC_IOR)), fresnel_schlick(vh, albedo), metallic);
}

// Specular BRDF value (no cosine); 0 where l or v is below the surface. n, l, v unit.
vec3 brdf_specular(vec3 n, vec3 l, vec3 v, float roughness, float metallic, vec3 albedo, float specular_factor)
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
    float g = smith_g1(nl, a) * smith_g1(nv, a);
    return ggx_d(n, h, a) * g / (4.0 * nl * nv) * fresnel(dot(v, h), metallic, albedo, specular_factor);
}

// Directional albedo of the specular lobe, (1 - metallic) specular_factor D + metallic (albedo A + B), from
// baker.brdf.specular_lut() uploaded as RGB32F (A, B, D) (x = n.v, y = roughness, texel centres at
// (i + 0.5) / size, LINEAR + CLAMP_TO_EDGE).
vec3 specular_albedo(sampler2D lut, float nv, float roughness, float metallic, vec3 albedo, float specular_factor)
{
    vec3 abd = texture(lut, vec2(nv, roughness)).rgb;
    return mix(vec3(specular_factor * abd.z), albedo * abd.x + abd.y, metallic);
}

#endif
