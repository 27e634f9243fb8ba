#version 330 core
// Occluder passes (the talk's §4): each occluder (a character's capsules, or one sphere or
// capsule) is one instance of the box that bounds its primitives' influence, drawn back faces
// only with no depth test (so the camera may stand inside it). Each covered pixel multiplies the
// visibility target by the product over the occluder's primitives of (1 - fade x ambient
// occlusion, 1 - fade x directional occlusion) at the G-buffer point under it: ambient by the
// capsule's share of the cosine-weighted hemisphere (the line model), directional by its share of
// the light cone around d (one sphere at the segment point closest to the light's ray); with the
// sun layer on (u_sun.w > 0) also the sun visibility, by the same test with the cone around the
// sun (half-angle u_sun.w), into the target's third channel.
// Formulas: include/occlusion.glsl, twin baker/occlusion.py.
#include "include/common.glsl"

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;

in vec3 in_corner;     // unit cube corner in [-1, 1]^3, counter-clockwise outward faces
in vec4 i_box_min;     // per instance: the influence box's lower corner, first primitive
in vec4 i_box_max;     // upper corner, primitive count

flat out ivec2 v_prims;  // first primitive (in this draw's u_prims), count

void main()
{
    vec3 p = mix(i_box_min.xyz, i_box_max.xyz, 0.5 * in_corner + 0.5);
    gl_Position = u_view_proj * vec4(p, 1.0);
    gl_Position.z = min(gl_Position.z, gl_Position.w);  // never clipped by the far plane
    v_prims = ivec2(i_box_min.w, i_box_max.w);
}

#elif defined FRAGMENT_SHADER
#include "include/occlusion.glsl"
#include "include/gbuffer.glsl"

uniform sampler2D u_depth;      // the G-buffer pass's depth
uniform sampler2D u_normal;     // n (normal-mapped), w = 1 on geometry
uniform sampler2D u_direction;  // direction of the directional part
#define MAX_PRIMS 512          // primitives per draw (viewer/passes/occluders.py batches larger sets)
uniform vec4 u_prims[3 * MAX_PRIMS];  // per primitive: (a, r), (b, influence), (cone, cos, sin, 0)
uniform vec3 u_eye;             // camera position
uniform mat3 u_ray_basis;       // ndc (x, y, 1) -> view ray with a unit forward component (viewer/camera.py)
uniform float u_near;
uniform float u_far;
uniform vec2 u_size;            // the frame's (G-buffer's) size in pixels
uniform int u_scale;            // the visibility target is 1/u_scale of it: one G-buffer texel per block
uniform int u_method;           // cap intersection: OCC_EXACT (Mazonka) or OCC_APPROX (Oat & Sander)
uniform vec4 u_light;           // w = 1: this world direction is the light cone's axis ([shadows] light = "sun")
uniform vec4 u_sun;             // the sun layer: xyz towards the sun, w its cone's half-angle (rad); w <= 0: off

// the exact early-out of capsule_directional_visibility: the cone (axis d, cos/sin of its
// half-angle) misses the capsule's bounding sphere, or the sphere at the segment point closest to
// the ray (angle >= cone + half-angle, by cosines)
bool cone_misses(vec3 p, vec3 d, vec3 a, vec3 b, float r, float cos_c, float sin_c)
{
    vec3 m = 0.5 * (a + b) - p;
    float rb = r + 0.5 * distance(a, b);
    float dm = length(m);
    if (dm > rb) {
        float s = rb / dm;
        if (dot(d, m) < dm * (cos_c * sqrt(1.0 - s * s) - sin_c * s))
            return true;
    }
    vec3 v = closest_point_segment_ray(p, d, a, b) - p;
    float dist = length(v);
    if (dist > r) {
        float s = r / dist;
        if (dot(d, v) < dist * (cos_c * sqrt(1.0 - s * s) - sin_c * s))
            return true;
    }
    return false;
}

flat in ivec2 v_prims;

out vec4 f_visibility;

void main()
{
    ivec2 px = min(ivec2(gl_FragCoord.xy) * u_scale, ivec2(u_size) - 1);  // the block's first texel
    float depth = texelFetch(u_depth, px, 0).r;
    if (depth >= 1.0)
        discard;  // sky
    vec3 p = gbuffer_position(depth, px, u_size, u_eye, u_ray_basis, u_near, u_far);
    vec3 n = texelFetch(u_normal, px, 0).xyz;
    vec3 d = u_light.w > 0.5 ? u_light.xyz : texelFetch(u_direction, px, 0).xyz;
    float ambient = 1.0, directional = 1.0, sun = 1.0;
    float cos_sun = cos(u_sun.w), sin_sun = sin(u_sun.w);
    for (int i = v_prims.x; i < v_prims.x + v_prims.y; ++i) {
        vec4 t0 = u_prims[3 * i], t1 = u_prims[3 * i + 1], t2 = u_prims[3 * i + 2];
        vec3 a = t0.xyz, b = t1.xyz;
        float r = t0.w, reach = t1.w;
        float seg = distance(p, closest_point_segment(p, a, b));
        float fade = 1.0 - occ_smoothstep(FADE_START * reach, reach, seg);  // capsule_influence_fade
        if (reach <= 0.0 || fade <= 0.0)
            continue;  // outside this primitive's influence: x 1
        // the ambient part fades out within AMBIENT_REACH radii (its occlusion is below 1/64
        // there), the directional part over the whole influence
        float reach_ambient = min(reach, AMBIENT_REACH * r);
        float fade_ambient = 1.0 - occ_smoothstep(FADE_START * reach_ambient, reach_ambient, seg);
        if (fade_ambient > 0.0)
            ambient *= faded_visibility(1.0 - capsule_ao(p, n, a, b, r, CAPSULE_LINE), fade_ambient);
        if (!cone_misses(p, d, a, b, r, t2.y, t2.z))
            directional *= faded_visibility(capsule_directional_visibility(p, d, a, b, r, t2.x, u_method), fade);
        if (u_sun.w > 0.0 && !cone_misses(p, u_sun.xyz, a, b, r, cos_sun, sin_sun))
            sun *= faded_visibility(capsule_directional_visibility(p, u_sun.xyz, a, b, r, u_sun.w, u_method), fade);
    }
    f_visibility = vec4(clamp(ambient, 0.0, 1.0), clamp(directional, 0.0, 1.0), clamp(sun, 0.0, 1.0), 1.0);
}

#endif
