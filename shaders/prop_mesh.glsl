#version 330 core
// Dynamic rigid props drawn as geometry: the prop's mesh (prop frame, scale baked in) placed by
// its rigid transform, lit diffusely by the bake's SH probe grid like the characters
// (shaders/characters.glsl): radiance = albedo / pi max(0, E(n)).
#include "include/common.glsl"

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
uniform mat4 u_model;   // prop frame -> world, rigid

in vec3 in_position;
in vec3 in_normal;
in vec3 in_albedo;

out vec3 v_position;
out vec3 v_normal;
out vec3 v_albedo;

void main()
{
    vec4 p = u_model * vec4(in_position, 1.0);
    v_position = p.xyz;
    v_normal = mat3(u_model) * in_normal;
    v_albedo = in_albedo;
    gl_Position = u_view_proj * p;
}

#elif defined FRAGMENT_SHADER
#include "include/probes.glsl"

uniform sampler3D u_probes;
uniform ProbeGrid u_grid;
uniform vec3 u_sun_direction;   // the sun layer (viewer/passes/characters.py probe_setup)
uniform vec3 u_sun_irradiance;  // 0 without it

in vec3 v_position;
in vec3 v_normal;
in vec3 v_albedo;

out vec4 f_radiance;

void main()
{
    f_radiance = vec4(probe_diffuse(u_probes, u_grid, v_position, v_normal, v_albedo, u_sun_direction, u_sun_irradiance), 1.0);
}

#endif
