#version 330 core
// Depth-only pre-pass of the lightmap pass: lays down the nearest depth so the (expensive)
// lighting shader then runs once per pixel (depth test EQUAL), not once per overlapping surface.
// With ALPHA_TEST (MASK and BLEND materials only) it discards the material's holes
// (include/alpha.glsl), so the lighting pass, which only shades the depths laid down here, draws
// what is behind them; without it there is no fragment work at all.
#if defined VERTEX_SHADER
invariant gl_Position;  // the depth pre-pass and the lighting pass must agree bit for bit
uniform mat4 u_view_proj;
in vec3 in_position;
#if defined ALPHA_TEST
in vec2 in_texcoord_0;
in vec4 in_color_0;
out vec2 v_uv0;
out float v_alpha;
#endif
void main()
{
#if defined ALPHA_TEST
    v_uv0 = in_texcoord_0;
    v_alpha = in_color_0.a;
#endif
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}
#elif defined FRAGMENT_SHADER
#if defined ALPHA_TEST
#include "include/alpha.glsl"
uniform sampler2D u_base_color_texture;  // alpha = the base colour texture's (viewer/resources.py)
uniform float u_alpha;                   // baseColorFactor[3]
uniform float u_alpha_cutoff;            // glTF alphaCutoff (MASK)
uniform float u_alpha_dither;            // 1 for BLEND (screen door), 0 for MASK
in vec2 v_uv0;
in float v_alpha;                        // COLOR_0.a
#endif
void main()
{
#if defined ALPHA_TEST
    if (alpha_hole(u_alpha * texture(u_base_color_texture, v_uv0).a * v_alpha, u_alpha_cutoff, u_alpha_dither,
                   gl_FragCoord.xy))
        discard;
#endif
}
#endif
