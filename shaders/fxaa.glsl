#version 330 core
// Post-process antialiasing on the tonemapped frame: FXAA after Lottes 2009 ("FXAA", NVIDIA white
// paper), its compact "console" form (the geeks3d / glsl-fxaa transcription): the luma of the four
// diagonal neighbours gives the edge's direction; two and four taps along it are averaged, and the
// four-tap blend is kept unless its luma leaves the neighbourhood's range. A flat neighbourhood
// gives dir = 0, so flat areas come out unchanged.
#include "include/common.glsl"

#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }

#elif defined FRAGMENT_SHADER
uniform sampler2D u_ldr;  // RGBA8 sRGB-encoded, LINEAR filtering, clamped

const float REDUCE_MIN = 1.0 / 128.0;
const float REDUCE_MUL = 1.0 / 8.0;
const float SPAN_MAX = 8.0;  // pixels along the edge at most
const vec3 LUMA = vec3(0.299, 0.587, 0.114);

out vec4 f_color;

void main()
{
    vec2 inv = 1.0 / vec2(textureSize(u_ldr, 0));
    vec2 p = gl_FragCoord.xy * inv;
    vec3 nw = texture(u_ldr, p + vec2(-1.0, -1.0) * inv).rgb;
    vec3 ne = texture(u_ldr, p + vec2(1.0, -1.0) * inv).rgb;
    vec3 sw = texture(u_ldr, p + vec2(-1.0, 1.0) * inv).rgb;
    vec3 se = texture(u_ldr, p + vec2(1.0, 1.0) * inv).rgb;
    vec3 m = texture(u_ldr, p).rgb;
    float l_nw = dot(nw, LUMA), l_ne = dot(ne, LUMA), l_sw = dot(sw, LUMA), l_se = dot(se, LUMA);
    float l_m = dot(m, LUMA);
    float l_min = min(l_m, min(min(l_nw, l_ne), min(l_sw, l_se)));
    float l_max = max(l_m, max(max(l_nw, l_ne), max(l_sw, l_se)));
    vec2 dir = vec2(-((l_nw + l_ne) - (l_sw + l_se)), (l_nw + l_sw) - (l_ne + l_se));
    float reduce = max((l_nw + l_ne + l_sw + l_se) * 0.25 * REDUCE_MUL, REDUCE_MIN);
    float rcp_min = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * rcp_min, vec2(-SPAN_MAX), vec2(SPAN_MAX)) * inv;
    vec3 a = 0.5 * (texture(u_ldr, p + dir * (1.0 / 3.0 - 0.5)).rgb + texture(u_ldr, p + dir * (2.0 / 3.0 - 0.5)).rgb);
    vec3 b = 0.5 * a + 0.25 * (texture(u_ldr, p - 0.5 * dir).rgb + texture(u_ldr, p + 0.5 * dir).rgb);
    float l_b = dot(b, LUMA);
    f_color = vec4((l_b < l_min || l_b > l_max) ? a : b, 1.0);
}
#endif
