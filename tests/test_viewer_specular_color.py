"""KHR_materials_specular's specularColorFactor through the lightmap pass (u_specular_color):
a coloured highlight against the numpy oracle baker/brdf.py.

Two screen-filling quads side by side, the same grey dielectric and the same bake (a sun delta in
SH plus a little sky), white specular colour on the left and a coloured one (red above 1) on the
right, so a per-draw uniform that is stale, missing or ignored shows. Expected radiance per pixel
from the maps the viewer reads (half floats, RGBA8 direction) and baker.brdf only:
  ad        (W_amb(v) albedo + S(v)) a + c f(n, d, v) max(0, n.d)
  dominant  E0 f(n, d, v) (n.d) / max(n.d, 0.1), n = n0 so the wrap term is 1
  flat      (W_amb(v) albedo + S(v)) E / pi
with f = brdf.evaluate (diffuse base + specular layer), S = brdf.specular_albedo,
W_amb = brdf.diffuse_albedo_weight, all with the material's specular_color.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_bake, make_scene, material, quad, sky_sh

from baker import brdf
from baker.scene import Camera, Sky
from baker.variant import Variant
from viewer.camera import View, pixel_rays
from viewer.reference import _scene_digest
from viewer.shading import decode_direction, encode_direction, spec_lut
from viewer.shot import render_linear, shot_options

FACING = Camera("facing", np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]), 90.0)
SIZE = (32, 16)  # two 16 x 16 halves, one per quad
N = np.array([0.0, 0.0, 1.0])
SUN = np.array([0.0, 0.35, 1.0]) / np.linalg.norm([0.0, 0.35, 1.0])  # highlight above the centre, on both halves
ALBEDO = np.array([0.2, 0.2, 0.2])
ROUGHNESS = 0.35
COLOUR = np.array([2.0, 0.6, 0.15])  # f0 = (0.08, 0.024, 0.006): above 1 is legal, the f0 clamp is at 1
# float32 GLSL vs float64 on the same half-float maps; the LUT's fixed-point bilinear weights may
# cost up to test_viewer_render's LUT_RTOL elsewhere. Measured on llvmpipe: 5.7e-7 (dominant); with
# the colour ignored the same comparison is off by 0.22 (flat) to 1.9 (dominant).
RTOL = 6e-4
ATOL = 1e-6


def _scene_and_bake():
    sky = Sky(zenith=np.array([0.05, 0.05, 0.05]), horizon=np.array([0.05, 0.05, 0.05]))
    mats = []
    for name, colour in (("white", np.ones(3)), ("coloured", COLOUR)):
        m = material(ALBEDO, name=name)
        m.roughness, m.metallic, m.specular_color = ROUGHNESS, 0.0, colour
        mats.append(m)
    # fov 90 at distance 1 with aspect 2: the view is x in [-2, 2], y in [-1, 1]
    left = quad((-1, 0, 0), (1, 0, 0), (0, 1, 0), 0, "left")
    right = quad((1, 0, 0), (1, 0, 0), (0, 1, 0), 1, "right")
    scene = make_scene([left, right], mats, [FACING], size=SIZE)
    coeffs = sky_sh(sky, sun_dir=SUN, sun_irradiance=(3.0, 3.0, 3.0))
    return scene, make_bake(scene, [coeffs] * 2)


def _tile(bake, name: str, mesh: int) -> np.ndarray:
    """The constant value of mesh's tile in map `name`, as the GPU stores it."""
    texel = bake.maps[name][0, mesh * 4 + 2].astype(np.float64)
    if name == "direction":
        return decode_direction(encode_direction(texel) / 255.0, N)
    return texel.astype(np.float16).astype(np.float64)


def expected(bake, mode: str, colours) -> np.ndarray:
    """(h, w, 3) radiance of the two-quad view from baker.brdf, colours = (left, right) specular colour."""
    w, h = SIZE
    v = -pixel_rays(View.from_camera(FACING), SIZE)  # to the eye; the quads fill the view
    out = np.zeros((h, w, 3))
    for i, cols in enumerate((slice(0, w // 2), slice(w // 2, w))):
        vv = v[:, cols]
        n = np.broadcast_to(N, vv.shape)
        nv = np.clip(vv @ N, 0.0, 1.0)
        c = colours[i]
        s_v = brdf.specular_albedo(nv, np.full(nv.shape, ROUGHNESS), 0.0, np.broadcast_to(ALBEDO, vv.shape),
                                   lut=spec_lut(), specular_color=c)
        w_amb = brdf.diffuse_albedo_weight(nv, 0.0, spec_lut(), specular_color=c)[..., None]
        if mode == "flat":
            out[:, cols] = (w_amb * ALBEDO + s_v) * _tile(bake, "irradiance", i) / np.pi
            continue
        d = _tile(bake, "direction", i)
        f = brdf.evaluate(n, np.broadcast_to(d, vv.shape), vv, ALBEDO, ROUGHNESS, specular_color=c)
        nd = float(d @ N)
        if mode == "dominant":
            out[:, cols] = _tile(bake, "irradiance", i) * f * nd / max(nd, 0.1)
        else:
            out[:, cols] = (w_amb * ALBEDO + s_v) * _tile(bake, "ambient", i) + _tile(bake, "directional", i) * f * nd
    return out


@pytest.mark.parametrize("mode", ["ad", "dominant", "flat"])
def test_coloured_highlight_matches_oracle(ctx, mode):
    scene, bake = _scene_and_bake()
    img = render_linear(scene, bake, FACING, size=SIZE, ssaa=1, ctx=ctx,
                        options=shot_options(scene, variant=Variant.parse(mode))).astype(np.float64)
    want = expected(bake, mode, (np.ones(3), COLOUR))
    np.testing.assert_allclose(img, want, rtol=RTOL, atol=ATOL)
    # The test can fail: with the colour ignored (white on both) the right half is far off ...
    white = expected(bake, mode, (np.ones(3), np.ones(3)))
    right = slice(SIZE[0] // 2, None)
    assert np.abs(img[:, right] - white[:, right]).max() > 20 * RTOL * img[:, right].max()
    if mode == "flat":
        return
    # ... and the highlight is coloured: at its peak the right half minus the left (the same
    # diffuse base up to max3 F_d, the same lobe shape) is red over green over blue, as f0 is.
    peak = np.unravel_index(np.argmax(img[:, right].sum(-1)), img[:, right].shape[:2])
    rgb = img[:, right][peak]
    assert rgb[0] > rgb[1] > rgb[2], rgb
    left_peak = img[:, : SIZE[0] // 2][np.unravel_index(np.argmax(img[:, : SIZE[0] // 2].sum(-1)), (SIZE[1], SIZE[0] // 2))]
    assert np.ptp(left_peak) < 1e-3 * left_peak.max(), left_peak  # white specular colour: a grey highlight


def test_reference_digest_sees_the_colour_only_when_not_white():
    """Mitsuba references are cached by viewer.reference._scene_digest: a coloured specular must
    change it (else a stale render is reused), a white one must not (else every cached reference
    from before Material.specular_color would be thrown away)."""
    scene, _ = _scene_and_bake()
    scene.materials[1].specular_color = np.ones(3)
    white = _scene_digest(scene)
    for m in scene.materials:
        del m.specular_color  # a Material as it was before the field: getattr(..., None)
    assert _scene_digest(scene) == white
    scene.materials[1].specular_color = COLOUR.copy()
    coloured = _scene_digest(scene)
    assert coloured != white
    scene.materials[1].specular_color = COLOUR * np.array([1.0, 1.0, 0.5])
    assert _scene_digest(scene) not in (white, coloured)
