#version 330 core
// Lightmap lighting: linear radiance = diffuse + specular + emission from the baked lightmaps,
// one program per shading mode (define MODE_FLAT, MODE_SH, MODE_DOMINANT or MODE_AD; the
// ad-unfiltered mode is MODE_AD bound to the unfiltered maps). Formulas: include/shading.glsl,
// twin viewer/shading.py. Writes the RGBA32F linear target (no exposure); with DEFERRED it is the
// G-buffer pass instead: emission into the radiance target, and the ambient and the directional
// part of the lighting, the normal-mapped normal and the direction the occluder passes need into
// their own targets (viewer/frame.py GBuffer), for the lighting pass to add up once dimmed.
// COLOR_0 (white where a mesh has none) multiplies the base colour. Back faces reach this shader
// only for double-sided materials (the pass culls the others): there the normal frame is flipped
// toward the viewer (n0, T and B, as the glTF sample viewer does). With ALPHA_TEST (MASK and
// BLEND materials drawn without the depth pre-pass) the material's holes are discarded
// (include/alpha.glsl); after the pre-pass the EQUAL depth test already leaves them out.
// With SUN_LAYER (docs/sun.md) the maps are the ones without the sun's direct light and the sun is
// shaded here per pixel times its baked mask (include/sun.glsl; SUN_DISTANCE picks the encoding);
// in the deferred path into the G-buffer's spare alpha channels (no extra target), for the
// lighting pass to dim by the occluders' cone around the sun.
// With PROBES (variant ad+probes, docs/reflections.md; MODE_AD only) the specular comes from the baked reflection
// probes (reflections.glsl: PROBE_COUNT of them, parallax-corrected, normalised to the pair's
// irradiance); the pair's own specular where no probe box reaches.
// With DEBUG_VIEW (walk's debug views, viewer/passes/debug.py) u_parts weighs the ambient part,
// the directional part and the sun layer, and u_debug replaces the lighting by a display colour
// (TonemapPass.raw shows it as it is): 1 the lightmap texel checker, 2 the dominant direction.
#include "include/common.glsl"

#if !defined MODE_FLAT && !defined MODE_SH && !defined MODE_DOMINANT && !defined MODE_AD
#error "lightmap.glsl needs one of MODE_FLAT, MODE_SH, MODE_DOMINANT, MODE_AD"
#endif
#if defined PROBES && !defined MODE_AD
#error "PROBES needs MODE_AD"
#endif

#if defined VERTEX_SHADER

invariant gl_Position;  // the depth pre-pass and the lighting pass must agree bit for bit
uniform mat4 u_view_proj;

in vec3 in_position;  // world space: the scene loader has applied the node transforms
in vec3 in_normal;
in vec4 in_tangent;   // xyz = dp/du, w = handedness: B = cross(N, T) w = dp/dv (baker/tangents.py)
in vec2 in_texcoord_0;
in vec2 in_texcoord_1;  // lightmap UV, v up
in vec4 in_color_0;     // glTF COLOR_0, linear RGBA (white when the mesh has none)

out vec3 v_position;
out vec3 v_normal;
out vec4 v_tangent;
out vec2 v_uv0;
out vec2 v_uv1;
out vec4 v_color;

void main()
{
    v_position = in_position;
    v_color = in_color_0;
    v_normal = in_normal;
    v_tangent = in_tangent;
    v_uv0 = in_texcoord_0;
    v_uv1 = in_texcoord_1;
    gl_Position = u_view_proj * vec4(in_position, 1.0);
}

#elif defined FRAGMENT_SHADER
#include "include/shading.glsl"
#if defined PROBES
#include "include/reflections.glsl"
#endif
#if defined ALPHA_TEST
#include "include/alpha.glsl"
uniform float u_alpha;         // baseColorFactor[3]
uniform float u_alpha_cutoff;  // glTF alphaCutoff (MASK)
uniform float u_alpha_dither;  // 1 for BLEND (screen door), 0 for MASK
#endif

uniform vec3 u_eye;                      // camera position, world space
uniform sampler2D u_base_color_texture;  // linear; a 1x1 white texture when the material has none
uniform vec3 u_base_color;               // glTF baseColorFactor (linear)
uniform vec3 u_emission;                 // radiance
uniform sampler2D u_metallic_roughness;  // (roughness, metallic) in RG; 1x1 white when none
uniform float u_roughness;               // glTF roughnessFactor
uniform float u_metallic;                // glTF metallicFactor
uniform float u_specular;                // KHR_materials_specular specularFactor (1 without it)
uniform vec3 u_specular_color;           // and its specularColorFactor, linear (white without it)
uniform sampler2D u_spec_lut;            // baker.brdf.specular_lut(): RGB32F (A, B, D)
#if !defined MODE_FLAT
uniform sampler2D u_normal_texture;      // tangent space in [0, 1]; 1x1 (0.5, 0.5, 1) when none
uniform float u_normal_scale;            // glTF normalTexture.scale
#endif

#if defined SUN_LAYER
#include "include/sun.glsl"
uniform sampler2D u_sun_mask;            // baker/sunmask.py, in the encoding SUN_DISTANCE picks
uniform vec3 u_sun_direction;            // unit, towards the sun
uniform vec3 u_sun_irradiance;           // on a surface facing the sun
#endif

#if defined DEBUG_VIEW
uniform vec3 u_parts = vec3(1.0);  // weights of the ambient part, the directional part, the sun layer
uniform int u_debug = 0;           // 0 lighting, 1 texel checker, 2 dominant direction as colour
uniform vec2 u_lightmap_size;      // atlas texels (W, H)
#endif

#if defined MODE_FLAT
uniform sampler2D u_irradiance;
#elif defined MODE_SH
uniform sampler2DArray u_lightmap;  // the SH packed into 7 RGBA layers (include/sh.glsl)
#elif defined MODE_DOMINANT
uniform sampler2D u_irradiance;
uniform sampler2D u_direction;
#elif defined MODE_AD
uniform sampler2D u_ambient;
uniform sampler2D u_directional;
uniform sampler2D u_direction;
#endif

in vec3 v_position;
in vec3 v_normal;
in vec4 v_tangent;
in vec2 v_uv0;
in vec2 v_uv1;
in vec4 v_color;

layout(location = 0) out vec4 f_radiance;
#if defined DEFERRED
// the sun layer's masked radiance rides in the alpha channels nothing else reads (SUN_LAYER; else 1):
layout(location = 1) out vec4 f_ambient;    // ambient part, sun.r
layout(location = 2) out vec4 f_directional;  // directional part, sun.g
layout(location = 3) out vec4 f_normal;     // n (normal-mapped), 1
layout(location = 4) out vec4 f_direction;  // the direction the directional part comes from, sun.b
#endif

void main()
{
    vec4 base = texture(u_base_color_texture, v_uv0);
#if defined ALPHA_TEST
    if (alpha_hole(u_alpha * base.a * v_color.a, u_alpha_cutoff, u_alpha_dither, gl_FragCoord.xy))
        discard;
#endif
    // -1 only on a double-sided material's back face: closed double-sided meshes and bakes made
    // before baker/sides.py split open ones into two one-sided sides with texels each
    float side = gl_FrontFacing ? 1.0 : -1.0;
    vec3 n0 = side * normalize(v_normal);
#if defined MODE_FLAT
    vec3 n = n0;  // a flat lightmap stores irradiance at the geometric normal only
#else
    // B = cross(n0, T) sign(w) flips with n0 and T only if w flips too: -v_tangent flips all three
    vec3 n = perturb_normal(n0, side * v_tangent, texture(u_normal_texture, v_uv0).rgb, u_normal_scale);
#endif
    vec3 v = normalize(u_eye - v_position);
    vec3 albedo = u_base_color * base.rgb * v_color.rgb;
    vec2 rm = texture(u_metallic_roughness, v_uv0).rg;
    Surface s = make_surface(n0, n, v, albedo, u_roughness * rm.x, u_metallic * rm.y, u_specular,
                             u_specular_color);
    // flat and sh are all ambient part, dominant all directional (viewer/shading.py)
    vec3 lit_ambient = vec3(0.0), lit_directional = vec3(0.0), d = n;
#if defined MODE_FLAT
    lit_ambient = shade_flat(s, texture(u_irradiance, v_uv1).rgb, u_spec_lut);
#elif defined MODE_SH
    vec3 L[9];
    sh_lightmap_coeffs(u_lightmap, v_uv1, L);
    lit_ambient = shade_sh(s, L, u_spec_lut);
#elif defined MODE_DOMINANT
    d = decode_direction(texture(u_direction, v_uv1).rgb, n0);
    lit_directional = shade_dominant(s, texture(u_irradiance, v_uv1).rgb, d);
#elif defined MODE_AD
    d = decode_direction(texture(u_direction, v_uv1).rgb, n0);
    vec4 ambient = texture(u_ambient, v_uv1);  // (a.rgb, c.r): viewer/resources.py lightmap_upload
    vec3 directional = vec3(ambient.a, texture(u_directional, v_uv1).rg);  // (c.g, c.b)
#if defined PROBES
    ad_probe_parts(s, v_position, ambient.rgb, directional, d, u_spec_lut, lit_ambient, lit_directional);
#else
    ad_parts(s, ambient.rgb, directional, d, u_spec_lut, lit_ambient, lit_directional);
#endif
#endif
    vec3 lit_sun = vec3(0.0);
#if defined SUN_LAYER
    lit_sun = sun_light(s, u_sun_direction, u_sun_irradiance) * sun_mask(u_sun_mask, v_uv1);
#endif
#if defined DEBUG_VIEW
    lit_ambient *= u_parts.x;
    lit_directional *= u_parts.y;
    lit_sun *= u_parts.z;
    vec3 debug_colour = vec3(0.0);
    if (u_debug == 1) {  // one checker cell per lightmap texel: texel i covers u in [i/W, (i+1)/W)
        ivec2 texel = ivec2(floor(v_uv1 * u_lightmap_size));
        debug_colour = ((texel.x + texel.y) & 1) == 0 ? vec3(0.85) : vec3(0.25);
    } else if (u_debug == 2) {
        debug_colour = d * 0.5 + 0.5;
    }
    if (u_debug != 0) {
        lit_ambient = lit_directional = lit_sun = vec3(0.0);
    }
#endif
#if defined DEBUG_VIEW
    vec3 emission = u_debug == 0 ? u_emission : debug_colour;
#else
    vec3 emission = u_emission;
#endif
#if defined DEFERRED
    f_radiance = vec4(emission, 1.0);
#if defined SUN_LAYER
    vec3 sun_out = lit_sun;
#else
    vec3 sun_out = vec3(1.0);
#endif
    f_ambient = vec4(lit_ambient, sun_out.r);
    f_directional = vec4(lit_directional, sun_out.g);
    f_normal = vec4(n, 1.0);
    f_direction = vec4(d, sun_out.b);
#else
    f_radiance = vec4(lit_ambient + lit_directional + lit_sun + emission, 1.0);
#endif
}

#endif
