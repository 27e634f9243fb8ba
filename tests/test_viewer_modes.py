"""Shading modes end to end: the lighting pass with real textures and maps against the numpy twins
(viewer/shading.py), mode switching, lazy map uploads, and images that stay finite."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import demo_scene, make_scene, material, quad

from baker import sh
from baker.bakefolder import AtlasMesh, Bake
from baker.errors import DirlightError
from baker.scene import Camera
from baker.tangents import compute_tangents
from baker.variant import Base, Variant
from viewer import shading
from viewer.camera import View, pixel_rays
from viewer.options import FrameOptions
from viewer.renderer import LINEAR, Renderer
from viewer.shot import render_linear, shot_options

# every shading mode without the sun layer (the old viewer.shading.MODES): each base, and ad+probes
MODES = tuple(str(v) for v in Variant.all() if not v.sun and not v.probes)  # these bakes hold no probes

FACING = Camera("facing", np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]), 90.0)
W, H = 4, 2  # lightmap texels = normal-map texels = image pixels: every lookup hits a texel centre


def halfs(a) -> np.ndarray:
    return np.asarray(a, np.float32).astype(np.float16).astype(np.float64)


def mapped_quad_scene(rng):
    """A quad filling FACING's view (uv0 = uv1 = screen position), a normal map, a metal-ish material,
    and a bake whose every map and SH coefficient differ per texel."""
    q = quad((0, 0, 0), (W / H, 0, 0), (0, 1, 0), 0, "screen")
    tilt = rng.normal(0, 0.35, (H, W, 3))
    tilt[..., 2] = 1.0
    normal_tex = halfs(tilt / np.linalg.norm(tilt, axis=-1, keepdims=True) * 0.5 + 0.5)
    mat = material((0.7, 0.5, 0.3))
    mat.normal_texture = normal_tex.astype(np.float32)
    mat.normal_scale = 0.8
    mat.roughness, mat.metallic = 0.4, 0.3
    scene = make_scene([q], [mat], [FACING], size=(W, H))
    d = rng.normal(0, 1, (H, W, 3)) + [0.3, 0.4, 1.5]  # lights in front of the quad, from all sides
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    coeffs = np.zeros((H, W, 9, 3))
    coeffs[..., 0, :] = rng.uniform(0.2, 1.0, (H, W, 3)) * 3.5
    coeffs += sh.basis(d)[..., None] * rng.uniform(0.5, 2.0, (H, W, 1, 3))
    maps = {"irradiance": rng.uniform(0.5, 3, (H, W, 3)), "direction": d}
    for suffix in ("", "_unfiltered"):
        maps["ambient" + suffix] = rng.uniform(0.05, 0.5, (H, W, 3))
        maps["directional" + suffix] = rng.uniform(0.0, 3.0, (H, W, 3))
    maps["direction_unfiltered"] = -d * [1, 1, -1]  # a different, still frontal, direction
    maps = {k: v.astype(np.float32) for k, v in maps.items()}
    atlas = [AtlasMesh(np.arange(4, dtype=np.int32), q.indices, q.uv0.copy())]
    bake = Bake(folder=None, manifest={}, sh=halfs(coeffs).astype(np.float32), atlas=atlas)
    bake.maps = maps
    return scene, bake


def _exactly(scene, mode: str) -> FrameOptions:
    """A shot of exactly the variant `mode` names (a plain mode: the sun layer off)."""
    return shot_options(scene, variant=Variant.parse(mode))


def _renderer(ctx, scene, bake, mode: str) -> Renderer:
    """A renderer in `mode` with the scene's default sun layer (these scenes have no [sun]: off)."""
    assert scene.sun is None
    return Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, Variant.parse(mode)))


def twin_image(scene, bake, mode: str) -> np.ndarray:
    """viewer.shading's radiance at every pixel centre of FACING's (W, H) view, row 0 = top."""
    mat, mesh = scene.materials[0], scene.meshes[0]
    rays = pixel_rays(View.from_camera(FACING), (W, H))[::-1]  # row 0 = v = 0, like the maps
    p = FACING.position + rays * (-FACING.position[2] / rays[..., 2:])  # on the z = 0 plane
    v = -rays
    n0 = np.broadcast_to(mesh.normals[0].astype(np.float64), (H, W, 3))
    t4 = np.broadcast_to(compute_tangents(mesh.positions, mesh.normals, mesh.uv0, mesh.indices)[0], (H, W, 4))
    n = n0 if mode == "flat" else shading.perturb_normal(n0, t4, mat.normal_texture, np.full((H, W), mat.normal_scale))
    albedo = np.broadcast_to(mat.base_color, (H, W, 3))
    metallic = np.full((H, W), mat.metallic)
    r = np.full((H, W), mat.roughness)
    m = {k: halfs(x) for k, x in bake.maps.items()}
    suffix = "_unfiltered" if mode == "ad-unfiltered" else ""
    d = shading.decode_direction(shading.encode_direction(bake.maps["direction" + suffix]) / 255.0, n0)
    assert np.allclose(p[..., 2], 0)
    if mode == "flat":
        out = shading.shade_flat(albedo, metallic, r, n, v, m["irradiance"])
    elif mode == "sh":
        out = shading.shade_sh(albedo, metallic, r, n, v, bake.sh.astype(np.float64))
    elif mode == "dominant":
        out = shading.shade_dominant(albedo, metallic, r, n, n0, v, m["irradiance"], d)
    else:
        out = shading.shade_ad(albedo, metallic, r, n, v, m["ambient" + suffix], m["directional" + suffix], d)
    return out[::-1] + mat.emission


@pytest.mark.parametrize("mode", MODES)
def test_each_mode_matches_its_twin_through_the_whole_pass(ctx, mode):
    # Textures, tangents, the 8-bit direction, the half-float maps, the LUT: all as the viewer uploads them.
    scene, bake = mapped_quad_scene(np.random.default_rng(21))
    img = render_linear(scene, bake, FACING, size=(W, H), ssaa=1, ctx=ctx, options=_exactly(scene, mode))
    want = twin_image(scene, bake, mode)
    rel = np.abs(img - want) / np.maximum(np.abs(want), 0.05)
    assert rel.max() < 4e-3, f"{mode}: max relative error {rel.max():.2e}\n{img}\n{want}"


def test_modes_differ_where_they_should(ctx):
    scene, bake = mapped_quad_scene(np.random.default_rng(22))
    modes = list(MODES)  # ad+probes: tests/test_reflections.py (these bakes hold no probes)
    imgs = {m: render_linear(scene, bake, FACING, size=(W, H), ssaa=1, ctx=ctx, options=_exactly(scene, m)) for m in modes}
    for a in modes:
        for b in modes:
            if a < b:
                assert np.abs(imgs[a] - imgs[b]).max() > 1e-3, f"{a} and {b} render the same"


def test_the_probes_are_refused_on_a_scene_without_them(ctx):
    """ad+probes needs [[reflection_probe]] in the scene and probes in the bake: one error, no
    frame drawn as something else (the pair) in its place."""
    scene, bake = mapped_quad_scene(np.random.default_rng(21))
    for v in ("ad+probes", "ad+probes+sun"):
        with pytest.raises(DirlightError, match="reflection_probe|sun"):
            render_linear(scene, bake, FACING, size=(W, H), ssaa=1, ctx=ctx, options=_exactly(scene, v))


def test_normal_map_changes_the_picture_except_in_flat(ctx):
    scene, bake = mapped_quad_scene(np.random.default_rng(23))
    with_map = {m: render_linear(scene, bake, FACING, size=(W, H), ssaa=1, ctx=ctx, options=_exactly(scene, m)) for m in ("flat", "ad")}
    scene.materials[0].normal_texture = None
    without = {m: render_linear(scene, bake, FACING, size=(W, H), ssaa=1, ctx=ctx, options=_exactly(scene, m)) for m in ("flat", "ad")}
    np.testing.assert_array_equal(with_map["flat"], without["flat"])
    assert np.abs(with_map["ad"] - without["ad"]).max() > 1e-2


@pytest.mark.parametrize("mode", MODES)
def test_every_mode_renders_finite_non_negative_images(ctx, mode):
    scene, bake = demo_scene()  # maps fitted from the SH like the baker's (conftest.sh_maps)
    scene.materials[0].roughness, scene.materials[2].metallic = 0.05, 1.0  # sharp lobe, pure metal
    img = render_linear(scene, bake, scene.cameras[0], size=(48, 36), ssaa=1, ctx=ctx,
                        options=_exactly(scene, mode))
    assert np.isfinite(img).all() and img.min() >= 0 and img.max() > 0.05


def test_set_mode_switches_and_uploads_only_what_modes_read(ctx):
    scene, bake = mapped_quad_scene(np.random.default_rng(24))
    r = _renderer(ctx, scene, bake, "flat")
    flat_v, ad_v = Variant(Base.FLAT), Variant(Base.AD)
    try:
        assert str(r.variant.with_sun(False)) == "flat" and sorted(r.resources._lightmaps) == ["irradiance"]
        assert r.resources.uploaded_bytes() == W * H * shading.gpu_bytes(flat_v)
        frame = r.frame(View.from_camera(FACING), (W, H))
        r.render(frame, outputs=LINEAR)
        flat = r.read_radiance()
        r.update(variant=r.variant.with_base(Base("ad")))
        assert str(r.variant.with_sun(False)) == "ad"
        assert sorted(r.resources._lightmaps) == ["ambient", "direction", "directional", "irradiance"]
        assert r.resources.uploaded_bytes() == W * H * (shading.gpu_bytes(flat_v) + shading.gpu_bytes(ad_v))
        assert shading.gpu_bytes(ad_v) == 16  # the pair packed in RGBA16F + RG16F, the direction RGBA8
        r.render(frame, outputs=LINEAR)
        ad = r.read_radiance()
        r.update(variant=r.variant.with_base(Base("flat")))
        r.render(frame, outputs=LINEAR)
        np.testing.assert_array_equal(r.read_radiance(), flat)
        assert np.abs(ad - flat).max() > 1e-3
        with pytest.raises(DirlightError, match="unknown shading variant"):
            r.update(variant=Variant.parse("phong"))
        assert str(r.variant.with_sun(False)) == "flat"
    finally:
        r.release()


def test_missing_map_is_a_clear_error(ctx):
    scene, bake = mapped_quad_scene(np.random.default_rng(25))
    del bake.maps["direction"]
    _renderer(ctx, scene, bake, "flat").release()  # flat does not read it
    with pytest.raises(DirlightError, match="has no 'direction' map; rebake"):
        _renderer(ctx, scene, bake, "ad")
    bake.maps = {}  # the viewer never derives maps from the SH: a bake without them is rejected
    _renderer(ctx, scene, bake, "sh").release()
    for mode in ("flat", "dominant", "ad", "ad-unfiltered"):
        with pytest.raises(DirlightError, match=f"has no '{shading.MODE_MAPS[Base(mode)][0]}' map; rebake"):
            _renderer(ctx, scene, bake, mode)
