#version 330 core
// Linear radiance target -> display: exposure, ACES (Narkowicz), sRGB, quantised to 8 bits.
#include "include/common.glsl"

#if defined VERTEX_SHADER

void main()
{
    gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0);
}

#elif defined FRAGMENT_SHADER
#include "include/tonemap.glsl"

uniform sampler2D u_radiance;  // same size as the output: one texel per pixel
uniform float u_exposure;
uniform bool u_raw = false;  // debug views: the target holds display colours, shown as they are

out vec4 f_color;

void main()
{
    vec3 radiance = texelFetch(u_radiance, ivec2(gl_FragCoord.xy), 0).rgb;
    f_color = vec4(u_raw ? clamp(radiance, 0.0, 1.0) : tonemap(radiance, u_exposure), 1.0);
}

#endif
