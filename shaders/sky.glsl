#version 330 core
// Background: the sky radiance of rays that hit nothing, drawn at the far plane so only pixels
// the geometry left at the cleared depth receive it. Sky model as baker/scene.py Sky.radiance.
#include "include/common.glsl"

#if defined VERTEX_SHADER

out vec2 v_ndc;

void main()
{
    v_ndc = fullscreen_position(gl_VertexID);
    gl_Position = vec4(v_ndc, 1.0, 1.0);
}

#elif defined FRAGMENT_SHADER

// Columns: right * tan(fov_x / 2), up * tan(fov_y / 2), forward; ray = basis * (ndc, 1).
uniform mat3 u_ray_basis;
uniform vec3 u_sky_zenith;
uniform vec3 u_sky_horizon;

in vec2 v_ndc;

out vec4 f_radiance;

void main()
{
    vec3 dir = normalize(u_ray_basis * vec3(v_ndc, 1.0));
    vec3 sky = u_sky_horizon + (u_sky_zenith - u_sky_horizon) * clamp(dir.y, 0.0, 1.0);
    f_radiance = vec4(sky, 1.0);
}

#endif
