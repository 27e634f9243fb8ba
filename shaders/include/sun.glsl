// The sun layer (docs/sun.md; numpy twins in baker/sunmask.py and viewer/shading.py shade_sun): the
// sun is shaded per pixel from its true direction, with the normal map and the glTF specular lobe,
// times the baked shadow mask, decoded from one of its two encodings (baker/sunmask.py):
//   visibility (SUN_DISTANCE undefined)  R8: the mask itself, bilinear;
//   distance   (SUN_DISTANCE)            RG8: a signed distance to the shadow boundary D and the
//                                        penumbra width W, both in texels, bilinear; then
//                                        mask = smoothstep(-w / 2, w / 2, D), w = max(RAMP W, fwidth(D), AA_MIN):
//                                        sharp when magnified, the measured penumbra where wider.
#ifndef SUN_GLSL
#define SUN_GLSL

const float SUN_SDF_RANGE = 2.0;       // baker.sunmask.SDF_RANGE: D is stored as byte 127 + 127 D / range
const float SUN_RAMP = 1.0;           // baker.sunmask.RAMP: the smoothstep's width over the penumbra's
const float SUN_PENUMBRA_RANGE = 4.0;  // baker.sunmask.PENUMBRA_RANGE: W is stored as W / range
const float SUN_AA_MIN = 1e-3;         // baker.sunmask.AA_MIN, texels

float sun_mask(sampler2D mask, vec2 uv)
{
#if defined SUN_DISTANCE
    vec2 t = texture(mask, uv).rg;
    float d = (t.r * 255.0 - 127.0) / 127.0 * SUN_SDF_RANGE;
    float width = max(max(SUN_RAMP * t.g * SUN_PENUMBRA_RANGE, fwidth(d)), SUN_AA_MIN);
    float x = clamp(0.5 + d / width, 0.0, 1.0);
    return x * x * (3.0 - 2.0 * x);
#else
    return clamp(texture(mask, uv).r, 0.0, 1.0);
#endif
}

#endif
