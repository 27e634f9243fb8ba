"""GLSL SH L2 irradiance (shaders/include/sh.glsl) against its numpy twin baker.sh.irradiance,
and the packed SH lightmap (viewer.resources.pack_sh, 7 RGBA layers) read back by sh_lightmap_coeffs.

A micro-render: every pixel of a 32 x 32 float target decodes an octahedral normal covering the
whole sphere, evaluates sh_irradiance and writes the normal and E to two RGBA32F attachments.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_scene, material, quad

from baker import sh
from baker.bakefolder import AtlasMesh, Bake
from viewer.context import release_framebuffer
from viewer.resources import LIGHTMAP_LAYERS, SceneResources, pack_sh, unpack_sh
from viewer.shaders import load_program, set_uniforms

SIZE = 32  # pixels per side of the probe target
REL_TOL = 1e-4  # max |E_gl - E_np| relative to max |E_np|
LM_W, LM_H = 4, 2  # texels of the packed-lightmap probe's SH map

# Octahedral map of [-1, 1]^2 onto the sphere (every direction, both hemispheres), for both probes.
OCTAHEDRAL_GLSL = """vec3 octahedral(vec2 p)
{
    vec3 n = vec3(p, 1.0 - abs(p.x) - abs(p.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * sign(n.xy);
    return normalize(n);
}"""

PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#include "include/sh.glsl"
uniform vec3 u_sh[9];
uniform vec2 u_size;
layout(location = 0) out vec4 f_normal;
layout(location = 1) out vec4 f_irradiance;
OCTAHEDRAL
void main()
{
    vec3 n = octahedral(gl_FragCoord.xy / u_size * 2.0 - 1.0);
    f_normal = vec4(n, 1.0);
    f_irradiance = vec4(sh_irradiance(u_sh, n), 1.0);
}
#endif
""".replace("OCTAHEDRAL", OCTAHEDRAL_GLSL)


@pytest.fixture
def probe(ctx, tmp_path):
    """coefficients (9, 3) -> (normals (N, 3), E_gl (N, 3)) rendered on the GPU."""
    (tmp_path / "probe.glsl").write_text(PROBE)
    prog = load_program(ctx, tmp_path / "probe.glsl")
    targets = [ctx.texture((SIZE, SIZE), 4, dtype="f4") for _ in range(2)]
    fbo = ctx.framebuffer(targets)
    vao = ctx.vertex_array(prog, [])

    def run(coeffs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        set_uniforms(prog, {"u_sh": coeffs.astype(np.float32), "u_size": (SIZE, SIZE)})
        fbo.use()
        fbo.clear()
        vao.render(vertices=3)
        out = [np.frombuffer(t.read(), np.float32).reshape(-1, 4)[:, :3] for t in targets]
        return out[0], out[1]

    yield run
    release_framebuffer(fbo)
    for obj in (vao, *targets, prog):
        obj.release()


def test_glsl_irradiance_matches_numpy_twin(probe):
    rng = np.random.default_rng(7)
    coeffs = rng.normal(0.0, 1.0, (9, 3))
    normals, e_gl = probe(coeffs)
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-5)
    assert normals[:, 2].min() < -0.9 and normals[:, 2].max() > 0.9  # both hemispheres sampled
    e_np = sh.irradiance(coeffs.astype(np.float32).astype(np.float64), normals.astype(np.float64))
    err = np.abs(e_gl - e_np).max() / np.abs(e_np).max()
    assert err < REL_TOL, f"max relative error {err:.2e}"


@pytest.mark.parametrize("k", range(9))
def test_each_coefficient_alone(probe, k):
    # One basis function at a time: an order or sign slip in one coefficient cannot hide.
    coeffs = np.zeros((9, 3))
    coeffs[k] = (1.0, 0.5, 2.0)
    normals, e_gl = probe(coeffs)
    e_np = sh.irradiance(coeffs, normals.astype(np.float64))
    assert np.abs(e_gl - e_np).max() < REL_TOL * np.abs(e_np).max()


def test_light_from_plus_x_lights_the_plus_x_normal(probe):
    # docs/design.md §3.1: check the basis sign numerically with a light from +x.
    coeffs = sh.project_delta(np.array([1.0, 0.0, 0.0]), np.ones(3))
    normals, e_gl = probe(coeffs)
    brightest = normals[np.argmax(e_gl[:, 0])]
    assert brightest[0] > 0.95
    # A unit delta's L2 irradiance along its own direction: sum_l A_l (2l + 1) / 4 pi = 1.0625.
    assert 1.0 < e_gl[:, 0].max() <= 1.0625 + 1e-4


LIGHTMAP_PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#include "include/sh.glsl"
uniform sampler2DArray u_lightmap;
uniform vec2 u_size;
uniform vec2 u_lightmap_size;
layout(location = 0) out vec4 f_normal;
layout(location = 1) out vec4 f_irradiance;
OCTAHEDRAL
void main()
{
    vec3 n = octahedral(gl_FragCoord.xy / u_size * 2.0 - 1.0);
    // pixel (x, y) reads lightmap texel (x mod W, y mod H) at its centre: bilinear returns it exactly
    vec2 texel = mod(floor(gl_FragCoord.xy), u_lightmap_size);
    f_normal = vec4(n, 1.0);
    f_irradiance = vec4(sh_irradiance_lightmap(u_lightmap, (texel + 0.5) / u_lightmap_size, n), 1.0);
}
#endif
""".replace("OCTAHEDRAL", OCTAHEDRAL_GLSL)


def test_pack_sh_round_trips():
    rng = np.random.default_rng(3)
    coeffs = rng.normal(0.0, 1.0, (5, 3, 9, 3))
    packed = pack_sh(coeffs)
    assert packed.shape == (5, 3, LIGHTMAP_LAYERS, 4) == (5, 3, 7, 4)
    np.testing.assert_array_equal(unpack_sh(packed), coeffs)
    np.testing.assert_array_equal(packed[..., -1, -1], 0.0)  # the 28th slot is padding
    # coefficient-major: slot 3 k + c, so texel j holds coefficients 4 j / 3 ...; GLSL sh_unpack mirrors it
    np.testing.assert_array_equal(packed[0, 0].reshape(-1)[:27], coeffs[0, 0].reshape(-1))
    with pytest.raises(ValueError):
        pack_sh(np.zeros((2, 9, 4)))
    with pytest.raises(ValueError):
        unpack_sh(np.zeros((2, 9, 3)))


@pytest.mark.parametrize("precision", ["f2", "f4"])
def test_packed_lightmap_irradiance_matches_numpy_twin(ctx, tmp_path, precision):
    # The viewer's own upload (SceneResources) of a map whose every texel and coefficient differ,
    # read by sh_lightmap_coeffs and evaluated by sh_irradiance, against baker.sh.irradiance.
    rng = np.random.default_rng(5)
    coeffs = rng.normal(0.0, 1.0, (LM_H, LM_W, 9, 3)).astype(np.float32)
    if precision == "f2":
        coeffs = coeffs.astype(np.float16).astype(np.float32)
    q = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0)
    scene = make_scene([q], [material((1, 1, 1))], [])
    bake = Bake(None, {}, coeffs, [AtlasMesh(np.arange(4, dtype=np.int32), q.indices, q.uv0.copy())])
    res = SceneResources(ctx, scene, bake, precision=precision)
    (tmp_path / "probe.glsl").write_text(LIGHTMAP_PROBE)
    prog = load_program(ctx, tmp_path / "probe.glsl")
    targets = [ctx.texture((SIZE, SIZE), 4, dtype="f4") for _ in range(2)]
    fbo = ctx.framebuffer(targets)
    vao = ctx.vertex_array(prog, [])
    try:
        tex = res.lightmap_texture("sh")
        assert (tex.width, tex.height, tex.layers, tex.dtype) == (LM_W, LM_H, LIGHTMAP_LAYERS, precision)
        tex.use(0)
        set_uniforms(prog, {"u_lightmap": 0, "u_size": (SIZE, SIZE), "u_lightmap_size": (LM_W, LM_H)})
        fbo.use()
        fbo.clear()
        vao.render(vertices=3)
        normals, e_gl = (np.frombuffer(t.read(), np.float32).reshape(SIZE, SIZE, 4)[..., :3] for t in targets)
    finally:
        release_framebuffer(fbo)
        for obj in (vao, *targets, prog):
            obj.release()
        res.release()
    texel_coeffs = np.tile(coeffs, (SIZE // LM_H, SIZE // LM_W, 1, 1)).astype(np.float64)  # pixel (x, y) -> texel
    e_np = sh.irradiance(texel_coeffs, normals.astype(np.float64))
    err = np.abs(e_gl - e_np).max() / np.abs(e_np).max()
    assert err < REL_TOL, f"max relative error {err:.2e}"

