#version 330 core
// Dynamic characters drawn as geometry: every capsule (segment a-b, radius r; a sphere when
// a = b) is one instance of a unit capsule mesh whose vertices sit on the hemisphere at a or at b
// (in_end) at a unit offset; lit diffusely by the bake's SH probe grid (they have no lightmap):
// radiance = albedo / pi max(0, E(n)), E from the grid's trilinear SH (numpy twin: the
// ProbeGrid's irradiance in baker/probes.py).
#include "include/common.glsl"

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;

in vec3 in_offset;   // unit offset in the capsule frame (u, v, w = axis)
in float in_end;     // 0: around a, 1: around b
in vec4 i_a_radius;  // per instance
in vec4 i_b_albedo;  // b, grey albedo

out vec3 v_position;
out vec3 v_normal;
flat out float v_albedo;

void main()
{
    vec3 a = i_a_radius.xyz, b = i_b_albedo.xyz;
    vec3 axis = b - a;
    float len = length(axis);
    vec3 w = len > 1e-6 ? axis / len : vec3(0.0, 1.0, 0.0);
    vec3 u = normalize(cross(w, abs(w.y) < 0.9 ? vec3(0.0, 1.0, 0.0) : vec3(1.0, 0.0, 0.0)));
    vec3 v = cross(w, u);
    vec3 n = u * in_offset.x + v * in_offset.y + w * in_offset.z;
    v_position = mix(a, b, in_end) + i_a_radius.w * n;
    v_normal = n;
    v_albedo = i_b_albedo.w;
    gl_Position = u_view_proj * vec4(v_position, 1.0);
}

#elif defined FRAGMENT_SHADER
#include "include/probes.glsl"

uniform sampler3D u_probes;  // include/probes.glsl
uniform ProbeGrid u_grid;
uniform vec3 u_sun_direction;   // the sun layer (viewer/passes/characters.py probe_setup)
uniform vec3 u_sun_irradiance;  // 0 without it

in vec3 v_position;
in vec3 v_normal;
flat in float v_albedo;

out vec4 f_radiance;

void main()
{
    f_radiance = vec4(probe_diffuse(u_probes, u_grid, v_position, v_normal, vec3(v_albedo), u_sun_direction, u_sun_irradiance), 1.0);
}

#endif
