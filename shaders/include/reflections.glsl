// Baked reflection probes (docs/reflections.md): the specular of the ad+probes mode.
// Numpy twins: baker/reflections.py (oct_encode, box_weight, parallax_lookup, sample_levels)
// and viewer/shading.py shade_ad_probes. Needs PROBE_COUNT (0..4) defined and include/shading.glsl
// and include/sh.glsl included before it.
//
// Per probe i: an octahedral map u_probe_map<i> with its prefiltered levels as mips (level m at
// roughness m / (K - 1): lod = roughness u_probe_lods[i], u_probe_lods = K - 1), its capture point,
// its parallax box, its influence box and the luminance SH of its irradiance (u_probe_irr[9 i + k], e_k = lum(L_k) A_k,
// the sun's share added on the CPU where the lightmap holds the sun).
//   parallax (Lagarde & Zanuttini 2012): the reflection ray p + t r leaves the box at t = the least
//     far-slab distance; the map is read along hit - capture point;
//   weight: 1 inside the influence box (u_probe_imin/imax: the parallax box unless the scene names
//     one), smoothstep to 0 at u_probe_blend[i] metres outside it;
//   distance-based roughness (Lagarde & Zanuttini 2012): the pixel's lobe covers a patch of the box
//     t alpha across (t: pixel to hit), which the probe sees under an angle t / l times the lobe's
//     (l: capture point to hit): the lookup's roughness is roughness min(1, t / l) where
//     u_probe_distance_roughness is 1 (a pixel nearer the hit reads a sharper level; one farther
//     keeps its own, as a wider lookup would spread light past the box's walls);
//   normalisation (Unreal's reflection captures): x E_pixel(q) / E_probe(q) in luminance, clamped
//     to [u_probe_norm.x, u_probe_norm.y] = [1/4, 1] (E_pixel: the pair's irradiance pi a + c max(0, q.d)),
//     q the normal n (the default) or, with u_probe_norm_at_r = 1, the reflection vector r;
//   roughness: the probes' share fades to 0 from u_probe_rough.x to .y (smoothstep); a rougher
//     surface keeps the pair's own specular (a per-texel estimate, where one capture point is not).
// Overlapping boxes: the probes come in blend order (baker/reflections.py blend_order: the smallest
// influence box first) and, nested (u_probe_nested = 1, the default), each takes its weight of what
// the ones before it left, s_i = w_i (1 - sum_{j<i} s_j): a small box inside a large one takes over
// inside it (Unreal's capture compositing); with u_probe_nested = 0, the average sum w_i L_i /
// max(1, sum w_i). The rest, 1 - sum s_i, is the caller's fallback (the pair's own specular): no
// step at any box face.
#ifndef REFLECTIONS_GLSL
#define REFLECTIONS_GLSL

#ifndef PROBE_COUNT
#define PROBE_COUNT 0
#endif
#if PROBE_COUNT > 0  // uniform array sizes: exactly the probes drawn (an array's unused tail may be optimised out)
#define PROBE_SLOTS PROBE_COUNT
#else
#define PROBE_SLOTS 1
#endif

uniform vec3 u_probe_pos[PROBE_SLOTS];
uniform vec3 u_probe_min[PROBE_SLOTS];
uniform vec3 u_probe_max[PROBE_SLOTS];
uniform vec3 u_probe_imin[PROBE_SLOTS];
uniform vec3 u_probe_imax[PROBE_SLOTS];
uniform float u_probe_blend[PROBE_SLOTS];
uniform float u_probe_lods[PROBE_SLOTS];
uniform float u_probe_irr[9 * PROBE_SLOTS];
uniform vec2 u_probe_norm = vec2(0.25, 1.0);      // the normalisation's clamp (1, 1: off): it only darkens
uniform vec2 u_probe_highlight = vec2(0.0, 0.0);  // the pair's highlight kept under a probe, at roughness 0 and 1
uniform vec2 u_probe_rough = vec2(0.5, 0.7);      // the probes' share fades out over this roughness range
uniform float u_probe_norm_at_r = 0.0;            // the normalisation at the normal (0) or along r (1)
uniform float u_probe_distance_roughness = 1.0;   // the lookup's roughness scaled by min(1, t / l) (1) or not (0)
uniform float u_probe_nested = 1.0;               // overlapping probes nest (1) or average (0)
#if PROBE_COUNT > 0
uniform sampler2D u_probe_map0;
#endif
#if PROBE_COUNT > 1
uniform sampler2D u_probe_map1;
#endif
#if PROBE_COUNT > 2
uniform sampler2D u_probe_map2;
#endif
#if PROBE_COUNT > 3
uniform sampler2D u_probe_map3;
#endif

const vec3 PROBE_LUMINANCE = vec3(0.2126, 0.7152, 0.0722);

// Unit d -> [0, 1]^2; world +y is the map's centre, x and z its axes (Cigolle et al. 2014).
vec2 oct_encode(vec3 d)
{
    vec2 p = vec2(d.x, d.z) / (abs(d.x) + abs(d.y) + abs(d.z));
    if (d.y < 0.0)
        p = (1.0 - abs(p.yx)) * vec2(p.x >= 0.0 ? 1.0 : -1.0, p.y >= 0.0 ? 1.0 : -1.0);
    return p * 0.5 + 0.5;
}

float probe_box_weight(vec3 p, vec3 lo, vec3 hi, float blend)
{
    vec3 o = max(max(lo - p, p - hi), vec3(0.0));
    float t = clamp(1.0 - length(o) / max(blend, 1e-6), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// The lookup direction (hit - centre) / l and, in .w, the distance ratio t / l (pixel to hit over
// capture point to hit).
vec4 probe_parallax_ratio(vec3 p, vec3 r, vec3 lo, vec3 hi, vec3 centre)
{
    vec3 rs = vec3(r.x >= 0.0 ? 1.0 : -1.0, r.y >= 0.0 ? 1.0 : -1.0, r.z >= 0.0 ? 1.0 : -1.0) * max(abs(r), vec3(1e-8));
    vec3 tf = max((lo - p) / rs, (hi - p) / rs);
    float t = max(min(min(tf.x, tf.y), tf.z), 0.0);
    vec3 d = p + t * r - centre;
    float l = length(d);
    return l > 1e-6 ? vec4(d / l, t / l) : vec4(r, 1.0);
}

float probe_irradiance(int i, float y[9])
{
    float e = 0.0;
    for (int k = 0; k < 9; ++k)
        e += u_probe_irr[9 * i + k] * y[k];
    return e;
}

// One probe's share s (nested: its weight of what is left, 1 - wsum; else its weight) and its
// share of the normalised radiance, added to wsum and acc.
void probe_take(int i, sampler2D map, vec3 p, vec3 r, float roughness, float e_pixel, float y[9],
                inout vec3 acc, inout float wsum)
{
    float w = probe_box_weight(p, u_probe_imin[i], u_probe_imax[i], u_probe_blend[i]);
    if (u_probe_nested > 0.5)
        w *= 1.0 - wsum;
    if (w > 0.0) {
        vec4 dir = probe_parallax_ratio(p, r, u_probe_min[i], u_probe_max[i], u_probe_pos[i]);
        float lookup = roughness * (u_probe_distance_roughness > 0.5 ? min(dir.w, 1.0) : 1.0);
        vec3 L = textureLod(map, oct_encode(dir.xyz), lookup * u_probe_lods[i]).rgb;
        float ratio = clamp(e_pixel / max(probe_irradiance(i, y), 1e-6), u_probe_norm.x, u_probe_norm.y);
        acc += w * ratio * L;
        wsum += w;
    }
}

// The probes' blended, normalised radiance along r seen from p (q the direction both irradiances of
// the normalisation are taken at, perceptual roughness, the pixel's irradiance luminance e_pixel at
// q) and their total weight (at most 1), both faded by roughness.
vec3 probe_radiance(vec3 p, vec3 q, vec3 r, float roughness, float e_pixel, out float weight)
{
    float fade = 1.0 - smoothstep(u_probe_rough.x, u_probe_rough.y, roughness);
    weight = 0.0;
    if (fade <= 0.0)  // a rough surface keeps the pair: no lookups
        return vec3(0.0);
    vec3 acc = vec3(0.0);
    float wsum = 0.0;
    float y[9];
    sh_basis(q, y);
#if PROBE_COUNT > 0
    probe_take(0, u_probe_map0, p, r, roughness, e_pixel, y, acc, wsum);
#endif
#if PROBE_COUNT > 1
    probe_take(1, u_probe_map1, p, r, roughness, e_pixel, y, acc, wsum);
#endif
#if PROBE_COUNT > 2
    probe_take(2, u_probe_map2, p, r, roughness, e_pixel, y, acc, wsum);
#endif
#if PROBE_COUNT > 3
    probe_take(3, u_probe_map3, p, r, roughness, e_pixel, y, acc, wsum);
#endif
    weight = fade * min(wsum, 1.0);
    return fade * acc / max(wsum, 1.0);
}

// The ad pair with the probes' specular (twin viewer/shading.py ad_probe_parts):
//   ambient part     W_amb albedo a + S(v) (P + (1 - w) a)    P, w = probe_radiance(...)
//   directional part W(d) albedo / pi c max(0, n.d) + k c spec(d),  k = mix(1, h, w),
//                    h = mix(u_probe_highlight.x, .y, roughness): the share of the pair's
//                    highlight kept where a probe covers the pixel (docs/reflections.md measures it)
void ad_probe_parts(Surface s, vec3 p, vec3 ambient, vec3 directional, vec3 d, sampler2D lut,
                    out vec3 lit_ambient, out vec3 lit_directional)
{
    vec3 abc = ambient_terms(s, lut);
    vec3 r = reflect(-s.v, s.n);
    vec3 q = u_probe_norm_at_r > 0.5 ? r : s.n;
    float e_pixel = dot(PI * ambient + directional * max(dot(q, d), 0.0), PROBE_LUMINANCE);
    float w;
    vec3 probe = probe_radiance(p, q, r, s.roughness, e_pixel, w);
    lit_ambient = diffuse_ambient_weight(s, abc) * s.albedo * ambient
                  + specular_ambient(s, abc) * (probe + (1.0 - w) * ambient);
    float keep = mix(1.0, mix(u_probe_highlight.x, u_probe_highlight.y, s.roughness), w);
    lit_directional = diffuse_light_weight(s, d) * s.albedo / PI * directional * max(dot(s.n, d), 0.0)
                      + keep * directional * specular_light(s, d);
}

#endif
