"""Baked reflection probes (docs/reflections.md; baker/reflections.py, shaders/include/reflections.glsl).

The bake side against independent estimates: the octahedral map's solid angles, the GGX
prefilter against Karis's importance-sampled loop (Monte Carlo), the split sum's environment BRDF
(the LUT's scale and bias) against a Monte Carlo directional albedo. The GLSL functions against
their numpy twins. The renderer (headless EGL, the session context) on hand-built scenes: a pixel
outside every box, the camera inside a box, roughness 0 and 1, two overlapping boxes; and a tiny
bake with probes inside geometry (moved, refused, one line each)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import constant_sh, make_bake, make_scene, quad
from glprobe import MicroRender

from baker import brdf
from baker import reflections as refl
from baker.color import LUMINANCE
from baker.errors import DirlightError
from baker.reflections import BakedProbe, ReflectionSet
from baker.scene import Camera, Material, ReflectionProbe
from baker.variant import Base, Variant
from viewer.shaders import set_uniforms

MC_SAMPLES = 200_000  # Monte Carlo samples per estimate


def test_octahedral_map_round_trips_and_its_solid_angles_sum_to_the_sphere():
    d, dw = refl.texel_grid(32)
    assert np.abs(refl.oct_decode(refl.oct_encode(d)) - d).max() < 1e-12
    assert np.isclose(dw.sum(), 4 * np.pi)
    # the upper hemisphere (+y) is the map's inner diamond: half the sphere; the texels whose
    # centres lie on the diamond's edge (y = 0) are cut in two by it
    y = d[..., 1]
    assert np.isclose(dw[y > 1e-9].sum() + 0.5 * dw[np.abs(y) <= 1e-9].sum(), 2 * np.pi, rtol=2e-3)
    # the solid angles before normalising: dx dy |d|_1^3 integrates to 4 pi already
    raw = (2.0 / 256) ** 2 * np.sum(np.abs(refl.texel_grid(256)[0]), -1) ** 3
    assert np.isclose(raw.sum(), 4 * np.pi, rtol=1e-3)


def _env(x: np.ndarray) -> np.ndarray:
    """A smooth test environment: 1 + 3 max(0, x.a)^8."""
    a = np.array([0.3, 0.8, 0.52])
    return 1 + 3 * np.maximum(x @ (a / np.linalg.norm(a)), 0) ** 8


def _karis_mc(r: np.ndarray, roughness: float, rng) -> tuple[float, float]:
    """Karis 2013's prefilter loop with n = v = r: H ~ GGX, L = reflect(-V, H),
    sum L(l) n.l / sum n.l -> (estimate, its standard error)."""
    a = float(brdf.alpha(roughness))
    u1, u2 = rng.random(MC_SAMPLES), rng.random(MC_SAMPLES)
    ct = np.sqrt((1 - u1) / (1 + (a * a - 1) * u1))
    st, ph = np.sqrt(1 - ct * ct), 2 * np.pi * u2
    t = np.cross(r, [0.0, 0.0, 1.0] if abs(r[2]) < 0.9 else [1.0, 0.0, 0.0])
    t /= np.linalg.norm(t)
    b = np.cross(r, t)
    h = (st * np.cos(ph))[:, None] * t + (st * np.sin(ph))[:, None] * b + ct[:, None] * r
    l_dir = 2 * (h @ r)[:, None] * h - r
    nl = np.maximum(l_dir @ r, 0)
    x = _env(l_dir) * nl
    est = x.sum() / nl.sum()
    se = np.std(x - est * nl) / np.mean(nl) / np.sqrt(MC_SAMPLES)  # ratio estimator's error
    return float(est), float(se)


@pytest.mark.parametrize("roughness", [0.25, 0.5, 1.0])
def test_prefilter_matches_karis_importance_sampling(roughness):
    rng = np.random.default_rng(7)
    src = _env(refl.texel_grid(64)[0].reshape(-1, 3)).reshape(64, 64, 1).repeat(3, -1)
    out = refl.prefilter(refl.downsample(src, 32), 16, roughness)
    dirs = refl.texel_grid(16)[0]
    for j, i in ((3, 5), (8, 8), (12, 2), (1, 14)):
        est, se = _karis_mc(dirs[j, i], roughness, rng)
        # 4 standard errors + 0.5% for the 32^2 source's discretisation of the lobe
        assert abs(out[j, i, 0] - est) < 4 * se + 5e-3 * est, (j, i, out[j, i, 0], est, se)


@pytest.mark.parametrize("i_nv,i_r", [(28, 9), (16, 19), (6, 31)])
def test_split_sum_scale_and_bias_match_monte_carlo(i_nv, i_r):
    """The environment BRDF half: int f_spec n.l dl with Schlick F = F0 + (1 - F0)(1 - v.h)^5 is
    F0 A + B, the LUT's (scale, bias), for F0 = 0.04 and 1 (GGX-importance MC), at table nodes."""
    nv, roughness = (i_nv + 0.5) / brdf.SPEC_LUT_SIZE, (i_r + 0.5) / brdf.SPEC_LUT_SIZE
    rng = np.random.default_rng(3)
    a = float(brdf.alpha(roughness))
    u1, u2 = rng.random(MC_SAMPLES), rng.random(MC_SAMPLES)
    ct = np.sqrt((1 - u1) / (1 + (a * a - 1) * u1))
    st, ph = np.sqrt(1 - ct * ct), 2 * np.pi * u2
    h = np.stack([st * np.cos(ph), st * np.sin(ph), ct], 1)
    v = np.array([np.sqrt(1 - nv * nv), 0, nv])
    vh = h @ v
    l_dir = 2 * vh[:, None] * h - v
    nl = l_dir[:, 2]
    ok = (nl > 0) & (vh > 0)
    # pdf(l) = D n.h / (4 v.h): f n.l / pdf = Vis F n.l 4 v.h / n.h
    g = np.where(ok, brdf.smith_vis(nl, nv, a) * np.maximum(nl, 0) * 4 * vh / ct, 0)
    w = (1 - np.clip(vh, 0, 1)) ** 5
    terms = brdf.lut_lookup(brdf.specular_lut(), nv, roughness)
    for f0 in (0.04, 1.0):
        x = g * (f0 + (1 - f0) * w)
        est, se = x.mean(), x.std() / np.sqrt(MC_SAMPLES)
        assert abs(f0 * terms[0] + terms[1] - est) < 4 * se + 2e-3 * est, (f0, terms, est)


def test_levels_pack_and_prefilter_keep_a_constant():
    levels = refl.prefilter_levels(np.full((32, 32, 3), 0.7, np.float32))
    assert [lv.shape[0] for lv in levels] == [32, 16, 8, 4]
    for lv in levels:
        assert np.allclose(lv, 0.7, rtol=1e-5)
    back = refl.unpack_levels(refl.pack_levels(levels))
    assert all(np.array_equal(a, b) for a, b in zip(levels, back, strict=True))


# ---------------------------------------------------------------- GLSL twins
PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#include "include/shading.glsl"
#define PROBE_COUNT 1
#include "include/reflections.glsl"
uniform sampler2D u_in0;
uniform sampler2D u_in1;
#if defined PROBE_parts
uniform sampler2D u_in2;
uniform sampler2D u_in3;
uniform sampler2D u_in4;
uniform sampler2D u_in5;
uniform sampler2D u_in6;
uniform sampler2D u_spec_lut;
#endif
out vec4 f;
void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 a = texelFetch(u_in0, px, 0).xyz, b = texelFetch(u_in1, px, 0).xyz;
#if defined PROBE_parts
    vec4 i0 = texelFetch(u_in0, px, 0), i1 = texelFetch(u_in1, px, 0), i2 = texelFetch(u_in2, px, 0);
    Surface s = make_surface(i0.xyz, i0.xyz, i1.xyz, i2.rgb, i0.w, i1.w, 1.0);
    vec3 la, ld;
    ad_probe_parts(s, texelFetch(u_in6, px, 0).xyz, texelFetch(u_in3, px, 0).rgb, texelFetch(u_in4, px, 0).rgb,
                   texelFetch(u_in5, px, 0).xyz, u_spec_lut, la, ld);
    f = vec4(la + ld, 1.0);
#elif defined PROBE_oct
    f = vec4(oct_encode(normalize(a)), 0.0, 1.0);
#elif defined PROBE_weight
    f = vec4(probe_box_weight(a, u_probe_min[0], u_probe_max[0], u_probe_blend[0]), 0.0, 0.0, 1.0);
#elif defined PROBE_parallax
    f = probe_parallax_ratio(a, normalize(b), u_probe_min[0], u_probe_max[0], u_probe_pos[0]);
#endif
}
#endif
"""
SIZE = 16


@pytest.fixture
def twin(ctx, tmp_path):
    mr = MicroRender(ctx, tmp_path, PROBE, SIZE)
    yield mr
    mr.release()


BOX = (np.array([-1.0, 0.0, -2.0]), np.array([2.0, 3.0, 1.0]), np.array([0.2, 1.1, -0.4]), 0.5)


def _box_uniforms(prog):
    lo, hi, pos, blend = BOX
    values = {"u_probe_min": lo.astype(np.float32), "u_probe_max": hi.astype(np.float32),
              "u_probe_pos": pos.astype(np.float32), "u_probe_blend": np.float32([blend])}
    set_uniforms(prog, {k: v for k, v in values.items() if k in prog})


def test_glsl_octahedral_weight_and_parallax_match_their_twins(twin):
    rng = np.random.default_rng(5)
    n = SIZE * SIZE
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    gl = twin.run("oct", [d])[:, :2]
    assert np.abs(gl - refl.oct_encode(d)).max() < 1e-5
    lo, hi, pos, blend = BOX
    p = rng.uniform(lo - 0.8, hi + 0.8, (n, 3))
    gl = twin.run("weight", [p], setup=_box_uniforms)[:, 0]
    want = refl.box_weight(p, lo, hi, blend)
    assert np.abs(gl - want).max() < 1e-5 and (want == 1).any() and (want == 0).any() and ((want > 0) & (want < 1)).any()
    p = rng.uniform(lo, hi, (n, 3))  # inside the box: the ray leaves it
    gl = twin.run("parallax", [p, d], setup=_box_uniforms)
    want_dir, want_ratio = refl.parallax_lookup(p, d, lo, hi, pos)
    assert np.abs(gl[:, :3] - want_dir).max() < 1e-4
    assert (np.abs(gl[:, 3] - want_ratio) / np.maximum(want_ratio, 1)).max() < 1e-4  # the distance ratio t / l


def _toward(rng, n, spread):
    v = n + spread * rng.normal(size=n.shape)
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    flip = np.sum(v * n, 1) < 0.05
    v[flip] = n[flip]
    return v


def test_glsl_ad_probe_parts_match_the_numpy_twin(twin, ctx):
    """The whole ad+probes shading of random surfaces under one probe with smooth, different
    levels, points inside, near and outside its box: GLSL against viewer.shading.ad_probe_parts
    with baker.reflections.probe_radiance (the lookup's trilinear filter is llvmpipe's: 1%)."""
    from viewer import shading
    from viewer.passes.reflections import ReflectionProbes

    rng = np.random.default_rng(11)
    n_px = SIZE * SIZE
    nrm = rng.normal(size=(n_px, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    v = _toward(rng, nrm, 0.8)
    d = _toward(rng, nrm, 1.0)
    rough, metal = rng.uniform(0.0, 1.0, n_px), rng.uniform(0, 1, n_px)
    albedo, amb, dirl = rng.uniform(0, 1, (n_px, 3)), rng.uniform(0.05, 1, (n_px, 3)), rng.uniform(0, 2, (n_px, 3))
    lo, hi, pos, blend = BOX
    p = rng.uniform(lo - 0.6, hi + 0.6, (n_px, 3))
    levels = []
    for m, size in enumerate(refl.level_sizes(32)):
        dirs = refl.texel_grid(size)[0]
        val = 1.0 + 0.5 * m + 0.4 * np.stack([dirs[..., 0], dirs[..., 1] ** 2, dirs[..., 2]], -1)
        levels.append(val.astype(np.float16).astype(np.float32))
    probe = BakedProbe(position=pos, box_min=lo, box_max=hi, blend=blend, levels=levels,
                       roughness=refl.level_roughness(len(levels)), sh=constant_sh([0.6, 0.5, 0.4]).astype(np.float64),
                       sun_sh=np.zeros((9, 3)))
    probe.sh[1:4] = [[0.1, 0.1, 0.1], [0.3, 0.2, 0.1], [-0.1, 0, 0.1]]  # a directional irradiance
    gpu = ReflectionProbes(ctx, ReflectionSet([probe]))
    lut = ctx.texture((brdf.SPEC_LUT_SIZE,) * 2, brdf.LUT_CHANNELS, shading.spec_lut().astype(np.float32).tobytes(),
                      dtype="f4")
    lut.repeat_x = lut.repeat_y = False

    def setup(prog):
        lut.use(10)
        set_uniforms(prog, {"u_spec_lut": 10, **gpu.units()})
        gpu.bind(prog, sun_in_pair=False)

    try:
        inputs = [np.c_[nrm, rough], np.c_[v, metal], albedo, amb, dirl, d, p]
        gl = twin.run("parts", [x.astype(np.float32) for x in inputs], setup=setup)[:, :3]
    finally:
        gpu.release()
        lut.release()
    r = shading.reflect(-v, nrm)
    q = r if shading.PROBE_NORM_AT_R else nrm  # the normalisation's irradiances along r
    e_pix = (np.pi * amb + dirl * np.maximum(np.sum(q * d, 1), 0)[:, None]) @ LUMINANCE
    cr = shading.clamp_roughness(rough)
    pr, w = refl.probe_radiance(ReflectionSet([probe]), p, q, r, cr, e_pix, norm=shading.PROBE_NORM_RANGE,
                                fade=shading.PROBE_ROUGHNESS_FADE)
    la, ld = shading.ad_probe_parts(albedo, metal, rough, nrm, v, amb, dirl, d, pr, w)
    want = la + ld
    assert (w == 1).any() and (w == 0).any() and ((w > 0) & (w < 1)).any()
    assert ((cr > 0.5) & (cr < 0.7) & (w > 0)).any()  # some pixels inside the box are in the roughness fade
    err = np.abs(gl - want) / np.maximum(np.abs(want), 1e-2)
    assert err.max() < 1e-2, err.max()


def test_distance_ratio_is_the_pixels_distance_to_the_box_over_the_probes():
    """Box [-1, 1]^3 around its capture point at the origin: a ray from the centre has t = l
    (ratio 1); from x = 0.5 along +x it leaves at x = 1 after t = 0.5, 1 from the probe (0.5);
    from x = -0.5 along +x, t = 1.5 (1.5: the lookup keeps the pixel's own roughness, min(1, .))."""
    lo, hi, c = np.full(3, -1.0), np.full(3, 1.0), np.zeros(3)
    p = np.array([[0.0, 0, 0], [0.5, 0, 0], [-0.5, 0, 0], [0.5, 0.5, 0]])
    r = np.array([[0.0, 1, 0], [1.0, 0, 0], [1.0, 0, 0], [0.0, 1, 0]])
    want = [1.0, 0.5, 1.5, 0.5 / np.hypot(0.5, 1.0)]
    assert np.allclose(refl.parallax_lookup(p, r, lo, hi, c)[1], want)


def test_parallax_hits_the_box_face():
    """From the box's centre the lookup is the reflection itself; from elsewhere it points at
    where the ray leaves the box (here: the floor y = 0 straight below an off-centre point)."""
    lo, hi = np.array([-1.0, 0, -1]), np.array([1.0, 2, 1])
    c = np.array([0.0, 1, 0])
    r = np.array([[0.6, -0.8, 0.0]])
    assert np.allclose(refl.parallax_lookup(c[None], r, lo, hi, c)[0], r)
    p = np.array([[0.5, 1.0, 0.5]])
    d, _ = refl.parallax_lookup(p, np.array([[0.0, -1, 0]]), lo, hi, c)
    want = np.array([0.5, -1.0, 0.5]) / np.linalg.norm([0.5, -1.0, 0.5])
    assert np.allclose(d[0], want)


# ---------------------------------------------------------------- the renderer
def _floor_scene(roughness: float, size=(64, 48)):
    mat = Material("floor", np.array([0.6, 0.6, 0.6]), np.zeros(3), roughness=roughness)
    floor = quad([0, 0, 0], [4, 0, 0], [0, 0, -4], 0, "floor")  # normal +y
    cam = Camera("c", np.array([0.0, 1.5, 3.0]), np.array([0.0, 0.0, 0.0]), 60.0)
    scene = make_scene([floor], [mat], [cam], size=size)
    bake = make_bake(scene, [constant_sh([0.5, 0.5, 0.5])])
    return scene, bake, cam


def _probe(value, box_min, box_max, position, levels=5, blend=0.25) -> BakedProbe:
    """A probe whose every level is a constant (value: one number, or one per level)."""
    vals = np.broadcast_to(np.asarray(value, np.float64), (levels,))
    imgs = [np.full((64 >> m, 64 >> m, 3), vals[m], np.float32) for m in range(levels)]
    return BakedProbe(position=np.asarray(position, np.float64), box_min=np.asarray(box_min, np.float64),
                      box_max=np.asarray(box_max, np.float64), blend=blend, levels=imgs,
                      roughness=refl.level_roughness(levels), sh=constant_sh([vals[0]] * 3).astype(np.float64),
                      sun_sh=np.zeros((9, 3)))


def _name_probes(scene, bake) -> None:
    """The scene names the [[reflection_probe]] entries its bake holds (a +probes variant needs both)."""
    scene.reflection_probes = [ReflectionProbe(position=p.position, box_min=p.box_min, box_max=p.box_max, blend=p.blend)
                               for p in bake.reflections.probes]


def _render(ctx, scene, bake, cam, mode, probes=None, highlight=None, norm=None, fade=None, distance_roughness=False,
            nested=True):
    from viewer.camera import View
    from viewer.options import FrameOptions
    from viewer.renderer import Renderer
    from viewer.shot import render_view

    bake.reflections = ReflectionSet(list(probes or []))
    _name_probes(scene, bake)
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, Variant.parse(mode), deferred=False))  # mode exactly
    try:
        if highlight is not None:
            r.probes.highlight = highlight
        if norm is not None:
            r.probes.norm = norm
        if fade is not None:
            r.probes.fade = fade
        r.probes.distance_roughness = distance_roughness  # off unless a test asks: its lookups are the plain lod
        r.probes.nested = nested
        return render_view(r, View.from_camera(cam), scene.render_size, 1).astype(np.float64)
    finally:
        r.release()


ROOM = ([-5.0, -1.0, -5.0], [5.0, 5.0, 5.0], [0.0, 1.0, 0.0])  # a box around the floor and the camera


def test_a_pixel_outside_every_box_is_the_pairs_specular(ctx):
    scene, bake, cam = _floor_scene(0.3)
    ad = _render(ctx, scene, bake, cam, "ad")
    far = _probe(9.0, [20, 0, 20], [21, 1, 21], [20.5, 0.5, 20.5])
    assert np.allclose(_render(ctx, scene, bake, cam, "ad+probes", [far]), ad, rtol=1e-5, atol=1e-7)
    with pytest.raises(DirlightError, match="reflection_probe"):  # none at all: refused, not drawn as ad
        _render(ctx, scene, bake, cam, "ad+probes", [])
    near = _render(ctx, scene, bake, cam, "ad+probes", [_probe(9.0, *ROOM)])
    assert (near > ad + 1e-3).all(axis=-1).mean() > 0.3  # the floor (the lower part of the frame) changes


def test_camera_inside_a_box_the_probe_replaces_the_ambient_specular(ctx):
    """Inside the box (weight 1), normalisation off, the highlight dropped: ad+probes - ad =
    S(v) (P - a), linear in the probe's radiance P: (P1 - a) / (P2 - a) at every floor pixel."""
    scene, bake, cam = _floor_scene(0.4)
    a = float(bake.maps["ambient"][0, 0, 0])
    ad = _render(ctx, scene, bake, cam, "ad")
    one = _render(ctx, scene, bake, cam, "ad+probes", [_probe(2.0, *ROOM)], highlight=(0, 0), norm=(1, 1))
    two = _render(ctx, scene, bake, cam, "ad+probes", [_probe(4.0, *ROOM)], highlight=(0, 0), norm=(1, 1))
    floor = (ad > 1e-3).all(-1)
    assert floor.mean() > 0.3 and np.isfinite(one).all()
    ratio = (one - ad)[floor] / (two - ad)[floor]
    assert np.allclose(ratio, (2.0 - a) / (4.0 - a), rtol=2e-3), (ratio.min(), ratio.max(), (2.0 - a) / (4.0 - a))


@pytest.mark.parametrize("roughness", [0.0, 1.0])
def test_roughness_0_and_1_read_the_levels_they_should(ctx, roughness):
    """Level m holds 1 + m: roughness r reads lod r (K - 1) (roughness clamped to MIN_ROUGHNESS),
    i.e. the value 1 + lod: the same frame as a probe that holds that value at every level."""
    scene, bake, cam = _floor_scene(roughness)
    lod = max(roughness, brdf.MIN_ROUGHNESS) * 4
    nofade = (2.0, 3.0)  # the lookup at every roughness (the default fades the probes out above 0.5)
    ramp = _render(ctx, scene, bake, cam, "ad+probes", [_probe(1.0 + np.arange(5), *ROOM)], norm=(1, 1), fade=nofade)
    flat = _render(ctx, scene, bake, cam, "ad+probes", [_probe(1.0 + lod, *ROOM)], norm=(1, 1), fade=nofade)
    low = _render(ctx, scene, bake, cam, "ad+probes", [_probe(1.0, *ROOM)], norm=(1, 1), fade=nofade)
    assert np.isfinite(ramp).all() and (ramp >= 0).all()
    floor = (low > 1e-3).all(-1)
    assert np.allclose(ramp[floor], flat[floor], rtol=5e-3, atol=1e-5)
    if roughness == 1.0:  # the coarsest level, far from the finest
        assert (ramp[floor] > low[floor] + 1e-3).all()


@pytest.mark.parametrize("roughness, share", [(0.3, 1.0), (0.6, 0.5), (0.8, 0.0)])
def test_the_probes_share_fades_out_with_roughness(ctx, roughness, share):
    """Below the fade (0.5-0.7) the probe replaces the ambient specular in full, in its middle by
    half, above it not at all (the frame is ad's): ad+probes - ad is that share of the full change."""
    scene, bake, cam = _floor_scene(roughness)
    ad = _render(ctx, scene, bake, cam, "ad")
    full = _render(ctx, scene, bake, cam, "ad+probes", [_probe(4.0, *ROOM)], norm=(1, 1), fade=(2.0, 3.0))
    faded = _render(ctx, scene, bake, cam, "ad+probes", [_probe(4.0, *ROOM)], norm=(1, 1))
    floor = np.abs(full - ad).max(-1) > 1e-3
    assert floor.mean() > 0.3
    got = (faded - ad)[floor] / (full - ad)[floor]
    assert np.allclose(got, share, atol=2e-3), (got.min(), got.max())


def test_two_overlapping_boxes_blend_without_a_step(ctx):
    """Box A (x < 0.2) holds P = 1, box B (x > -0.2) P = 3, each fading over 0.4 m outside: from A through the overlap into B
    the probe part changes by the full step, yet between neighbouring pixels by at most a quarter
    of it (a hard switch would jump by all of it in one pixel)."""
    scene, bake, cam = _floor_scene(0.5, size=(160, 120))
    a_box = _probe(1.0, [-5, -1, -5], [0.2, 5, 5], [-1.0, 1.0, 0.0], blend=0.4)
    b_box = _probe(3.0, [-0.2, -1, -5], [5, 5, 5], [1.0, 1.0, 0.0], blend=0.4)
    kw = dict(highlight=(0, 0), norm=(1, 1))
    ad = _render(ctx, scene, bake, cam, "ad")
    both = _render(ctx, scene, bake, cam, "ad+probes", [a_box, b_box], **kw)
    only_a = _render(ctx, scene, bake, cam, "ad+probes", [_probe(1.0, *ROOM)], **kw)
    only_b = _render(ctx, scene, bake, cam, "ad+probes", [_probe(3.0, *ROOM)], **kw)
    row = both.shape[0] * 3 // 4  # a row of floor in front of the camera
    part = (both - ad)[row, :, 1]
    step = (only_b - only_a)[row, :, 1]
    assert part[5] < part[-5] and np.isclose(part[5], (only_a - ad)[row, 5, 1], rtol=1e-2)
    assert np.isclose(part[-5], (only_b - ad)[row, -5, 1], rtol=1e-2)
    jump = np.abs(np.diff(part)).max()
    assert jump < 0.25 * np.median(step), (jump, np.median(step))


def test_a_small_influence_box_inside_a_large_one_takes_over_inside_it(ctx):
    """Probe L (P = 1) covers the room; probe S (P = 3, listed second: the order is by influence
    volume, not by index) shares L's parallax box but is used only where x < 0 (its influence box),
    fading over 0.4 m. Nested: left of x = 0 the frame is S's alone, right of x = 0.4 L's alone, and
    no step between neighbouring pixels. Averaged (nested off): left of x = 0 the two weigh 1 each,
    so the frame is that of one probe holding their mean, 2."""
    scene, bake, cam = _floor_scene(0.5, size=(160, 120))
    large = _probe(1.0, *ROOM)
    small = _probe(3.0, *ROOM, blend=0.4)
    small.influence_min, small.influence_max = np.array([-5.0, -1.0, -5.0]), np.array([0.0, 5.0, 5.0])
    kw = dict(highlight=(0, 0), norm=(1, 1))
    ad = _render(ctx, scene, bake, cam, "ad")
    only = {v: _render(ctx, scene, bake, cam, "ad+probes", [_probe(v, *ROOM)], **kw) for v in (1.0, 2.0, 3.0)}
    nested = _render(ctx, scene, bake, cam, "ad+probes", [large, small], **kw)
    averaged = _render(ctx, scene, bake, cam, "ad+probes", [large, small], nested=False, **kw)
    row = nested.shape[0] * 3 // 4
    part, step = (nested - ad)[row, :, 1], (only[3.0] - only[1.0])[row, :, 1]
    left, right = slice(5, 40), slice(-40, -5)  # x well below 0, well above 0.4 (the camera faces -z from x = 0)
    assert np.allclose(nested[row, left], only[3.0][row, left], rtol=1e-2, atol=1e-4)
    assert np.allclose(nested[row, right], only[1.0][row, right], rtol=1e-2, atol=1e-4)
    assert np.allclose(averaged[row, left], only[2.0][row, left], rtol=1e-2, atol=1e-4)
    assert np.allclose(averaged[row, right], only[1.0][row, right], rtol=1e-2, atol=1e-4)
    assert np.abs(np.diff(part)).max() < 0.25 * np.median(step)


def test_meshes_the_probes_cannot_reach_draw_without_them_and_look_the_same(ctx, monkeypatch):
    """A glossy floor, a rough back wall (0.9: past the roughness fade) and a glossy panel at
    x = 3..4, outside the small probe's influence (x < 0, blend 0.4): the renderer draws the wall
    with no probe and the panel with the large one only (LightmapPass._probe_vao). The frame equals
    the one drawn with every probe on every mesh to float rounding."""
    from viewer.camera import View
    from viewer.options import FrameOptions
    from viewer.passes.reflections import ReflectionProbes
    from viewer.renderer import Renderer
    from viewer.shot import render_view

    mats = [Material("floor", np.array([0.6, 0.6, 0.6]), np.zeros(3), roughness=0.3),
            Material("wall", np.array([0.6, 0.5, 0.4]), np.zeros(3), roughness=0.9)]
    meshes = [quad([0, 0, 0], [4, 0, 0], [0, 0, -4], 0, "floor"), quad([0, 2, -3.9], [4, 0, 0], [0, 2, 0], 1, "wall"),
              quad([3.5, 1, -2], [0.5, 0, 0], [0, 1, 0], 0, "panel")]
    cam = Camera("c", np.array([0.0, 1.5, 3.0]), np.array([0.0, 0.5, -2.0]), 70.0)
    scene = make_scene(meshes, mats, [cam], size=(96, 72))
    bake = make_bake(scene, [constant_sh([0.5, 0.5, 0.5])] * 3)
    small = _probe(3.0, *ROOM, blend=0.4)
    small.influence_min, small.influence_max = np.array([-5.0, -1.0, -5.0]), np.array([0.0, 5.0, 5.0])
    bake.reflections = ReflectionSet([_probe(1.0, *ROOM), small])
    _name_probes(scene, bake)
    probes = Variant(Base.AD, probes=True)

    def frame():
        r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, probes, deferred=False))
        try:
            img = render_view(r, View.from_camera(cam), scene.render_size, 1).astype(np.float64)
            return img, sorted(r.part("lightmap").program(probes).variants)
        finally:
            r.release()

    fast, variants = frame()
    assert variants == [(), (1,)]  # the wall: none; the panel: the large probe (second in blend order)
    monkeypatch.setattr(ReflectionProbes, "reaching", lambda self, bounds, rough: self.everything)
    full, none = frame()
    assert none == [] and np.isfinite(full).all() and (full > 0).any()
    assert np.allclose(fast, full, rtol=1e-5, atol=1e-7), np.abs(fast - full).max()


def test_the_numpy_twin_nests_by_influence_volume():
    """baker.reflections.probe_radiance (the study's twin): constant probes L = 1 over the room and
    S = 3 used where x < 0. Nested: 3 at x = -1, 1 at x = 1, and weight 1 throughout; averaged: 2
    at x = -1 (the mean of two weights of 1); halfway through S's 0.4 m fade, smoothstep(0.5) = 1/2
    of S over what L leaves: 2 (averaged: (1 + 3 / 2) / 1.5)."""
    large, small = _probe(1.0, *ROOM), _probe(3.0, *ROOM, blend=0.4)
    small.influence_min, small.influence_max = np.array([-5.0, -1.0, -5.0]), np.array([0.0, 5.0, 5.0])
    p = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.2, 0.0, 0.0]])
    up = np.tile([0.0, 1.0, 0.0], (3, 1))
    kw = dict(norm=(1.0, 1.0), fade=(2.0, 3.0), distance_roughness=False)
    for order in ([large, small], [small, large]):
        L, w = refl.probe_radiance(ReflectionSet(order), p, up, up, np.full(3, 0.3), np.ones(3), **kw)
        assert np.allclose(L[:, 0], [3.0, 1.0, 2.0]) and np.allclose(w, 1.0)
    L, w = refl.probe_radiance(ReflectionSet([large, small]), p, up, up, np.full(3, 0.3), np.ones(3), nested=False, **kw)
    assert np.allclose(L[:, 0], [2.0, 1.0, 2.5 / 1.5]) and np.allclose(w, 1.0)


def test_the_influence_box_is_parsed_stored_and_defaults_to_the_parallax_box(tmp_path):
    import json

    from scenegen import quad as plane
    from scenegen import write_scene

    from baker.errors import DirlightError
    from baker.scene import load_scene

    base = ('[sky]\nradiance = [0.4, 0.4, 0.5]\n[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'
            "[[reflection_probe]]\nposition = [0, 1, 0]\nbox_min = [-3, 0, -3]\nbox_max = [3, 3, 3]\n")
    meshes = {"ground": plane([0, 0, 0], [6, 6], 1, "ground")}
    plain = load_scene(write_scene(tmp_path / "a", meshes, base)).reflection_probes[0]
    lo, hi = plain.influence()
    assert np.array_equal(lo, [-3, 0, -3]) and np.array_equal(hi, [3, 3, 3])
    named = load_scene(write_scene(tmp_path / "b", meshes, base + "influence_min = [-1, 0, -1]\ninfluence_max = [1, 2, 1]\n"))
    lo, hi = named.reflection_probes[0].influence()
    assert np.array_equal(lo, [-1, 0, -1]) and np.array_equal(hi, [1, 2, 1])
    for bad, why in (("influence_min = [-1, 0, -1]\n", "both influence_min and influence_max"),
                     ("influence_min = [1, 0, -1]\ninfluence_max = [1, 2, 1]\n", "must exceed influence_min")):
        with pytest.raises(DirlightError, match=why):
            load_scene(write_scene(tmp_path / "c", meshes, base + bad))
    # the bake folder keeps it; a reflections.json written before influence boxes reads the parallax box
    probe = _probe(2.0, *ROOM)
    probe.influence_min, probe.influence_max = np.array([-1.0, 0.0, -1.0]), np.array([1.0, 2.0, 1.0])
    refl.write(tmp_path, ReflectionSet([probe]))
    back = refl.read(tmp_path).probes[0]
    assert np.array_equal(back.influence()[0], [-1, 0, -1]) and np.array_equal(back.influence()[1], [1, 2, 1])
    doc = json.loads((tmp_path / refl.FILE).read_text())
    for m in doc["probes"]:
        del m["influence_min"], m["influence_max"]
    (tmp_path / refl.FILE).write_text(json.dumps(doc))
    old = refl.read(tmp_path).probes[0]
    assert np.array_equal(old.influence()[0], ROOM[0]) and np.array_equal(old.influence()[1], ROOM[1])


# ---------------------------------------------------------------- a bake with probes in geometry
def test_probes_inside_geometry_are_moved_or_refused_with_one_line_each(tmp_path):
    from scenegen import box as solid
    from scenegen import quad as plane
    from scenegen import write_scene

    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake
    from baker.scene import load_scene

    probe = "[[reflection_probe]]\nposition = {}\nbox_min = [-3, 0, -3]\nbox_max = [3, 3, 3]\nresolution = 16\n"
    toml = ("[sky]\nradiance = [0.4, 0.4, 0.5]\n[bake]\ntexel_density = 2\nsamples = 16\nbounces = 1\n"
            '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'
            + probe.format("[-2, 1, -2]")  # free
            + probe.format("[0.95, 1, 0]")  # 5 cm inside the block's +x face
            + probe.format("[0, 1, 0]"))  # at the block's centre, 1 m from every face
    meshes = {"ground": plane([0, 0, 0], [6, 6], 1, "ground"), "block": solid([0, 1, 0], [2, 2, 2], "block")}
    scene = load_scene(write_scene(tmp_path, meshes, toml))
    lines: list[str] = []
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lines.append))
    moved = [x for x in lines if x.startswith("reflection probe 1 ")]
    refused = [x for x in lines if x.startswith("reflection probe 2 ")]
    assert len(moved) == 1 and "moved 0.10 m" in moved[0], lines
    assert len(refused) == 1 and "refused" in refused[0], lines
    assert not [x for x in lines if x.startswith("reflection probe 0 ")]
    assert b.reflections is not None and len(b.reflections) == 2
    assert np.allclose(b.reflections.probes[0].position, [-2, 1, -2])
    assert b.reflections.probes[1].position[0] > 1.0  # out of the block
    assert b.manifest["stats"]["reflections"]["refused"] == 1


def test_walk_key_r_toggles_the_probes_where_the_bake_has_them(ctx):
    from baker.variant import default_variant
    from viewer.options import FrameOptions
    from viewer.renderer import Renderer
    from viewer.walk import toggle_probes

    def mode(r) -> str:
        return str(r.variant.with_sun(False))

    scene, bake, _ = _floor_scene(0.3)
    assert str(default_variant(scene)) == "ad"
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, Variant.parse("ad"), deferred=False))
    try:
        assert not toggle_probes(r) and mode(r) == "ad"  # no probes: the key does nothing
    finally:
        r.release()
    bake.reflections = ReflectionSet([_probe(1.0, *ROOM)])
    _name_probes(scene, bake)
    assert str(default_variant(scene)) == "ad+probes"  # the default where the scene names probes (and the bake has them)
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, Variant.parse("ad"), deferred=False))
    try:
        assert toggle_probes(r) and mode(r) == "ad+probes"
        assert toggle_probes(r) and mode(r) == "ad"
        r.update(variant=r.variant.with_base(Base("flat")))
        assert toggle_probes(r) and mode(r) == "ad+probes"
    finally:
        r.release()
