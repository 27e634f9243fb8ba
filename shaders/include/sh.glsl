// Real spherical harmonics L2: basis and irradiance. The numpy twin is baker/sh.py (same order,
// same constants; DESIGN.md section 4); tests/test_shaders_sh.py renders one against the other.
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

// Irradiance from SH radiance coefficients, E(n) = sum_k A_l L_k Y_k(n) with the clamped-cosine
// convolution A = (pi, 2 pi / 3, pi / 4) per band (Ramamoorthi & Hanrahan 2001, eq. 8).
// Not clamped: L2 rings below zero opposite bright sources, and callers decide what to do.
vec3 sh_irradiance(vec3 L[9], vec3 n)
{
    const float A0 = 3.14159265358979;
    const float A1 = 2.09439510239320;
    const float A2 = 0.785398163397448;
    float y[9];
    sh_basis(n, y);
    return A0 * L[0] * y[0]
         + A1 * (L[1] * y[1] + L[2] * y[2] + L[3] * y[3])
         + A2 * (L[4] * y[4] + L[5] * y[5] + L[6] * y[6] + L[7] * y[7] + L[8] * y[8]);
}

// The SH lightmap is a 9-layer texture array, layer k = coefficient k (RGB).
void sh_lightmap_coeffs(sampler2DArray lightmap, vec2 uv, out vec3 L[9])
{
    for (int k = 0; k < 9; ++k) {
        L[k] = texture(lightmap, vec3(uv, float(k))).rgb;
    }
}

vec3 sh_irradiance_lightmap(sampler2DArray lightmap, vec2 uv, vec3 n)
{
    vec3 L[9];
    sh_lightmap_coeffs(lightmap, uv, L);
    return sh_irradiance(L, n);
}

#endif
