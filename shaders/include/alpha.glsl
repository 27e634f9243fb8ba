// glTF 2.0 alpha coverage (§3.9.4) for the passes that draw scene geometry (shaders/depth.glsl,
// shaders/lightmap.glsl, built with ALPHA_TEST for MASK and BLEND materials only, so opaque
// draws keep no discard and their early depth test).
//   coverage = baseColorFactor.a x baseColorTexture.a x COLOR_0.a
//   MASK  (dither 0): a hole where coverage < alphaCutoff.
//   BLEND (dither 1): screen-door transparency, drawn where coverage > the 4x4 ordered-dither
//         threshold (b + 0.5) / 16 of the pixel, b its Bayer rank: a coverage of k/16 keeps exactly
//         k pixels of every aligned 4x4 block, so a block's mean is coverage x surface +
//         (1 - coverage) x what is behind, order-independent and the same in the depth pre-pass,
//         the G-buffer and every pass after it (viewer/passes/lightmap.py). Twin: viewer/passes/
//         lightmap.py bayer_threshold.
#ifndef ALPHA_GLSL
#define ALPHA_GLSL

const int BAYER4[16] = int[16](0, 8, 2, 10, 12, 4, 14, 6, 3, 11, 1, 9, 15, 7, 13, 5);  // row-major, y then x

float bayer_threshold(vec2 frag_coord)
{
    ivec2 p = ivec2(floor(frag_coord)) & 3;
    return (float(BAYER4[p.y * 4 + p.x]) + 0.5) / 16.0;
}

// true where the fragment is a hole (to be discarded)
bool alpha_hole(float coverage, float cutoff, float dither, vec2 frag_coord)
{
    return dither > 0.5 ? coverage <= bayer_threshold(frag_coord) : coverage < cutoff;
}

#endif
