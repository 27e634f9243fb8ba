// Display transform; the numpy twin is viewer/tonemap.py (tests/test_shaders_tonemap.py).
#ifndef TONEMAP_GLSL
#define TONEMAP_GLSL

// The fit reaches 1 near 7.2; clamping first keeps x * x finite for huge inputs.
const float ACES_INPUT_MAX = 64.0;

// ACES filmic curve fitted by K. Narkowicz (2015, "ACES Filmic Tone Mapping Curve").
vec3 aces_narkowicz(vec3 x)
{
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0);
}

// sRGB OETF (IEC 61966-2-1).
vec3 srgb_encode(vec3 c)
{
    vec3 lo = 12.92 * c;
    vec3 hi = 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055;
    return mix(lo, hi, step(vec3(0.0031308), c));
}

// Linear radiance -> display value already on the 8-bit grid: quantising here, not in the
// framebuffer conversion, makes the result the same on every driver and equal to the twin.
vec3 tonemap(vec3 radiance, float exposure)
{
    vec3 c = srgb_encode(aces_narkowicz(clamp(radiance * exposure, 0.0, ACES_INPUT_MAX)));
    return floor(c * 255.0 + 0.5) / 255.0;
}

#endif
