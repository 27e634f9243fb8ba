// Real spherical harmonics L2: basis, irradiance and the packed SH lightmap. The numpy twins are
// baker/sh.py (same order, same constants; docs/design.md §3.1) and viewer.resources.pack_sh;
// tests/test_shaders_sh.py renders one against the other.
#ifndef SH_GLSL
#define SH_GLSL

// Order (l, m) = (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2); no Condon-Shortley sign.
void sh_basis(vec3 n, out float y[9])
{
    y[0] = 0.282095;
    y[1] = 0.488603 * n.y;
    y[2] = 0.488603 * n.z;
    y[3] = 0.488603 * n.x;
    y[4] = 1.092548 * n.x * n.y;
    y[5] = 1.092548 * n.y * n.z;
    y[6] = 0.315392 * (3.0 * n.z * n.z - 1.0);
    y[7] = 1.092548 * n.x * n.z;
    y[8] = 0.546274 * (n.x * n.x - n.y * n.y);
}

// Per-band weights of the clamped-cosine convolution A = (pi, 2 pi / 3, pi / 4)
// (Ramamoorthi & Hanrahan 2001, eq. 8).
const vec3 SH_A_HAT = vec3(3.14159265358979, 2.09439510239320, 0.785398163397448);

// Two band-weighted evaluations in one pass over the coefficients, for two directions:
// ea = sum_k wa_l(k) L_k Y_k(na) and eb = sum_k wb_l(k) L_k Y_k(nb). The basis values of both
// directions are made once and the weights folded into them, so each coefficient costs two
// multiply-adds per channel.
void sh_eval2(vec3 L[9], vec3 na, vec3 wa, vec3 nb, vec3 wb, out vec3 ea, out vec3 eb)
{
    float ya[9];
    float yb[9];
    sh_basis(na, ya);
    sh_basis(nb, yb);
    ea = (wa.x * ya[0]) * L[0];
    eb = (wb.x * yb[0]) * L[0];
    for (int k = 1; k < 4; ++k) {
        ea += (wa.y * ya[k]) * L[k];
        eb += (wb.y * yb[k]) * L[k];
    }
    for (int k = 4; k < 9; ++k) {
        ea += (wa.z * ya[k]) * L[k];
        eb += (wb.z * yb[k]) * L[k];
    }
}

// One band-weighted evaluation: sum_k w_l(k) L_k Y_k(n).
vec3 sh_eval(vec3 L[9], vec3 n, vec3 w)
{
    float y[9];
    sh_basis(n, y);
    vec3 e = (w.x * y[0]) * L[0];
    for (int k = 1; k < 4; ++k) {
        e += (w.y * y[k]) * L[k];
    }
    for (int k = 4; k < 9; ++k) {
        e += (w.z * y[k]) * L[k];
    }
    return e;
}

// Irradiance from SH radiance coefficients, E(n) = sum_k A_l L_k Y_k(n).
// Not clamped: L2 rings below zero opposite bright sources, and callers decide what to do.
vec3 sh_irradiance(vec3 L[9], vec3 n)
{
    return sh_eval(L, n, SH_A_HAT);
}

// The SH lightmap packs the 27 values coefficient-major (slot 3 k + c) into the 28 slots of a
// 7-layer RGBA array, four coefficients per three layers; numpy twin viewer.resources.pack_sh.
const int SH_LAYERS = 7;

void sh_unpack(vec4 t[SH_LAYERS], out vec3 L[9])
{
    L[0] = t[0].xyz;
    L[1] = vec3(t[0].w, t[1].xy);
    L[2] = vec3(t[1].zw, t[2].x);
    L[3] = t[2].yzw;
    L[4] = t[3].xyz;
    L[5] = vec3(t[3].w, t[4].xy);
    L[6] = vec3(t[4].zw, t[5].x);
    L[7] = t[5].yzw;
    L[8] = t[6].xyz;
}

void sh_lightmap_coeffs(sampler2DArray lightmap, vec2 uv, out vec3 L[9])
{
    vec4 t[SH_LAYERS];
    for (int k = 0; k < SH_LAYERS; ++k) {
        t[k] = texture(lightmap, vec3(uv, float(k)));
    }
    sh_unpack(t, L);
}

vec3 sh_irradiance_lightmap(sampler2DArray lightmap, vec2 uv, vec3 n)
{
    vec3 L[9];
    sh_lightmap_coeffs(lightmap, uv, L);
    return sh_irradiance(L, n);
}

#endif
