#version 330 core
// Debug view: the occluder visibility target (r ambient, g directional, b sun visibility), one
// low-resolution texel per u_scale x u_scale block of pixels, written over the radiance target as a
// display colour (TonemapPass.raw). White: nothing occludes; where the scene has no sun layer b stays 1.
#include "include/common.glsl"

#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }

#elif defined FRAGMENT_SHADER
uniform sampler2D u_visibility;
uniform int u_scale;
out vec4 f_radiance;

void main()
{
    f_radiance = vec4(texelFetch(u_visibility, ivec2(gl_FragCoord.xy) / u_scale, 0).rgb, 1.0);
}
#endif
