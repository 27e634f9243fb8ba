"""GLSL SH L2 irradiance (shaders/include/sh.glsl) against its numpy twin baker.sh.irradiance.

A micro-render: every pixel of a 32 x 32 float target decodes an octahedral normal covering the
whole sphere, evaluates sh_irradiance and writes the normal and E to two RGBA32F attachments.
"""

from __future__ import annotations

import numpy as np
import pytest

from baker import sh
from viewer.context import release_framebuffer
from viewer.shaders import load_program, set_uniforms

SIZE = 32  # pixels per side of the probe target
REL_TOL = 1e-4  # max |E_gl - E_np| relative to max |E_np|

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
// Octahedral map of [-1, 1]^2 onto the sphere (every direction, both hemispheres).
vec3 octahedral(vec2 p)
{
    vec3 n = vec3(p, 1.0 - abs(p.x) - abs(p.y));
    if (n.z < 0.0) n.xy = (1.0 - abs(n.yx)) * sign(n.xy);
    return normalize(n);
}
void main()
{
    vec3 n = octahedral(gl_FragCoord.xy / u_size * 2.0 - 1.0);
    f_normal = vec4(n, 1.0);
    f_irradiance = vec4(sh_irradiance(u_sh, n), 1.0);
}
#endif
"""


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
    # DESIGN.md: check the basis sign numerically with a light from +x.
    coeffs = sh.project_delta(np.array([1.0, 0.0, 0.0]), np.ones(3))
    normals, e_gl = probe(coeffs)
    brightest = normals[np.argmax(e_gl[:, 0])]
    assert brightest[0] > 0.95
    # A unit delta's L2 irradiance along its own direction: sum_l A_l (2l + 1) / 4 pi = 1.0625.
    assert 1.0 < e_gl[:, 0].max() <= 1.0625 + 1e-4
