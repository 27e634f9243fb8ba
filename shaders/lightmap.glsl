#version 330 core
// Lightmap lighting: linear radiance = base colour / pi * E(n) + emission, E from the SH L2
// lightmap at the interpolated vertex normal. Writes the RGBA32F linear target (no exposure).
#include "include/common.glsl"

#if defined VERTEX_SHADER

uniform mat4 u_view_proj;

in vec3 in_position;  // world space: the scene loader has applied the node transforms
in vec3 in_normal;
in vec2 in_texcoord_0;
in vec2 in_texcoord_1;  // lightmap UV, v up

out vec3 v_normal;
out vec2 v_uv0;
out vec2 v_uv1;

void main()
{
    v_normal = in_normal;
    v_uv0 = in_texcoord_0;
    v_uv1 = in_texcoord_1;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER
#include "include/sh.glsl"

uniform sampler2DArray u_lightmap;
uniform sampler2D u_base_color_texture;  // linear; a 1x1 white texture when the material has none
uniform vec3 u_base_color;               // glTF baseColorFactor (linear)
uniform vec3 u_emission;                 // radiance

in vec3 v_normal;
in vec2 v_uv0;
in vec2 v_uv1;

out vec4 f_radiance;

void main()
{
    vec3 n = normalize(v_normal);
    vec3 albedo = u_base_color * texture(u_base_color_texture, v_uv0).rgb;
    // Clamp the L2 ringing: negative irradiance would be negative radiance on screen.
    vec3 irradiance = max(sh_irradiance_lightmap(u_lightmap, v_uv1, n), vec3(0.0));
    f_radiance = vec4(albedo / PI * irradiance + u_emission, 1.0);
}

#endif
