"""The lighting pass and the sky into the linear target: exact values, orientation, lightmap layout.

Exact values include the specular: under uniform light every mode but "dominant" adds L S(v), the
specular directional albedo (viewer/shading.py), which `uniform_specular` evaluates per pixel, and
weighs the albedo by W_amb(v), the diffuse base's share (glTF Appendix B's 1 - F), `uniform_base`.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import constant_sh, demo_scene, make_bake, make_scene, material, quad, sh_maps

from baker import brdf, sh
from baker.bakefolder import AtlasMesh, Bake
from baker.errors import DirlightError
from baker.scene import Camera, Sky
from baker.variant import Variant
from viewer.camera import View, perspective, pixel_rays
from viewer.renderer import Renderer
from viewer.resources import LIGHTMAP_LAYERS, lightmap_layers, unpack_sh
from viewer.shading import spec_lut
from viewer.shot import box_downsample, render_linear, shot_options

FACING = Camera("facing", np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]), 90.0)


def screen_quad_scene(aspect: float, mats, sky=None):
    """A quad at z = 0 that exactly fills FACING's view (fov 90 at distance 1): pixel centres
    map affinely to uv (u right, v up) over [0, 1]^2."""
    q = quad((0, 0, 0), (aspect, 0, 0), (0, 1, 0), 0, "screen")
    return make_scene([q], mats, [FACING], sky=sky)


def uniform_specular(cam: Camera, size, ssaa: int, normal=(0.0, 0.0, 1.0), roughness=1.0) -> np.ndarray:
    """(h, w, 1) S(v) of a dielectric plane with `normal` filling the view, box-filtered like render_linear."""
    w, h = size
    rays = pixel_rays(View.from_camera(cam), (w * ssaa, h * ssaa))
    nv = np.clip(-rays @ np.asarray(normal, np.float64), 0.0, 1.0)
    s = brdf.specular_albedo(nv, np.full(nv.shape, roughness), lut=spec_lut())[..., None]
    return box_downsample(s.astype(np.float32), ssaa) if ssaa > 1 else s


def uniform_base(cam: Camera, size, ssaa: int, normal=(0.0, 0.0, 1.0)) -> np.ndarray:
    """(h, w, 1) W_amb(v) of a dielectric plane with `normal` filling the view, box-filtered."""
    w, h = size
    rays = pixel_rays(View.from_camera(cam), (w * ssaa, h * ssaa))
    nv = np.clip(-rays @ np.asarray(normal, np.float64), 0.0, 1.0)
    b = brdf.diffuse_albedo_weight(nv, 0.0, spec_lut())[..., None]
    return box_downsample(b.astype(np.float32), ssaa) if ssaa > 1 else b


LUT_RTOL = 6e-4  # the maps are half floats (2^-11 relative) and GL_LINEAR weighs the LUT in fixed point


def test_constant_sh_gives_albedo_times_radiance(ctx):
    albedo, radiance, emission = np.array([0.5, 0.25, 0.8]), np.array([0.3, 0.6, 1.2]), np.array([0.01, 0.0, 2.0])
    scene = make_scene([quad((0, 0, 0), (5, 0, 0), (0, 5, 0), 0)], [material(albedo, emission)], [FACING])
    bake = make_bake(scene, [constant_sh(radiance)])
    img = render_linear(scene, bake, FACING, size=(16, 12), ssaa=2, ctx=ctx)
    assert img.shape == (12, 16, 3) and img.dtype == np.float32
    # E = pi L for constant radiance, so albedo / pi * E = albedo * L (up to Y00's rounding).
    e = sh.irradiance(bake.sh[0, 0].astype(np.float64), np.array([0.0, 0.0, 1.0]))
    want = albedo / np.pi * e
    assert np.allclose(want, albedo * radiance, rtol=5e-6)
    want = want * uniform_base(FACING, (16, 12), 2) + emission + radiance * uniform_specular(FACING, (16, 12), 2)
    np.testing.assert_allclose(img, want, rtol=LUT_RTOL, atol=1e-7)
    # The same in every mode that treats uniform light as uniform (not "dominant": it is all sun).
    for mode in ("flat", "sh", "ad-unfiltered"):
        other = render_linear(scene, bake, FACING, size=(16, 12), ssaa=2, ctx=ctx,
                              options=shot_options(scene, variant=Variant.parse(mode)))
        np.testing.assert_allclose(other, want, rtol=LUT_RTOL, atol=1e-7, err_msg=mode)


@pytest.mark.parametrize("mode", ["flat", "sh", "dominant", "ad", "ad-unfiltered"])
def test_specular_zero_renders_pure_lambert(ctx, mode):
    # Two materials side by side under uniform light L: KHR_materials_specular factor 0 on the left
    # (the Cornell box's) shows albedo x L and nothing else, in every mode; the default factor 1
    # on the right keeps its lobe, so the per-material u_specular really switches between draws.
    albedo, radiance = np.array([0.5, 0.25, 0.8]), np.array([0.3, 0.6, 1.2])
    left = quad((-0.5, 0, 0), (0.5, 0, 0), (0, 1, 0), 0, "left")
    right = quad((0.5, 0, 0), (0.5, 0, 0), (0, 1, 0), 1, "right")
    lambert = material(albedo, name="lambert")
    lambert.specular = 0.0
    scene = make_scene([left, right], [lambert, material(albedo, name="glossy")], [FACING])
    bake = make_bake(scene, [constant_sh(radiance)] * 2)
    img = render_linear(scene, bake, FACING, size=(16, 16), ssaa=1, ctx=ctx,
                        options=shot_options(scene, variant=Variant.parse(mode)))
    # exact up to the maps' half floats (unit roundoff 2^-11; measured 1.6e-4) and Y00's rounding (5e-6)
    np.testing.assert_allclose(img[:, :8], np.broadcast_to(albedo * radiance, (16, 8, 3)), rtol=6e-4)
    if mode != "dominant":  # (its lobe follows the direction map, not the uniform light)
        want = (albedo * radiance * uniform_base(FACING, (16, 16), 1)[:, 8:]
                + radiance * uniform_specular(FACING, (16, 16), 1)[:, 8:])
        np.testing.assert_allclose(img[:, 8:], want, rtol=LUT_RTOL)


def test_texture_times_factor_and_texture_rows(ctx):
    # 2x2 texture, row 0 at v = 0; a 2x2 image puts each pixel centre on a texel centre.
    tex = np.array([[[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]], [[0.7, 0.8, 0.9], [1.0, 0.0, 0.5]]], np.float32)
    factor = np.array([0.5, 1.0, 0.25])
    scene = screen_quad_scene(1.0, [material(factor, texture=tex)])
    img = render_linear(scene, make_bake(scene, [constant_sh((1, 1, 1))]), FACING, size=(2, 2), ssaa=1, ctx=ctx)
    # Image row 0 is the top (v = 0.75: texture row 1); half-float texture storage.
    np.testing.assert_allclose(img, factor * tex[::-1] * uniform_base(FACING, (2, 2), 1)
                               + uniform_specular(FACING, (2, 2), 1), rtol=2e-3)


@pytest.mark.parametrize("mode", ["ad", "sh", "flat"])
def test_lightmap_texel_centres_and_rows(ctx, mode):
    # A 4 x 2 lightmap with a distinct L00 per texel, rendered at 4 x 2 pixels so every pixel
    # centre lands on texel ((i + .5) / W, (j + .5) / H); image row 0 (top) is lightmap row H - 1.
    # "sh" reads the packed SH array (L00 in layer 0), the others the maps fitted from it.
    w, h = 4, 2
    lm = np.zeros((h, w, 9, 3), np.float32)
    lm[..., 0, :] = (np.arange(w * h, dtype=np.float32).reshape(h, w, 1) + 1) * 0.1 / 0.282095  # E = pi * value
    scene = screen_quad_scene(w / h, [material((1, 1, 1))])
    uv1 = scene.meshes[0].uv0.copy()  # the quad's corners at the lightmap's corners
    bake = Bake(folder=None, manifest={}, sh=lm, atlas=[AtlasMesh(np.arange(4, dtype=np.int32),
                                                                  scene.meshes[0].indices, uv1)],
                maps=sh_maps(lm, scene.meshes[0].normals[0]))
    img = render_linear(scene, bake, FACING, size=(w, h), ssaa=1, ctx=ctx,
                        options=shot_options(scene, variant=Variant.parse(mode)))
    want = (np.arange(w * h).reshape(h, w) + 1) * 0.1  # = radiance: albedo 1
    want = want * (uniform_base(FACING, (w, h), 1) + uniform_specular(FACING, (w, h), 1))[::-1, :, 0]
    np.testing.assert_allclose(img[::-1, :, 0], want, rtol=LUT_RTOL)


def test_sky_background_per_pixel(ctx):
    # Nothing in view (the only quad is behind the camera): every pixel is Sky.radiance(ray).
    sky = Sky(zenith=np.array([0.1, 0.3, 0.9]), horizon=np.array([0.9, 0.6, 0.2]))
    cam = Camera("up", np.array([0.0, 0.0, 0.0]), np.array([0.0, 0.5, -1.0]), 70.0)
    behind = quad((0, 0, 10), (1, 0, 0), (0, 1, 0), 0)
    scene = make_scene([behind], [material((1, 1, 1))], [cam], sky=sky)
    bake = make_bake(scene, [constant_sh((1, 1, 1))])
    img = render_linear(scene, bake, cam, size=(40, 30), ssaa=1, ctx=ctx)
    rays = pixel_rays(View.from_camera(cam), (40, 30))
    want = sky.radiance(rays.reshape(-1, 3)).reshape(30, 40, 3)
    np.testing.assert_allclose(img, want, atol=2e-6)
    no_sky = make_scene([behind], [material((1, 1, 1))], [cam])
    assert not render_linear(no_sky, bake, cam, size=(8, 6), ssaa=1, ctx=ctx).any()


def test_orientation_left_is_left_and_top_is_up(ctx):
    # Red on the left (-x), blue on the right, green above, seen from +z: image row 0 = top.
    cam = Camera("front", np.array([0.0, 0.0, 5.0]), np.array([0.0, 0.0, 0.0]), 60.0)
    # Squares parallel to the image plane project affinely: mask centroid = projected centre.
    meshes = [quad(c, (0.3, 0, 0), (0, 0.3, 0), i) for i, c in enumerate([(-1.5, 0, 0), (1.5, 0, 0), (0, 1.2, 0)])]
    mats = [material((1, 0, 0)), material((0, 0, 1)), material((0, 1, 0))]
    scene = make_scene(meshes, mats, [cam])
    bake = make_bake(scene, [constant_sh((1, 1, 1))] * 3)
    size = (96, 64)
    img = render_linear(scene, bake, cam, size=size, ssaa=1, ctx=ctx)
    view = View.from_camera(cam)
    vp = perspective(cam.fov_y_deg, size[0] / size[1], 0.1, 100) @ view.view_matrix()
    for channel, centre in ((0, (-1.5, 0, 0)), (2, (1.5, 0, 0)), (1, (0, 1.2, 0))):
        mask = img[..., channel] > 0.5
        rows, cols = np.nonzero(mask)
        clip = vp @ np.array([*centre, 1.0])
        ndc = clip[:2] / clip[3]
        col = (ndc[0] + 1) / 2 * size[0]
        row = (1 - ndc[1]) / 2 * size[1]  # row 0 = top
        assert abs(cols.mean() + 0.5 - col) < 0.5 and abs(rows.mean() + 0.5 - row) < 0.5
    red_cols = np.nonzero(img[..., 0] > 0.5)[1]
    green_rows = np.nonzero(img[..., 1] > 0.5)[0]
    assert red_cols.max() < size[0] / 2 and green_rows.max() < size[1] / 2


def test_ssaa_box_filters_edges(ctx):
    # A quad edge through a pixel column: ssaa 4 gives the covered fraction, ssaa 1 a hard edge.
    scene = make_scene([quad((-5.0, 0, 0), (5.0, 0, 0), (0, 5, 0), 0)], [material((1, 1, 1))], [FACING])
    bake = make_bake(scene, [constant_sh((1, 1, 1))])
    # Divided by the covered value W_amb(v) + S(v) (albedo 1, radiance 1) per sample: coverage remains.
    spec_hard = (uniform_base(FACING, (9, 9), 1) + uniform_specular(FACING, (9, 9), 1))[..., 0]
    hard = render_linear(scene, bake, FACING, size=(9, 9), ssaa=1, ctx=ctx)[..., 0] / spec_hard
    soft = render_linear(scene, bake, FACING, size=(9, 9), ssaa=4, ctx=ctx)[..., 0]
    full = (uniform_base(FACING, (9, 9), 4) + uniform_specular(FACING, (9, 9), 4))[..., 0]
    assert set(np.unique(hard.round(3))) <= {0.0, 1.0}
    # The edge x = 0 sits in the middle of column 4: half covered (S(v) varies by < 1e-3 across it).
    np.testing.assert_allclose(soft[:, 4] / full[:, 4], 0.5, atol=1e-3)
    np.testing.assert_allclose(soft[:, :4] / full[:, :4], 1.0, atol=LUT_RTOL)
    np.testing.assert_allclose(soft[:, 5:], 0.0, atol=1e-6)


def test_bake_that_does_not_match_the_scene_is_rejected(ctx):
    scene, bake = demo_scene()
    bad = Bake(folder=None, manifest={}, sh=bake.sh, atlas=bake.atlas[:-1])
    with pytest.raises(DirlightError, match="atlas meshes but the scene has"):
        Renderer(ctx, scene, bad)
    a = bake.atlas[0]
    bad = Bake(None, {}, bake.sh, [AtlasMesh(a.vmap + 100, a.indices, a.uv1), *bake.atlas[1:]])
    with pytest.raises(DirlightError, match="outside mesh"):
        Renderer(ctx, scene, bad)


def test_lightmap_upload_is_lossless():
    halfs = np.float16(np.linspace(-3, 3, 9 * 3 * 4)).astype(np.float32).reshape(2, 2, 9, 3)
    layers, dtype = lightmap_layers(halfs)
    assert dtype == "f2" and layers.shape == (LIGHTMAP_LAYERS, 2, 2, 4) == (7, 2, 2, 4)
    assert np.array_equal(unpack_sh(np.moveaxis(layers, 0, 2)).astype(np.float32), halfs)
    layers, dtype = lightmap_layers(halfs + 1e-4)
    assert dtype == "f4" and layers.shape == (7, 2, 2, 4)
    assert np.array_equal(unpack_sh(np.moveaxis(layers, 0, 2)), halfs + 1e-4)
    with pytest.raises(ValueError):
        lightmap_layers(halfs, "f8")


def test_renderer_passes_are_named_and_ordered(ctx):
    scene, bake = demo_scene()
    r = Renderer(ctx, scene, bake)
    assert [p.name for p in r.passes] == ["lightmap", "sky", "tonemap"]
    seen = []
    frame = r.frame(View.from_camera(scene.cameras[0]), (32, 24))

    class Record:
        def __init__(self, name):
            self.name = name

        def __enter__(self):
            seen.append(self.name)

        def __exit__(self, *exc):
            return False

    r.render(frame, hook=Record)
    assert seen == ["lightmap", "sky", "tonemap"]
    ldr = r.read_output(frame)
    assert ldr.shape == (24, 32, 3) and ldr.std() > 5
    r.release()
