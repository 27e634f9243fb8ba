// The bake's SH probe grid (baker/probes.py ProbeGrid) as one 3D texture: (nx, ny, 7 nz) RGBA,
// the 7 packed SH layers (include/sh.glsl sh_unpack) stacked along z. Trilinear between probes,
// clamped to the outermost ones, never across a layer; numpy twin ProbeGrid.sample / irradiance.
#ifndef PROBES_GLSL
#define PROBES_GLSL

#include "sh.glsl"

struct ProbeGrid {
    vec3 origin;   // world position of probe (0, 0, 0)
    vec3 spacing;  // metres between probes
    ivec3 count;   // (nx, ny, nz)
};

void probe_coeffs(sampler3D probes, ProbeGrid g, vec3 p, out vec3 L[9])
{
    vec3 cells = vec3(g.count);
    vec3 t = clamp((p - g.origin) / g.spacing + 0.5, vec3(0.5), cells - 0.5);
    vec4 layer[SH_LAYERS];
    for (int k = 0; k < SH_LAYERS; ++k)
        layer[k] = texture(probes, vec3(t.xy / cells.xy, (t.z + float(k) * cells.z) / (cells.z * float(SH_LAYERS))));
    sh_unpack(layer, L);
}

// Irradiance E(n) at p from the trilinear SH (not clamped: callers clamp).
vec3 probe_irradiance(sampler3D probes, ProbeGrid g, vec3 p, vec3 n)
{
    vec3 L[9];
    probe_coeffs(probes, g, p, L);
    return sh_irradiance(L, n);
}

// The sun layer: the sun's visibility at p, trilinear, from the 28th slot the SH leaves free
// (viewer/passes/characters.py probe_texture).
float probe_sun_visibility(sampler3D probes, ProbeGrid g, vec3 p)
{
    vec3 cells = vec3(g.count);
    vec3 t = clamp((p - g.origin) / g.spacing + 0.5, vec3(0.5), cells - 0.5);
    float k = float(SH_LAYERS - 1);
    return clamp(texture(probes, vec3(t.xy / cells.xy, (t.z + k * cells.z) / (cells.z * float(SH_LAYERS)))).a, 0.0, 1.0);
}

// Lambertian radiance of a dynamic object's surface (characters, props): albedo / pi max(0, E(n)),
// + with the sun layer (sun_irradiance > 0) albedo / pi E_sun max(0, n.l) times the sun's
// visibility at p from the probes (the grid then holds the SH without the sun).
vec3 probe_diffuse(sampler3D probes, ProbeGrid g, vec3 p, vec3 normal, vec3 albedo, vec3 sun_direction,
                   vec3 sun_irradiance)
{
    vec3 n = normalize(normal);
    vec3 e = max(probe_irradiance(probes, g, p, n), vec3(0.0));
    if (max(sun_irradiance.r, max(sun_irradiance.g, sun_irradiance.b)) > 0.0)
        e += sun_irradiance * (max(dot(n, sun_direction), 0.0) * probe_sun_visibility(probes, g, p));
    return albedo / PI * e;
}

#endif
