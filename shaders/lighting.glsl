#version 330 core
// Deferred lighting: radiance += ambient part * ambient visibility + directional part *
// directional visibility (additive blending onto the emission the G-buffer pass wrote); with
// UPSAMPLE the visibility target is 1/u_scale of the frame and is upsampled (joint bilateral).
#include "include/common.glsl"

#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }

#elif defined FRAGMENT_SHADER
uniform sampler2D u_ambient;
uniform sampler2D u_directional;
uniform sampler2D u_visibility;  // r: ambient, g: directional, b: sun visibility
#if defined SUN_LAYER
uniform sampler2D u_direction;   // its alpha: the sun layer's blue (red, green: u_ambient's, u_directional's)
#endif

out vec4 f_radiance;

#if defined UPSAMPLE
uniform sampler2D u_depth;       // the G-buffer pass's depth (the upsample's edge stop)
uniform int u_scale;             // the visibility target is 1/u_scale of the frame
uniform float u_near;
uniform float u_far;

const float DEPTH_SIGMA = 0.02;  // relative depth difference at which a low-res sample's weight falls to 1/e

float view_depth(ivec2 px)
{
    return u_near * u_far / (u_near + (1.0 - texelFetch(u_depth, px, 0).r) * (u_far - u_near));
}

// Joint bilateral upsample: the 2 x 2 low-res samples around the pixel, weighted bilinearly and by
// how close the depth of each sample's G-buffer texel (the first of its block, as the occluder
// pass evaluated it) is to the pixel's own (shadows do not bleed across depth edges); where none
// is close, the nearest in depth.
vec3 upsampled_visibility(ivec2 px)
{
    ivec2 low = textureSize(u_visibility, 0), full = textureSize(u_depth, 0);
    vec2 c = (vec2(px) + 0.5) / float(u_scale) - 0.5;
    ivec2 base = ivec2(floor(c));
    vec2 f = c - vec2(base);
    float z = view_depth(px);
    vec3 sum = vec3(0.0), nearest = vec3(1.0);
    float wsum = 0.0, best = 1e30;
    for (int k = 0; k < 4; ++k) {
        ivec2 o = ivec2(k & 1, k >> 1);
        ivec2 t = clamp(base + o, ivec2(0), low - 1);
        float dz = abs(view_depth(min(t * u_scale, full - 1)) - z) / z;
        vec3 v = texelFetch(u_visibility, t, 0).rgb;
        float wb = (o.x == 1 ? f.x : 1.0 - f.x) * (o.y == 1 ? f.y : 1.0 - f.y);
        float w = wb * exp(-(dz / DEPTH_SIGMA) * (dz / DEPTH_SIGMA));
        sum += w * v;
        wsum += w;
        if (dz < best) {
            best = dz;
            nearest = v;
        }
    }
    return wsum > 1e-6 ? sum / wsum : nearest;
}
#endif

void main()
{
    ivec2 px = ivec2(gl_FragCoord.xy);
#if defined UPSAMPLE
    vec3 vis = upsampled_visibility(px);
#else
    vec3 vis = texelFetch(u_visibility, px, 0).rgb;
#endif
    vec4 ambient = texelFetch(u_ambient, px, 0), directional = texelFetch(u_directional, px, 0);
    vec3 radiance = ambient.rgb * vis.r + directional.rgb * vis.g;
#if defined SUN_LAYER
    radiance += vec3(ambient.a, directional.a, texelFetch(u_direction, px, 0).a) * vis.b;
#endif
    f_radiance = vec4(radiance, 0.0);
}

#endif
