"""GLSL shading (shaders/include/brdf.glsl, shading.glsl) against the numpy twins baker/brdf.py and
viewer/shading.py, plus the twins' own invariants.

A micro-render like tests/test_shaders_sh.py: every pixel of a 32 x 32 float target is one sample;
its inputs come from RGBA32F textures (texelFetch, no filtering), one probe function per program.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import sh_maps
from glprobe import MicroRender

from baker import brdf, sh
from baker.bakefolder import PAIR_MAPS
from baker.errors import DirlightError
from baker.variant import Base, Variant
from viewer import shading
from viewer.shaders import set_uniforms

SIZE = 32  # samples per side
N = SIZE * SIZE
INPUTS = 7

PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#include "include/shading.glsl"
uniform sampler2D u_in0;
uniform sampler2D u_in1;
uniform sampler2D u_in2;
uniform sampler2D u_in3;
uniform sampler2D u_in4;
uniform sampler2D u_in5;
uniform sampler2D u_in6;
uniform sampler2D u_spec_lut;
uniform vec3 u_sh[9];
out vec4 f_out;
void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec4 i0 = texelFetch(u_in0, p, 0), i1 = texelFetch(u_in1, p, 0), i2 = texelFetch(u_in2, p, 0);
    vec4 i3 = texelFetch(u_in3, p, 0), i4 = texelFetch(u_in4, p, 0), i5 = texelFetch(u_in5, p, 0);
    vec4 i6 = texelFetch(u_in6, p, 0);
    // i0 = (n0, roughness), i1 = (n, metallic), i2 = v, i3 = (albedo, specular factor), i4 = E or a,
    // i5 = c, i6 = d, (i4.w, i5.w, i6.w) = specular colour
    vec3 spec_color = vec3(i4.w, i5.w, i6.w);
    Surface s = make_surface(i0.xyz, i1.xyz, i2.xyz, i3.rgb, i0.w, i1.w, i3.a, spec_color);
    vec3 f0_d = dielectric_f0(i3.a, spec_color);
    vec3 r;
#if defined PROBE_SPECULAR
    r = brdf_specular(i1.xyz, i6.xyz, i2.xyz, i0.w, i1.w, i3.rgb, f0_d, i3.a);
#elif defined PROBE_FRESNEL
    r = vec3(fresnel_w(i2.x), fresnel(i2.x, i1.w, i3.rgb, f0_d, i3.a).gb);
#elif defined PROBE_DIFFUSE_WEIGHT
    r = vec3(diffuse_weight(i2.x, i1.w, f0_d, i3.a), diffuse_light_weight(s, i6.xyz),
             diffuse_ambient_weight(s, ambient_terms(s, u_spec_lut)));
#elif defined PROBE_SPEC_ALBEDO
    r = specular_albedo(split_sum_terms(u_spec_lut, i2.x, i0.w), i1.w, i3.rgb, f0_d, i3.a);
#elif defined PROBE_PERTURB
    r = perturb_normal(i0.xyz, i5, i4.rgb, i6.w);
#elif defined PROBE_DECODE
    r = decode_direction(i4.rgb, i0.xyz);
#elif defined PROBE_LOBE
    r = sh_lobe_radiance(u_sh, i1.xyz, i0.w);
#elif defined PROBE_FLAT
    r = shade_flat(s, i4.rgb, u_spec_lut);
#elif defined PROBE_SH
    r = shade_sh(s, u_sh, u_spec_lut);
#elif defined PROBE_DOMINANT
    r = shade_dominant(s, i4.rgb, i6.xyz);
#elif defined PROBE_AD
    r = shade_ad(s, i4.rgb, i5.rgb, i6.xyz, u_spec_lut);
#elif defined PROBE_AD_AMBIENT || defined PROBE_AD_DIRECTIONAL
    vec3 lit_ambient, lit_directional;
    ad_parts(s, i4.rgb, i5.rgb, i6.xyz, u_spec_lut, lit_ambient, lit_directional);
#if defined PROBE_AD_AMBIENT
    r = lit_ambient;
#else
    r = lit_directional;
#endif
#endif
    f_out = vec4(r, 1.0);
}
#endif
"""


@pytest.fixture
def probe(ctx, tmp_path):
    """probe(name, inputs: list of up to 7 (N, <=4) arrays, sh=None) -> (N, 3) GLSL result."""
    mr = MicroRender(ctx, tmp_path, PROBE, SIZE)
    lut = ctx.texture((brdf.SPEC_LUT_SIZE,) * 2, brdf.LUT_CHANNELS, shading.spec_lut().astype(np.float32).tobytes(),
                      dtype="f4")
    lut.repeat_x = lut.repeat_y = False

    def run(name: str, inputs: list[np.ndarray], coeffs: np.ndarray | None = None) -> np.ndarray:
        def setup(prog):
            if "u_spec_lut" in prog:
                lut.use(INPUTS)
                set_uniforms(prog, {"u_spec_lut": INPUTS})
            if coeffs is not None:
                set_uniforms(prog, {"u_sh": coeffs.astype(np.float32)})

        return mr.run(name, inputs, setup)[:, :3]

    yield run
    mr.release()
    lut.release()


def unit(rng, n=N) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def toward(rng, n, spread) -> np.ndarray:
    """Unit vectors scattered around n (N, 3): mostly above its surface, some below."""
    return shading._normalize(n + spread * unit(rng, len(n)), n)


def f32(a) -> np.ndarray:
    return np.asarray(a, np.float32).astype(np.float64)


def samples(seed: int) -> dict[str, np.ndarray]:
    """One scene-like sample per pixel: normals, view, light, material, lightmap values (float32-exact)."""
    rng = np.random.default_rng(seed)
    n0 = unit(rng)
    n = toward(rng, n0, 0.5)
    return {k: f32(v) for k, v in {
        "n0": n0, "n": n, "v": toward(rng, n, 0.9), "d": toward(rng, n0, 1.0),
        "albedo": rng.uniform(0, 1, (N, 3)), "roughness": rng.uniform(0.15, 1.0, N), "metallic": rng.uniform(0, 1, N),
        "e": rng.uniform(0, 3, (N, 3)), "c": rng.uniform(0, 3, (N, 3)), "specular": np.ones(N),
        "specular_color": np.ones((N, 3)),
    }.items()}


def surface_inputs(s: dict) -> list[np.ndarray]:
    sc = s["specular_color"]
    return [np.c_[s["n0"], s["roughness"]], np.c_[s["n"], s["metallic"]], s["v"], np.c_[s["albedo"], s["specular"]],
            np.c_[s["e"], sc[:, 0]], np.c_[s["c"], sc[:, 1]], np.c_[s["d"], sc[:, 2]]]


def assert_close_per_value(gl, want, rel: float, floor: float = 1e-2, what: str = "") -> None:
    """Every value within `rel` of its twin, relative to max(|want|, floor)."""
    err = np.abs(gl - want) / np.maximum(np.abs(want), floor)
    assert np.isfinite(gl).all() and err.max() < rel, f"{what}: max relative error {err.max():.2e}"


def assert_close(gl, want, rel=2e-4, what="") -> None:
    scale = max(np.abs(want).max(), 1e-6)
    err = np.abs(gl - want).max() / scale
    assert np.isfinite(gl).all()
    assert err < rel, f"{what}: max error {err:.2e} of the largest value {scale:.3g}"


# ---------------------------------------------------------------- BRDF pieces
def test_glsl_ggx_specular_matches_viewer_brdf(probe):
    s = samples(1)
    s["roughness"][:64] = np.linspace(0.045, 0.15, 64)  # sharp lobes too: the float32 D path
    s["metallic"][64:128] = 0.0  # pure dielectrics and pure metals too
    s["metallic"][128:192] = 1.0
    gl = probe("SPECULAR", surface_inputs(s))
    want = brdf.specular(s["n"], s["d"], s["v"], s["roughness"], s["metallic"], s["albedo"])
    assert (want == 0).any() and (want > 0).mean() > 0.3  # both branches sampled
    # per-sample relative error: the sharp lobes reach 1e4 and must not hide the rest
    rel = np.abs(gl - want) / np.maximum(np.abs(want), 1e-3)
    assert rel.max() < 2e-3, f"max relative error {rel.max():.2e}"


def test_glsl_fresnel_matches_twin(probe):
    rng = np.random.default_rng(13)
    s = samples(13)
    c = f32(np.r_[0.0, 1.0, np.linspace(0, 1, 62), rng.uniform(-1.2, 1.2, N - 64)])  # |v.h|, clamped at 1
    s["v"][:, 0] = c
    s["specular"][N // 2:] = f32(rng.uniform(0, 1, N // 2))
    s["specular_color"][N // 2:] = f32(rng.uniform(0, 30, (N // 2, 3)))  # min(0.04 c, 1) clamps above 25
    gl = probe("FRESNEL", surface_inputs(s))
    assert_close(gl[:, 0], brdf.fresnel_w(c), rel=1e-5, what="fresnel_w")
    want = brdf.fresnel(c, s["metallic"], s["albedo"], s["specular"], s["specular_color"])
    assert_close(gl[:, 1:], want[:, 1:], rel=1e-5, what="F")


def test_glsl_diffuse_weights_match_twin(probe):
    rng = np.random.default_rng(14)
    s = samples(14)
    c = f32(rng.uniform(-1.0, 1.0, N))
    s["v"][:, 0] = c
    s["specular"][N // 2:] = f32(rng.uniform(0, 1, N // 2))
    s["specular_color"][N // 2:] = f32(rng.uniform(0, 30, (N // 2, 3)))
    gl = probe("DIFFUSE_WEIGHT", surface_inputs(s))
    k, sc, m = s["specular"], s["specular_color"], s["metallic"]
    assert_close(gl[:, 0], brdf.diffuse_weight(c, m, k, sc), rel=1e-5, what="diffuse_weight")
    assert_close(gl[:, 1], shading.diffuse_light_weight(s["n"], s["d"], s["v"], m, k, sc), rel=1e-5, what="W(d)")
    # GL_LINEAR weights are fixed point on llvmpipe (8 bits): ~1/256 of a texel step of C
    assert_close(gl[:, 2], shading.diffuse_ambient_weight(s["n"], s["v"], m, s["roughness"], k, sc), rel=1e-4,
                 what="W_amb")


def test_glsl_specular_albedo_lut_lookup(probe):
    rng = np.random.default_rng(2)
    s = samples(2)
    nv = f32(rng.uniform(-0.1, 1.1, N))  # outside [0, 1] too: clamp-to-edge like lut_lookup
    s["v"][:, 0] = nv
    s["metallic"][:256] = 0.0  # the D channel alone
    gl = probe("SPEC_ALBEDO", surface_inputs(s))
    want = brdf.specular_albedo(nv, s["roughness"], s["metallic"], s["albedo"], shading.spec_lut())
    # GL_LINEAR weights are fixed point on llvmpipe (8 bits): ~1/256 of a texel step
    assert_close(gl, want, rel=3e-3, what="S(v)")
    assert_close(gl[:256], want[:256], rel=3e-3, what="S(v), dielectric")


def test_glsl_perturb_normal_and_decode_direction(probe):
    rng = np.random.default_rng(3)
    n0 = f32(unit(rng))
    t = f32(np.c_[unit(rng), np.where(rng.uniform(size=N) < 0.5, -1.0, 1.0)])
    texel = f32(rng.uniform(0, 1, (N, 3)))
    scale = f32(rng.uniform(0, 2, N))
    t[:8, :3] = n0[:8]  # tangent parallel to the normal: degenerate frame, must stay finite
    texel[8:16] = (0.5, 0.5, 0.5)  # a zero vector in tangent space: falls back to n0
    inputs = [n0, np.zeros((N, 4)), np.zeros((N, 4)), np.zeros((N, 4)), texel, t, np.c_[np.zeros((N, 3)), scale]]
    gl = probe("PERTURB", inputs)
    want = shading.perturb_normal(n0, t, texel, scale)
    np.testing.assert_allclose(np.linalg.norm(want, axis=1), 1.0, atol=1e-9)
    assert_close(gl, want, rel=1e-4, what="perturbed normal")
    np.testing.assert_allclose(gl[8:16], n0[8:16], atol=1e-6)
    rgb = f32(shading.encode_direction(unit(rng)) / 255.0)
    rgb[:8] = 0.5  # a zero vector: the fallback
    gl = probe("DECODE", [n0, *[np.zeros((N, 4))] * 3, rgb])
    assert_close(gl, shading.decode_direction(rgb, n0), rel=1e-5, what="direction")


def test_flat_normal_texel_and_plain_tangent_give_n0():
    rng = np.random.default_rng(4)
    n0 = unit(rng, 50)
    t = np.c_[shading._normalize(np.cross(n0, unit(rng, 50)), 0.0), np.ones(50)]
    n = shading.perturb_normal(n0, t, np.tile([0.5, 0.5, 1.0], (50, 1)), np.full(50, 1.7))
    np.testing.assert_allclose(n, n0, atol=1e-12)
    # +X of the map tilts the normal toward +T (glTF convention), +Y toward B = cross(n0, T) w
    tilted = shading.perturb_normal(n0, t, np.tile([1.0, 0.5, 1.0], (50, 1)), np.ones(50))
    assert (np.sum(tilted * t[:, :3], 1) > 0.7).all()
    tilted = shading.perturb_normal(n0, t * [1, 1, 1, -1], np.tile([0.5, 1.0, 1.0], (50, 1)), np.ones(50))
    assert (np.sum(tilted * -np.cross(n0, t[:, :3]), 1) > 0.7).all()


# ---------------------------------------------------------------- SH specular lobe
def test_glsl_sh_lobe_matches_twin(probe):
    rng = np.random.default_rng(5)
    coeffs = f32(rng.normal(0, 1, (9, 3)))
    coeffs[0] = np.abs(coeffs[0]) * 4  # mostly positive radiance
    s = samples(5)
    gl = probe("LOBE", surface_inputs(s), coeffs)
    want = shading.sh_lobe_radiance(np.broadcast_to(coeffs, (N, 9, 3)), s["n"], s["roughness"])
    assert_close(gl, want, rel=2e-5, what="SH lobe")


def test_sh_lobe_bands_limits():
    # roughness 1: alpha 1, s = 0, band 0 only; a mirror keeps every band; attenuation decreases with l
    np.testing.assert_allclose(shading.phong_sh_bands(1.0), [1, 0, 0])
    h = shading.phong_sh_bands(np.array([0.0, 0.3, 0.6]))
    assert np.all(np.diff(h, axis=-1) <= 0) and np.all(h[:, 0] == 1)
    assert h[0, 2] > 0.999
    # constant radiance: the lobe-averaged radiance is the radiance, at every direction and roughness
    coeffs = np.zeros((9, 3))
    coeffs[0] = np.array([0.5, 1.0, 2.0]) * 4 * np.pi * 0.282095
    rng = np.random.default_rng(6)
    got = shading.sh_lobe_radiance(np.broadcast_to(coeffs, (20, 9, 3)), unit(rng, 20), rng.uniform(0, 1, 20))
    np.testing.assert_allclose(got, np.tile([0.5, 1.0, 2.0], (20, 1)), rtol=1e-5)


# ---------------------------------------------------------------- the modes
def _material(s):
    return s["albedo"], s["metallic"], s["roughness"]


def test_glsl_shade_flat(probe):
    s = samples(7)
    albedo, metallic, r = _material(s)
    gl = probe("FLAT", surface_inputs(s))
    assert_close(gl, shading.shade_flat(albedo, metallic, r, s["n"], s["v"], s["e"]), rel=3e-3, what="flat")


def test_glsl_shade_sh(probe):
    rng = np.random.default_rng(8)
    coeffs = f32(sh.project_delta(np.array([0.3, 0.8, 0.5]) / np.linalg.norm([0.3, 0.8, 0.5]), np.array([2.0, 1.8, 1.5]))
                 + rng.uniform(0, 0.3, (9, 3)) * [[3.5]] + [[0.0]] * 9)
    s = samples(8)
    albedo, metallic, r = _material(s)
    gl = probe("SH", surface_inputs(s), coeffs)
    want = shading.shade_sh(albedo, metallic, r, s["n"], s["v"], np.broadcast_to(coeffs, (N, 9, 3)))
    assert_close(gl, want, rel=3e-3, what="sh")


def test_glsl_shade_dominant(probe):
    s = samples(9)
    albedo, metallic, r = _material(s)
    gl = probe("DOMINANT", surface_inputs(s))
    want = shading.shade_dominant(albedo, metallic, r, s["n"], s["n0"], s["v"], s["e"], s["d"])
    assert_close_per_value(gl, want, rel=2e-3)


def test_glsl_shade_ad(probe):
    s = samples(10)
    albedo, metallic, r = _material(s)
    gl = probe("AD", surface_inputs(s))
    want = shading.shade_ad(albedo, metallic, r, s["n"], s["v"], s["e"], s["c"], s["d"])
    assert_close_per_value(gl, want, rel=3e-3)


def test_glsl_ad_parts_and_their_sum(probe):
    s = samples(11)
    albedo, metallic, r = _material(s)
    want_a, want_d = shading.ad_parts(albedo, metallic, r, s["n"], s["v"], s["e"], s["c"], s["d"])
    assert_close_per_value(probe("AD_AMBIENT", surface_inputs(s)), want_a, rel=3e-3, what="ambient part")
    assert_close_per_value(probe("AD_DIRECTIONAL", surface_inputs(s)), want_d, rel=3e-3, what="directional part")
    total = shading.shade_ad(albedo, metallic, r, s["n"], s["v"], s["e"], s["c"], s["d"])
    assert np.allclose(want_a + want_d, total) and (want_a > 0).any() and (want_d > 0).any()


def test_uniform_light_flat_sh_ad_agree():
    # Constant radiance L: E = pi L everywhere, the pair is (a, c) = (L, 0), so on a surface without
    # a normal map the three representations must give the same radiance, specular included.
    rng = np.random.default_rng(11)
    k = 200
    L = np.array([0.4, 0.7, 1.3])
    coeffs = np.zeros((k, 9, 3))
    coeffs[:, 0] = L * 4 * np.pi * 0.282095
    n = unit(rng, k)
    v = toward(rng, n, 0.7)
    albedo, metallic = rng.uniform(0, 1, (k, 3)), rng.uniform(0, 1, k)
    r = rng.uniform(0, 1, k)
    flat = shading.shade_flat(albedo, metallic, r, n, v, np.pi * np.broadcast_to(L, (k, 3)))
    shm = shading.shade_sh(albedo, metallic, r, n, v, coeffs)
    maps = sh_maps(coeffs.reshape(1, k, 9, 3), n.reshape(1, k, 3))  # as the baker fits them
    np.testing.assert_allclose(maps["ambient"][0], np.broadcast_to(L, (k, 3)), rtol=1e-5)
    np.testing.assert_allclose(maps["directional"][0], 0.0, atol=1e-5)  # Y00 = 0.282095 is rounded
    np.testing.assert_allclose(maps["irradiance"][0], np.pi * np.broadcast_to(L, (k, 3)), rtol=1e-5)
    ad = shading.shade_ad(albedo, metallic, r, n, v, maps["ambient"][0], maps["directional"][0], maps["direction"][0])
    np.testing.assert_allclose(shm, flat, rtol=1e-5)
    np.testing.assert_allclose(ad, flat, rtol=1e-5)


def test_dominant_without_normal_map_is_the_weighted_diffuse():
    # n = n0: the (0.5 + 0.5 n.d) / (0.5 + 0.5 n0.d) ratio is 1, diffuse = W(d) albedo / pi E0 with
    # W(d) = 1 - F_schlick(v.h; 0.04) for a dielectric (Appendix B's fresnel_mix base weight)
    rng = np.random.default_rng(12)
    n = unit(rng, 100)
    d = unit(rng, 100)
    e = rng.uniform(0, 2, (100, 3))
    albedo = rng.uniform(0, 1, (100, 3))
    v = -n  # v below: no specular
    got = shading.shade_dominant(albedo, np.zeros(100), np.ones(100), n, n, v, e, d)
    h = (d + v) / np.linalg.norm(d + v, axis=1, keepdims=True)
    w = 1 - (0.04 + 0.96 * (1 - np.abs(np.sum(v * h, 1))) ** 5)
    np.testing.assert_allclose(got, w[:, None] * albedo / np.pi * e, rtol=1e-12)


def test_storage_claims():
    modes = [v for v in Variant.all() if not v.sun]  # each base, and ad+probes
    assert {str(m): shading.storage_bytes(m) for m in modes} == {
        "flat": 6, "sh": 54, "dominant": 9, "ad": 15, "ad-unfiltered": 15, "ad+probes": 15}  # + the probes
    assert {str(m): shading.gpu_bytes(m) for m in modes} == {
        "flat": 8, "sh": 56, "dominant": 12, "ad": 16, "ad-unfiltered": 16, "ad+probes": 16}  # SH: 7 packed RGBA16F layers
    assert shading.gpu_bytes(Variant(Base.SH), "f4") == 112
    with pytest.raises(DirlightError, match="unknown shading variant"):
        shading.storage_bytes(Variant.parse("phong"))


def test_fixture_maps_light_from_plus_x():
    # tests/conftest.py sh_maps, the hand-built bakes' maps: a delta light from +x seen by a +x
    # normal gives direction +x, the L2 irradiance 1.0625 along it, and a pair that is almost all
    # directional; no light at all gives finite maps with the normal as the direction.
    coeffs = sh.project_delta(np.array([1.0, 0, 0]), np.ones(3)).reshape(1, 1, 9, 3)
    m = sh_maps(coeffs, [1.0, 0, 0])
    assert set(m) == set(PAIR_MAPS)
    np.testing.assert_allclose(m["direction"][0, 0], [1, 0, 0], atol=1e-6)
    np.testing.assert_allclose(m["irradiance"][0, 0], 1.0625, rtol=1e-5)
    assert np.all(m["directional"][0, 0] > 0.9) and np.all(m["ambient"][0, 0] < 0.01)
    np.testing.assert_array_equal(m["ambient_unfiltered"], m["ambient"])
    dark = sh_maps(np.zeros((2, 2, 9, 3)), [0, 1.0, 0])
    assert all(np.isfinite(v).all() for v in dark.values())
    np.testing.assert_allclose(dark["direction"], np.broadcast_to([0, 1.0, 0], (2, 2, 3)))


# ---------------------------------------------------------------- KHR_materials_specular
@pytest.mark.parametrize("factor, colour", [(0.0, False), (0.5, False), (0.7, True)])
def test_glsl_specular_factor_matches_twin(probe, factor, colour):
    # The factor (and the colour) set the dielectric layer in every piece and mode (metals keep
    # theirs, as the extension says): the GLSL against the twins, a third of the samples pure dielectrics.
    s = samples(20)
    s["specular"][:] = factor
    if colour:
        s["specular_color"][:] = f32(np.random.default_rng(22).uniform(0, 40, (N, 3)))
    s["metallic"][: N // 3] = 0.0
    albedo, metallic, r = _material(s)
    k = {"specular_factor": s["specular"], "specular_color": s["specular_color"]}
    gl = probe("SPECULAR", surface_inputs(s))
    want = brdf.specular(s["n"], s["d"], s["v"], r, metallic, albedo, s["specular"], s["specular_color"])
    rel = np.abs(gl - want) / np.maximum(np.abs(want), 1e-3)
    assert rel.max() < 2e-3, f"specular: max relative error {rel.max():.2e}"
    if factor == 0.0:
        assert not gl[: N // 3].any()  # no dielectric lobe at all
    coeffs = f32(sh.project_delta(np.array([0.6, 0.64, 0.48]), np.array([2.0, 1.8, 1.5])) + 0.4 * np.eye(9, 3))
    modes = {
        "FLAT": shading.shade_flat(albedo, metallic, r, s["n"], s["v"], s["e"], **k),
        "SH": shading.shade_sh(albedo, metallic, r, s["n"], s["v"], np.broadcast_to(coeffs, (N, 9, 3)), **k),
        "DOMINANT": shading.shade_dominant(albedo, metallic, r, s["n"], s["n0"], s["v"], s["e"], s["d"], **k),
        "AD": shading.shade_ad(albedo, metallic, r, s["n"], s["v"], s["e"], s["c"], s["d"], **k),
    }
    for name, want in modes.items():
        gl = probe(name, surface_inputs(s), coeffs if name == "SH" else None)
        assert_close_per_value(gl, want, rel=3e-3, what=name)
    nv = f32(np.clip(np.sum(s["n"] * s["v"], 1), 0, 1))
    s["v"][:, 0] = nv
    gl = probe("SPEC_ALBEDO", surface_inputs(s))
    assert_close(gl, brdf.specular_albedo(nv, r, metallic, albedo, shading.spec_lut(), s["specular"],
                                          s["specular_color"]), rel=3e-3, what="S(v)")


def test_specular_factor_scales_the_dielectric_lobe_linearly():
    # shade(k) = shade(0) + k (shade(1) - shade(0)) in every mode (F_d and max3 F_d are linear in k);
    # for a dielectric shade(0) is the Lambert term alone; a metal's lobe is the same whatever k.
    rng = np.random.default_rng(21)
    k = 100
    n = unit(rng, k)
    v, d = toward(rng, n, 0.7), toward(rng, n, 0.7)
    albedo, r = rng.uniform(0, 1, (k, 3)), rng.uniform(0.1, 1, k)
    e, c = rng.uniform(0, 2, (k, 3)), rng.uniform(0, 2, (k, 3))
    coeffs = rng.uniform(0, 1, (k, 9, 3))
    for metallic in (np.zeros(k), rng.uniform(0, 1, k)):
        modes = {
            "flat": lambda f, m=metallic: shading.shade_flat(albedo, m, r, n, v, e, specular_factor=f),
            "sh": lambda f, m=metallic: shading.shade_sh(albedo, m, r, n, v, coeffs, specular_factor=f),
            "dominant": lambda f, m=metallic: shading.shade_dominant(albedo, m, r, n, n, v, e, d, specular_factor=f),
            "ad": lambda f, m=metallic: shading.shade_ad(albedo, m, r, n, v, e, c, d, specular_factor=f),
        }
        for name, shade in modes.items():
            s0, s1 = shade(0.0), shade(1.0)
            np.testing.assert_allclose(shade(0.3), s0 + 0.3 * (s1 - s0), rtol=1e-12, atol=1e-14, err_msg=name)
    kd = albedo / np.pi
    np.testing.assert_allclose(shading.shade_flat(albedo, np.zeros(k), r, n, v, e, specular_factor=0.0), kd * e,
                               rtol=1e-12)
    np.testing.assert_allclose(shading.shade_ad(albedo, np.zeros(k), r, n, v, e, c, d, specular_factor=0.0),
                               kd * (np.pi * e + c * np.maximum(np.sum(n * d, 1), 0)[:, None]), rtol=1e-12)
    metal = np.ones(k)
    np.testing.assert_allclose(shading.specular_ambient(n, v, albedo, metal, r, 0.0),
                               shading.specular_ambient(n, v, albedo, metal, r, 1.0), rtol=1e-12)
