#version 330 core
// Prop occluder pass (the talk's rigid objects; Kontkanen & Laine 2005): each prop is one draw of
// its occlusion grid's box, placed by the prop's rigid transform, back faces only with no depth
// test (the camera may stand inside it). Each covered pixel moves its G-buffer point, normal and
// light direction into the prop frame (p' = R^T (p - t)), reads the baked cone there (trilinear:
// xyz = mean hidden direction x fraction, w = hidden fraction f; axis = normalize(xyz), cos of
// the half-angle 1 - 2 f) and multiplies the visibility target by
//   ambient:     1 - fade x cone_ao(n', axis, cos)   (cosine-weighted sky share of the cone)
//   directional: 1 - fade x (1 - cone_directional_visibility(d', axis, cos, light cone))
//   sun:         the same with the cone around the sun (the sun layer, u_sun.w > 0; else 1)
// fade: the influence fade of the spheres, from the distance to the prop's box (0 at the margin).
// A point inside the prop (occupancy > 0.5, trilinear) is fully occluded.
// Numpy twin: baker/props.py sample + cone_of, baker/occlusion.py cone_ao,
// cone_directional_visibility, box_distance, influence fade.
#include "include/common.glsl"

#if defined VERTEX_SHADER
uniform mat4 u_view_proj;
uniform mat4 u_model;   // prop frame -> world, rigid
uniform vec3 u_lo;      // the grid's box, prop frame
uniform vec3 u_hi;

in vec3 in_corner;      // unit cube corner in [-1, 1]^3, counter-clockwise outward faces

void main()
{
    vec3 p = mix(u_lo, u_hi, 0.5 * in_corner + 0.5);
    gl_Position = u_view_proj * (u_model * vec4(p, 1.0));
    gl_Position.z = min(gl_Position.z, gl_Position.w);  // never clipped by the far plane
}

#elif defined FRAGMENT_SHADER
#include "include/occlusion.glsl"
#include "include/gbuffer.glsl"

uniform sampler2D u_depth;      // the G-buffer pass's depth
uniform sampler2D u_normal;     // n (normal-mapped), w = 1 on geometry
uniform sampler2D u_direction;  // direction of the directional part
uniform sampler3D u_cone;       // RGBA16F (nx, ny, nz), LINEAR, clamped
uniform sampler3D u_inside;     // R8 occupancy, LINEAR, clamped
uniform mat3 u_to_prop;         // R^T: world directions -> prop frame
uniform vec3 u_translation;     // t: the prop frame's origin in the world
uniform vec3 u_origin;          // the first cell centre, prop frame
uniform float u_spacing;        // metres per cell
uniform vec3 u_cells;           // (nx, ny, nz)
uniform vec3 u_box_lo;          // the mesh's bounds, prop frame
uniform vec3 u_box_hi;
uniform float u_influence;      // metres from the box at which the occlusion has faded to 0
uniform float u_light_cone;     // light-cone half-angle, radians
uniform vec3 u_eye;
uniform mat3 u_ray_basis;
uniform float u_near;
uniform float u_far;
uniform vec2 u_size;            // the G-buffer's size
uniform int u_scale;            // the visibility target is 1/u_scale of it
uniform int u_method;           // OCC_EXACT or OCC_APPROX
uniform vec4 u_light;           // w = 1: this world direction is the light cone's axis ([shadows] light = "sun")
uniform vec4 u_sun;             // the sun layer: xyz towards the sun, w its cone's half-angle (rad); w <= 0: off

out vec4 f_visibility;

void main()
{
    ivec2 px = min(ivec2(gl_FragCoord.xy) * u_scale, ivec2(u_size) - 1);
    float depth = texelFetch(u_depth, px, 0).r;
    if (depth >= 1.0)
        discard;  // sky
    vec3 q = u_to_prop * (gbuffer_position(depth, px, u_size, u_eye, u_ray_basis, u_near, u_far) - u_translation);
    float fade = 1.0 - occ_smoothstep(FADE_START * u_influence, u_influence, box_distance(q, u_box_lo, u_box_hi));
    if (fade <= 0.0)
        discard;  // x 1
    vec3 uvw = ((q - u_origin) / u_spacing + 0.5) / u_cells;
    if (texture(u_inside, uvw).r > 0.5) {
        f_visibility = vec4(0.0, 0.0, 0.0, 1.0);
        return;
    }
    vec4 c = texture(u_cone, uvw);
    float len = length(c.xyz);
    if (c.w <= 0.0 || len <= 1e-6)
        discard;  // nothing hidden here
    vec3 axis = c.xyz / len;
    float cos_ap = clamp(1.0 - 2.0 * c.w, -1.0, 1.0);
    vec3 n = u_to_prop * texelFetch(u_normal, px, 0).xyz;
    vec3 d = u_to_prop * (u_light.w > 0.5 ? u_light.xyz : texelFetch(u_direction, px, 0).xyz);
    float ambient = faded_visibility(1.0 - cone_ao(n, axis, cos_ap), fade);
    float directional = faded_visibility(cone_directional_visibility(d, axis, cos_ap, u_light_cone, u_method), fade);
    float sun = 1.0;
    if (u_sun.w > 0.0)
        sun = faded_visibility(cone_directional_visibility(u_to_prop * u_sun.xyz, axis, cos_ap, u_sun.w, u_method), fade);
    f_visibility = vec4(clamp(ambient, 0.0, 1.0), clamp(directional, 0.0, 1.0), clamp(sun, 0.0, 1.0), 1.0);
}

#endif
