"""glTF materials in the viewer (docs/gltf.md): alphaMode MASK and BLEND, doubleSided, COLOR_0 and the
loader's tangents, as micro-renders whose expected images come from the case's description.

Every case is pure Lambert (KHR_materials_specular factor 0, metallic 0) under a lightmap whose
value per mesh is known, so a surface seen is albedo x L exactly (up to the maps' half floats),
whatever the specular BRDF is. A screen-filling quad at z = 0 seen by FACING (fov 90 from z = 1)
maps pixel centres affinely to uv; a second, larger quad at z = -1 is the background. On failure
each image test writes got / want / |diff| PNGs under pytest's tmp_path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import constant_sh, make_bake, make_scene, material, quad

from baker import sh
from baker.scene import Camera
from baker.variant import Variant
from viewer.camera import View
from viewer.frame import Frame
from viewer.imageio import write_png
from viewer.options import FrameOptions
from viewer.passes.lightmap import LightmapPass, bayer_threshold
from viewer.renderer import LINEAR, Renderer
from viewer.resources import SceneResources
from viewer.tonemap import tonemap

FACING = Camera("facing", np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, 0.0]), 90.0)
SIZE = 16  # pixels per side; the alpha textures have 8 x 8 texels: 2 x 2 pixels per texel
RTOL = 2e-3  # half-float maps and G-buffer (2^-11), summed once in the deferred path
FG, BG = np.array([0.9, 0.5, 0.1]), np.array([0.1, 0.3, 0.8])  # albedos
L_FG, L_BG = np.array([1.0, 0.8, 0.6]), np.array([0.5, 0.7, 1.0])  # uniform radiance on each
PATHS = ("forward", "deferred", "no-prepass")


def lambert(albedo, name="mat"):
    m = material(albedo, name=name)
    m.specular = 0.0
    return m


def layered_scene(front, front_mesh=None, size=SIZE):
    """The front quad (material 0) filling the view at z = 0, the background quad (material 1) at
    z = -1 filling it too; lit by uniform radiance L_FG and L_BG."""
    fg = front_mesh if front_mesh is not None else quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0, "front")
    bg = quad((0, 0, -1), (3, 0, 0), (0, 3, 0), 1, "back")
    scene = make_scene([fg, bg], [front, lambert(BG, "background")], [FACING], size=(size, size))
    return scene, make_bake(scene, [constant_sh(L_FG), constant_sh(L_BG)])


def pixel_uv(size=SIZE):
    """(h, w) u and v of the front quad under each pixel centre, image row 0 at the top."""
    c = (np.arange(size) + 0.5) / size
    return np.meshgrid(c, 1.0 - c)


def render(ctx, scene, bake, path="forward", mode="ad", size=SIZE, gbuffer=None):
    """The linear radiance (h, w, 3), row 0 at the top, along `path`: the forward lightmap pass,
    the deferred G-buffer + lighting passes, or the lightmap pass without its depth pre-pass.
    gbuffer: a dict that receives the G-buffer targets (h, w, 3) of the deferred path."""
    view = View.from_camera(FACING)
    variant = Variant.parse(mode)  # these scenes have no [sun]: the sun layer off, as the old default
    assert scene.sun is None
    if path == "no-prepass":
        res = SceneResources(ctx, scene, bake)
        r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, variant, deferred=False))
        p = LightmapPass(ctx, res, variant, depth_prepass=False)
        try:
            frame = r.frame(view, (size, size))
            p.render(frame)
            return r.read_radiance()
        finally:
            p.release()
            res.release()
            r.release()
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, variant, deferred=path == "deferred").with_shadows(scale=1))
    try:
        frame: Frame = r.frame(view, (size, size))
        r.render(frame, outputs=LINEAR)
        if gbuffer is not None and path == "deferred":
            for name in ("ambient", "direction", "normal"):
                data = np.frombuffer(r.targets.gbuffer[name].read(), np.float16).reshape(size, size, 4)
                gbuffer[name] = data[::-1, :, :3].astype(np.float64)
        return r.read_radiance()
    finally:
        r.release()


def check_image(got, want, tmp_path: Path, name: str, rtol=RTOL, atol=1e-6):
    """assert_allclose, writing got / want / diff PNGs (exposure 1) first when they differ."""
    if not np.allclose(got, want, rtol=rtol, atol=atol):
        big = lambda a: np.repeat(np.repeat(np.asarray(a, np.float32), 8, 0), 8, 1)  # noqa: E731
        for tag, img in (("got", got), ("want", want), ("diff", np.abs(got - want) * 10)):
            write_png(tmp_path / f"{name}_{tag}.png", tonemap(big(img), 1.0))
    np.testing.assert_allclose(got, want, rtol=rtol, atol=atol, err_msg=f"{name}: PNGs in {tmp_path}")


def checker(n=8):
    j, i = np.mgrid[:n, :n]
    return ((i + j) % 2).astype(np.float32)  # 1 on (0, 1), row 0 at v = 0


def texel_of(alpha, u, v):
    n = alpha.shape[0]
    return alpha[np.minimum((v * n).astype(int), n - 1), np.minimum((u * n).astype(int), n - 1)]


# ---------------------------------------------------------------- MASK
@pytest.mark.parametrize("path", PATHS)
def test_mask_checkerboard_cuts_out_exactly_the_transparent_texels(ctx, tmp_path, path):
    # Alpha texels 0 and 1 in a checkerboard, cutoff 0.5: bilinear alpha at the pixel centres (a
    # quarter texel from a texel centre) is 0.625 or more on opaque texels, 0.375 or less on the
    # others, so exactly the alpha-0 texels show the background.
    alpha = checker()
    front = lambert(FG, "leaf")
    front.alpha_mode, front.alpha_cutoff, front.alpha_texture = "MASK", 0.5, alpha
    front.base_color_texture = np.ones((8, 8, 3), np.float32)
    scene, bake = layered_scene(front)
    u, v = pixel_uv()
    solid = texel_of(alpha, u, v)[..., None] > 0.5
    want = np.where(solid, FG * L_FG, BG * L_BG)
    gb: dict = {}
    got = render(ctx, scene, bake, path, gbuffer=gb)
    check_image(got, want, tmp_path, f"mask_{path}")
    assert 0.3 < solid.mean() < 0.7
    if path == "deferred":  # the G-buffer's ambient part holds the surface behind the holes too
        check_image(gb["ambient"], want, tmp_path, "mask_gbuffer_ambient")
    # The same material made OPAQUE ignores its alpha: the whole quad is drawn.
    front.alpha_mode = "OPAQUE"
    check_image(render(ctx, scene, bake, path), np.broadcast_to(FG * L_FG, want.shape), tmp_path, f"opaque_{path}")


def test_mask_holes_carry_the_background_direction_into_the_gbuffer(ctx, tmp_path):
    # The occluder passes read the G-buffer's direction: in a hole it must be the background's.
    # Each quad gets its own sun (SH delta), so the two dominant directions differ.
    alpha = checker()
    front = lambert(FG, "leaf")
    front.alpha_mode, front.alpha_texture = "MASK", alpha
    scene, _ = layered_scene(front)
    d_fg, d_bg = np.array([0.6, 0.0, 0.8]), np.array([-0.6, 0.48, 0.64])
    bake = make_bake(scene, [constant_sh(0.1 * L_FG) + sh.project_delta(d_fg, L_FG).astype(np.float32),
                             constant_sh(0.1 * L_BG) + sh.project_delta(d_bg, L_BG).astype(np.float32)])
    want_fg, want_bg = bake.maps["direction"][0, 0], bake.maps["direction"][0, -1]  # the tiles' fits
    assert np.linalg.norm(want_fg - want_bg) > 0.5
    gb: dict = {}
    render(ctx, scene, bake, "deferred", gbuffer=gb)
    u, v = pixel_uv()
    want = np.where(texel_of(alpha, u, v)[..., None] > 0.5, want_fg, want_bg)
    check_image(gb["direction"], want, tmp_path, "mask_direction", rtol=0, atol=0.02)  # RGBA8 map


@pytest.mark.parametrize("path", PATHS)
def test_color_0_multiplies_the_colour_and_its_alpha_the_coverage(ctx, tmp_path, path):
    # COLOR_0 runs from A on the left edge to B on the right, linear in u on both triangles; its
    # alpha from 0 to 1 with MASK at cutoff 0.5 x the factor alpha 0.8: coverage = 0.8 u, a hole
    # left of u = 0.625. A texture and the factor multiply it too.
    a, b = np.array([1.0, 0.2, 0.6, 0.0]), np.array([0.3, 1.0, 0.9, 1.0])
    fg = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0, "front")
    fg.colors = np.array([a, b, b, a], np.float32)  # corners (-,-), (+,-), (+,+), (-,+)
    tex = np.full((2, 2, 3), 0.5, np.float32)
    front = lambert(FG, "tinted")
    front.base_color_texture = tex
    front.alpha_mode, front.alpha, front.alpha_cutoff = "MASK", 0.8, 0.5
    scene, bake = layered_scene(front, fg)
    u, _ = pixel_uv()
    colour = a[:3] + (b[:3] - a[:3]) * u[..., None]
    want = np.where((0.8 * u)[..., None] >= 0.5, FG * 0.5 * colour * L_FG, BG * L_BG)
    check_image(render(ctx, scene, bake, path), want, tmp_path, f"color0_{path}")
    # OPAQUE: every pixel tinted, the alpha ignored.
    front.alpha_mode = "OPAQUE"
    check_image(render(ctx, scene, bake, path), FG * 0.5 * colour * L_FG, tmp_path, f"color0_opaque_{path}")


def test_meshes_without_color_0_are_white(ctx, tmp_path):
    scene, bake = layered_scene(lambert(FG))
    assert scene.meshes[0].colors is None
    check_image(render(ctx, scene, bake), np.broadcast_to(FG * L_FG, (SIZE, SIZE, 3)), tmp_path, "no_color0")


# ---------------------------------------------------------------- BLEND
@pytest.mark.parametrize("path", PATHS)
@pytest.mark.parametrize("coverage", [0.25, 0.5, 0.8125])
def test_blend_is_screen_door_with_the_blend_as_every_4x4_mean(ctx, tmp_path, path, coverage):
    # BLEND (baseColorFactor alpha = coverage, a multiple of 1/16): each aligned 4 x 4 pixel block
    # keeps 16 x coverage front pixels, so its mean is the blend c x front + (1 - c) x behind,
    # whichever path draws it.
    front = lambert(FG, "glass")
    front.alpha_mode, front.alpha = "BLEND", coverage
    scene, bake = layered_scene(front)
    got = render(ctx, scene, bake, path)
    blocks = got.reshape(SIZE // 4, 4, SIZE // 4, 4, 3).mean(axis=(1, 3))
    blend = coverage * FG * L_FG + (1 - coverage) * BG * L_BG
    check_image(blocks, np.broadcast_to(blend, blocks.shape), tmp_path, f"blend_{path}_{coverage}")
    # Which pixels: GL window y counts from the bottom row.
    x, y = np.meshgrid(np.arange(SIZE), np.arange(SIZE)[::-1])
    kept = bayer_threshold(x, y) < coverage
    check_image(got, np.where(kept[..., None], FG * L_FG, BG * L_BG), tmp_path, f"blend_px_{path}_{coverage}")


def test_bayer_threshold_ranks_every_4x4_block():
    x, y = np.meshgrid(np.arange(8), np.arange(8))
    t = bayer_threshold(x, y)
    for by in (0, 4):
        for bx in (0, 4):
            block = t[by : by + 4, bx : bx + 4]
            np.testing.assert_array_equal(np.sort(block.ravel()), (np.arange(16) + 0.5) / 16)
    # ordered dither: every 2 x 2 quarter of a block holds one threshold of each quarter of [0, 1]
    for qy in (0, 2):
        for qx in (0, 2):
            ranks = np.sort(np.floor(t[qy : qy + 2, qx : qx + 2] * 4).ravel())
            np.testing.assert_array_equal(ranks, [0, 1, 2, 3])


# ---------------------------------------------------------------- doubleSided
def away_quad():
    """The front quad turned to face away from the camera (normal -z), same place, same uv."""
    return quad((0, 0, 0), (0, 1, 0), (1, 0, 0), 0, "away")


@pytest.mark.parametrize("path", PATHS)
def test_one_sided_quad_seen_from_behind_is_not_drawn(ctx, tmp_path, path):
    scene, bake = layered_scene(lambert(FG, "wall"), away_quad())
    assert not scene.materials[0].double_sided  # glTF's default
    check_image(render(ctx, scene, bake, path), np.broadcast_to(BG * L_BG, (SIZE, SIZE, 3)), tmp_path,
                f"one_sided_{path}")
    # ... and seen from the front it is.
    scene, bake = layered_scene(lambert(FG, "wall"))
    check_image(render(ctx, scene, bake, path), np.broadcast_to(FG * L_FG, (SIZE, SIZE, 3)), tmp_path,
                f"one_sided_front_{path}")


@pytest.mark.parametrize("path", PATHS)
def test_double_sided_back_face_is_drawn_with_the_normal_toward_the_viewer(ctx, tmp_path, path):
    # SH lighting: a sun from +z (the camera's side) and a little sky. The quad faces -z; its back
    # face is drawn and lit as a surface facing +z: albedo / pi x E(+z), not E(-z).
    front = lambert(FG, "leaf")
    front.double_sided = True
    scene, _ = layered_scene(front, away_quad())
    coeffs = constant_sh((0.05, 0.05, 0.05)) + sh.project_delta(np.array([0.0, 0.0, 1.0]), L_FG).astype(np.float32)
    bake = make_bake(scene, [coeffs, constant_sh(L_BG)])
    e_view, e_away = (sh.irradiance(coeffs.astype(np.float64), np.array(n)) for n in ((0, 0, 1.0), (0, 0, -1.0)))
    assert (e_view > 3 * e_away).all()
    want = np.broadcast_to(FG / np.pi * e_view, (SIZE, SIZE, 3))
    check_image(render(ctx, scene, bake, path, mode="sh"), want, tmp_path, f"double_sided_{path}")


def test_double_sided_back_face_reverses_the_normal_mapped_normal(ctx, tmp_path):
    # A normal map tilting the normal by 40 degrees toward +u (tangent space (sin, 0, cos)).
    # glTF 2.0 §3.9.5: the back face's normal is reversed, n_back = -n_front; under SH light
    # from a sun the back face shows albedo / pi x E(n_back).
    t = np.radians(40.0)
    texel = (np.array([np.sin(t), 0.0, np.cos(t)]) + 1) / 2
    # the sun off both tangent axes (the away quad's dp/du is +y): a tilt toward -u must not read as +u
    coeffs = constant_sh((0.05, 0.05, 0.05)) + sh.project_delta(np.array([0.48, 0.36, 0.8]), L_FG).astype(np.float32)
    for mesh, n_geo in ((quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0), (0, 0, 1.0)), (away_quad(), (0, 0, -1.0))):
        front = lambert(FG, "bumpy")
        front.double_sided = True
        front.normal_texture = np.tile(texel, (4, 4, 1)).astype(np.float32)
        scene, _ = layered_scene(front, mesh)
        bake = make_bake(scene, [coeffs, constant_sh(L_BG)])
        tangent = np.array([1.0, 0.0, 0.0]) if n_geo[2] > 0 else np.array([0.0, 1.0, 0.0])  # dp/du
        n_front = np.sin(t) * tangent + np.cos(t) * np.array(n_geo)
        n_seen = n_front if n_geo[2] > 0 else -n_front
        want = np.broadcast_to(FG / np.pi * sh.irradiance(coeffs.astype(np.float64), n_seen), (SIZE, SIZE, 3))
        check_image(render(ctx, scene, bake, mode="sh"), want, tmp_path, f"normal_map_side{n_geo[2]:+.0f}",
                    rtol=3e-3)


# ---------------------------------------------------------------- tangents
def test_the_files_tangents_orient_the_normal_map(ctx, tmp_path):
    # The loader's TANGENT along +y (w = +1) where uv would give +x: the map's +X tilt follows +y.
    t = np.radians(40.0)
    texel = (np.array([np.sin(t), 0.0, np.cos(t)]) + 1) / 2
    coeffs = constant_sh((0.05, 0.05, 0.05)) + sh.project_delta(np.array([0.0, 0.6, 0.8]), L_FG).astype(np.float32)
    fg = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0, "front")
    results = {}
    for given in (None, np.tile([0.0, 1.0, 0.0, 1.0], (4, 1)).astype(np.float32)):
        fg.tangents = given
        front = lambert(FG, "bumpy")
        front.normal_texture = np.tile(texel, (4, 4, 1)).astype(np.float32)
        scene, _ = layered_scene(front, fg)
        bake = make_bake(scene, [coeffs, constant_sh(L_BG)])
        results[given is None] = render(ctx, scene, bake, mode="sh")
    for computed, axis in ((True, (1.0, 0, 0)), (False, (0, 1.0, 0))):
        n = np.sin(t) * np.array(axis) + np.cos(t) * np.array([0, 0, 1.0])
        want = np.broadcast_to(FG / np.pi * sh.irradiance(coeffs.astype(np.float64), n), (SIZE, SIZE, 3))
        check_image(results[computed], want, tmp_path, f"tangents_{'computed' if computed else 'file'}", rtol=3e-3)


def test_bad_alpha_inputs_are_one_line_errors(ctx):
    from baker.errors import DirlightError

    front = lambert(FG)
    front.alpha_mode = "CUTOUT"
    scene, bake = layered_scene(front)
    with pytest.raises(DirlightError, match="alphaMode"):
        SceneResources(ctx, scene, bake)
    front.alpha_mode, front.alpha_texture = "MASK", np.ones((3, 3), np.float32)
    front.base_color_texture = np.ones((4, 4, 3), np.float32)
    with pytest.raises(DirlightError, match="alpha texture"):
        SceneResources(ctx, scene, bake)
    fg = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0)
    fg.colors = np.ones((3, 4), np.float32)
    scene, bake = layered_scene(lambert(FG), fg)
    with pytest.raises(DirlightError, match="COLOR_0"):
        SceneResources(ctx, scene, bake)


# ---------------------------------------------------------------- through a glTF file
def _write_gltf(path: Path, alpha_img: np.ndarray, color0, clockwise: bool, double_sided: bool) -> None:
    """A hand-written .gltf: one quad at z = 0 filling FACING's view, TEXCOORD_0 with glTF's v down
    (image row 0 at the quad's top), an RGBA PNG (white, alpha_img) as base colour texture (data
    URI), a constant COLOR_0, MASK at 0.5, pure Lambert (metallic 0, specularFactor 0)."""
    import base64
    import io
    import json

    from PIL import Image

    rgba = np.dstack([np.full(alpha_img.shape + (3,), 255, np.uint8), (alpha_img * 255).astype(np.uint8)])
    png = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(png, format="PNG")
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v = 0 at the image's top row
    col = np.tile(np.asarray(color0, np.float32), (4, 1))
    idx = np.array([0, 2, 1, 0, 3, 2] if clockwise else [0, 1, 2, 0, 2, 3], np.uint16)
    blobs = [pos.tobytes(), uv.tobytes(), col.tobytes(), idx.tobytes()]
    offsets = np.cumsum([0] + [len(b) for b in blobs])
    data = b"".join(blobs)
    views = [{"buffer": 0, "byteOffset": int(offsets[k]), "byteLength": len(b)} for k, b in enumerate(blobs)]
    doc = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "extensionsUsed": ["KHR_materials_specular"],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1, "COLOR_0": 2}, "indices": 3,
                                    "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorFactor": [*FG, 1.0], "metallicFactor": 0.0,
                                                "baseColorTexture": {"index": 0}},
                       "alphaMode": "MASK", "doubleSided": double_sided,
                       "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}}],
        "textures": [{"source": 0}],
        "images": [{"uri": "data:image/png;base64," + base64.b64encode(png.getvalue()).decode()}],
        "buffers": [{"byteLength": len(data), "uri": "data:application/octet-stream;base64,"
                     + base64.b64encode(data).decode()}],
        "bufferViews": views,
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC4"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}],
    }
    path.write_text(json.dumps(doc))


@pytest.mark.parametrize(("clockwise", "double_sided"), [(False, False), (True, False), (True, True)])
def test_gltf_mask_color_0_and_sidedness_through_the_loader(ctx, tmp_path, clockwise, double_sided):
    # The loader's arrays into the viewer: an alpha pattern that is not symmetric (image pixel
    # (r, c) opaque where c > r, so the top right of the quad is solid), COLOR_0 tinting it, and a
    # quad wound clockwise (facing away) that only doubleSided draws.
    from baker.scene import load_geometry

    n = 8
    r, c = np.mgrid[:n, :n]
    alpha_img = (c > r).astype(np.float32)
    color0 = (0.5, 1.0, 0.25, 1.0)
    _write_gltf(tmp_path / "quad.gltf", alpha_img, color0, clockwise, double_sided)
    meshes, mats, _ = load_geometry(tmp_path / "quad.gltf")
    assert len(meshes) == 1 and mats[0].alpha_mode == "MASK" and mats[0].double_sided == double_sided
    meshes.append(quad((0, 0, -1), (3, 0, 0), (0, 3, 0), 1, "back"))
    scene = make_scene(meshes, [mats[0], lambert(BG, "background")], [FACING], size=(SIZE, SIZE))
    bake = make_bake(scene, [constant_sh(L_FG), constant_sh(L_BG)])
    i, j = np.mgrid[:SIZE, :SIZE]  # image rows from the top, columns
    solid = alpha_img[(2 * i + 1) * n // (2 * SIZE), (2 * j + 1) * n // (2 * SIZE)] > 0.5  # the PNG's row 0 at the top
    drawn = solid & (not clockwise or double_sided)
    want = np.where(drawn[..., None], FG * np.array(color0[:3]) * L_FG, BG * L_BG)
    check_image(render(ctx, scene, bake), want, tmp_path, "gltf")


def test_the_atlas_keeps_every_triangles_winding():
    # The viewer culls by the winding of the atlas triangles it draws (AtlasMesh.indices through
    # vmap), so charting must keep each triangle facing where its vertex normals point.
    from conftest import box

    from baker.atlas import build_atlas

    meshes = [box((0, 0.5, 0), (0.5, 0.5, 0.5), 0), quad((0, 0, 0), (0, 0, -2), (2, 0, 0), 0, "floor"),
              quad((1, 1, 1), (0.3, 0.4, 0), (0, 0, 1.2), 0, "tilted")]
    atlas, _ = build_atlas(meshes, texel_density=8.0)
    for mesh, a in zip(meshes, atlas, strict=True):
        p = mesh.positions[a.vmap][a.indices].astype(np.float64)
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        vertex = mesh.normals[a.vmap][a.indices].sum(1)
        assert len(face) == len(mesh.indices)
        assert (np.sum(face * vertex, -1) > 0).all(), mesh.name


@pytest.mark.parametrize("coverage", [0.1, 0.3, 0.5, 0.77])
def test_blend_shot_is_the_blend_of_its_16th(ctx, coverage):
    # A shot at ssaa 4 box-filters each 4 x 4 dither block into one pixel: every pixel is the
    # blend at the coverage rounded to k/16 (round(16 c) of the thresholds (b + 0.5)/16 lie below
    # c); at ssaa 3 the blocks straddle pixels, the mean over the image stays that blend.
    from viewer.shot import render_linear

    front = lambert(FG, "glass")
    front.alpha_mode, front.alpha = "BLEND", coverage
    scene, bake = layered_scene(front, size=96)
    kept = np.round(16 * coverage) / 16
    want = kept * FG * L_FG + (1 - kept) * BG * L_BG
    span = np.abs(FG * L_FG - BG * L_BG)
    img4 = render_linear(scene, bake, FACING, size=(96, 96), ssaa=4, ctx=ctx)
    np.testing.assert_allclose(img4, np.broadcast_to(want, img4.shape), rtol=RTOL, atol=1e-6)
    img3 = render_linear(scene, bake, FACING, size=(96, 96), ssaa=3, ctx=ctx)
    np.testing.assert_allclose(img3.reshape(-1, 3).mean(0), want, rtol=RTOL)
    assert (np.abs(img3 - want) / span).max() < 0.3  # the pattern's residue, measured 0.06-0.26
