"""Alpha for the baker's rays (docs/gltf.md): MASK holes, BLEND transmission, COLOR_0 alpha, and the
backs of one-sided and double-sided surfaces; expectations from the cases' own geometry."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.geometry import flatten
from baker.query import irradiance_at
from baker.scene import BakeSettings, Material, Mesh, Scene, Sky, Sun
from baker.texels import Texels, push_out
from baker.tracer import MAX_LAYERS, Cutout, Tracer


def _quad(c0, c1, c3, name: str, material: int, uv=None, colors=None) -> Mesh:
    """The parallelogram c0, c1, c1 + c3 - c0, c3 (counter-clockwise from its front)."""
    c0, c1, c3 = (np.asarray(c, np.float32) for c in (c0, c1, c3))
    p = np.stack([c0, c1, c1 + c3 - c0, c3])
    n = np.cross(c1 - c0, c3 - c0)
    n /= np.linalg.norm(n)
    return Mesh(name=name, positions=p, normals=np.tile(n, (4, 1)).astype(np.float32),
                indices=np.array([[0, 1, 2], [0, 2, 3]], np.int32), material=material,
                uv0=None if uv is None else np.asarray(uv, np.float32),
                colors=None if colors is None else np.asarray(colors, np.float32))


def _material(name: str, albedo: float, **kw) -> Material:
    return Material(name=name, base_color=np.full(3, albedo), emission=np.zeros(3), specular=0.0, **kw)


def _scene(meshes, materials, sun=None, sky=None, samples=64, bounces=0, density=8.0) -> Scene:
    return Scene(path=Path("alpha/scene.toml"), meshes=meshes, materials=materials, lights=[], sun=sun, sky=sky,
                 cameras=[], bake=BakeSettings(texel_density=density, samples=samples, bounces=bounces),
                 occluders=[], content_hash=repr(np.random.default_rng().random()))


UV_QUAD = [[0, 0], [1, 0], [1, 1], [0, 1]]
STRIPES = np.tile(np.arange(8) % 2, (8, 1)).astype(np.float32)  # (H, W): columns alternately 0 and 1


# ---------------------------------------------------------------- the tracer
def _tracer(material: Material, uv=UV_QUAD, colors=None, behind: bool = True) -> Tracer:
    """A unit quad at z = 0 (x, y in [0, 1]) with `material`, and an opaque one at z = -1."""
    meshes = [_quad([0, 0, 0], [1, 0, 0], [0, 1, 0], "cut", 0, uv, colors)]
    if behind:
        meshes.append(_quad([-1, -1, -1], [2, -1, -1], [-1, 2, -1], "wall", 1))
    scene = _scene(meshes, [material, _material("wall", 0.5)])
    from baker.bakefolder import AtlasMesh

    atlas = [AtlasMesh(vmap=np.arange(4, dtype=np.int32), indices=m.indices, uv1=np.zeros((4, 2), np.float32))
             for m in meshes]
    tris = flatten(scene, atlas)
    return Tracer(tris.positions, tris.cutout)


def _down(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    xy = np.random.default_rng(seed).random((n, 2)) * 0.98 + 0.01
    return np.column_stack([xy, np.ones(n)]), np.tile([0.0, 0.0, -1.0], (n, 1))


def test_mask_texture_cuts_holes_that_rays_pass_through():
    # alpha texture columns alternately 0 and 1 (column 0 clear): bilinear coverage is 0.5 on the
    # column borders, so a ray is in a hole exactly where it crosses a clear column
    tr = _tracer(_material("fence", 0.5, alpha_mode="MASK", alpha_cutoff=0.5, alpha_texture=STRIPES))
    o, d = _down(4000)
    x8 = o[:, 0] * 8
    away = np.abs(x8 - np.round(x8)) > 1e-3  # not on a column border
    hole = (np.floor(x8) % 2 == 0) & away
    solid = (np.floor(x8) % 2 == 1) & away
    hits = tr.intersect(o, d)
    assert hole.sum() > 1000 and solid.sum() > 1000
    assert np.all(hits["primID"][hole] >= 2)  # went through: the wall behind
    assert np.allclose(hits["tfar"][hole], 2.0, atol=1e-4)  # measured from the ray's own origin
    assert np.all(hits["primID"][solid] < 2) and np.allclose(hits["tfar"][solid], 1.0)
    # shadow rays see the same holes, with and without a distance
    assert np.array_equal(tr.occluded(o, d, np.full(len(o), 1.5))[away], (hits["primID"] < 2)[away])
    assert tr.occluded(o, d).all()  # the wall catches the rest


def test_color0_alpha_and_the_factor_multiply_coverage():
    # COLOR_0 alpha 0 at x = 0, 1 at x = 1 times alpha 0.8: coverage 0.8 x -> hole where x < 0.625
    colors = [[1, 1, 1, 0], [1, 1, 1, 1], [1, 1, 1, 1], [1, 1, 1, 0]]
    tr = _tracer(_material("leaf", 0.5, alpha_mode="MASK", alpha_cutoff=0.5, alpha=0.8), colors=colors, behind=False)
    o, d = _down(4000, seed=1)
    hit = tr.intersect(o, d)["geomID"] >= 0
    far = np.abs(o[:, 0] - 0.625) > 1e-3
    assert np.array_equal(hit[far], (o[far, 0] >= 0.625))


def test_opaque_and_a_lone_blend_quad():
    o, d = _down(20000, seed=2)
    tr = _tracer(_material("glass", 0.5, alpha_mode="BLEND", alpha=0.3), behind=False)
    through = ~tr.occluded(o, d)
    # BLEND: stochastic transmission, 1 - coverage on average (binomial sigma 0.0032)
    assert abs(through.mean() - 0.7) < 0.015
    assert np.array_equal(through, ~tr.occluded(o, d))  # hashed, not random: the same rays pass again
    assert _tracer(_material("paint", 0.5, alpha=0.0), behind=False).cutout is None  # OPAQUE ignores alpha
    assert _tracer(_material("paint", 0.5, alpha=0.0), behind=False).occluded(o, d).all()


def test_ray_through_more_layers_than_the_bound_stops_at_the_last():
    layers = [_quad([0, 0, -z], [1, 0, -z], [0, 1, -z], f"l{z}", 0, UV_QUAD) for z in range(MAX_LAYERS + 4)]
    scene = _scene(layers, [_material("clear", 0.5, alpha_mode="MASK", alpha=0.0)])
    from baker.bakefolder import AtlasMesh

    atlas = [AtlasMesh(vmap=np.arange(4, dtype=np.int32), indices=m.indices, uv1=np.zeros((4, 2), np.float32))
             for m in layers]
    tris = flatten(scene, atlas)
    tr = Tracer(tris.positions, tris.cutout)
    o, d = _down(10)
    hits = tr.intersect(o, d)
    assert np.all(hits["geomID"] >= 0) and np.allclose(hits["tfar"], 1.0 + MAX_LAYERS, atol=1e-3)


def test_cutout_is_none_without_alpha():
    assert Cutout.of([_material("a", 0.5), _material("b", 0.5, alpha_mode="OPAQUE", alpha=0.2)],
                     np.array([0, 1]), np.zeros((2, 3, 2), np.float32), np.ones((2, 3), np.float32)) is None


# ---------------------------------------------------------------- the bake
SUN_E = 2.0


def _canopy_scene(material: Material, sky: bool = False, floor_albedo: float = 0.5):
    """A 6 x 6 m floor, a 2 x 2 m canopy (front up) 1 m above it with `material`, the sun overhead."""
    floor = _quad([-3, 0, 3], [3, 0, 3], [-3, 0, -3], "floor", 0)
    canopy = _quad([-1, 1, 1], [1, 1, 1], [-1, 1, -1], "canopy", 1, UV_QUAD)
    return _scene([floor, canopy], [_material("floor", floor_albedo), material],
                  sun=None if sky else Sun(direction=np.array([0.0, 1.0, 0.0]), irradiance=np.full(3, SUN_E),
                                           angular_diameter_deg=0.1),
                  sky=Sky(zenith=np.full(3, 0.5), horizon=np.full(3, 0.5)) if sky else None)


def _floor_under(scene, folder, half=0.5, n=32):
    t = (np.arange(n) + 0.5) / n * 2 * half - half
    x, z = (a.ravel() for a in np.meshgrid(t, t))
    return irradiance_at(scene, read_bake(folder), 0, np.column_stack([x, np.zeros_like(x), z]), [0, 1, 0]).mean(1)


@pytest.mark.parametrize("case, expect", [
    ("stripes", 0.5),  # MASK, half the canopy cut out in 0.25 m stripes (2 texels each at 8/m)
    ("blend", 0.7),  # BLEND alpha 0.3: transmittance 0.7
    ("opaque", 0.0),
])
def test_sun_through_a_cut_out_canopy(tmp_path, case, expect):
    mat = {"stripes": _material("c", 0.5, alpha_mode="MASK", alpha_texture=STRIPES),
           "blend": _material("c", 0.5, alpha_mode="BLEND", alpha=0.3),
           "opaque": _material("c", 0.5)}[case]
    scene = _canopy_scene(mat)
    folder = bake(scene, resolve_config(scene, workers=2, samples=16), out=tmp_path / "b", log=lambda m: None)
    e = _floor_under(scene, folder)  # the central 1 x 1 m under the canopy: 4 whole stripe pairs
    assert abs(e.mean() / SUN_E - expect) < 0.02
    if case == "stripes":  # the shadow is striped, not a grey blur: lit and dark texels
        assert e.max() > 0.9 * SUN_E and e.min() < 0.1 * SUN_E
        # the canopy's own texels, over its holes too, are baked (valid): points in the air whose
        # light is what the opaque neighbours see there, so bilinear lookups at a cut's edge read it
        from baker.query import lightmap_uv

        b = read_bake(folder)
        t = np.linspace(-0.9, 0.9, 15)
        cx, cz = (a.ravel() for a in np.meshgrid(t, t))
        uv = lightmap_uv(scene, b, 1, np.column_stack([cx, np.ones_like(cx), cz]))
        w, h = b.size
        assert b.valid[(uv[:, 1] * h).astype(int), (uv[:, 0] * w).astype(int)].all()


def test_sky_through_a_fully_cut_out_canopy_is_the_open_sky(tmp_path):
    scene = _canopy_scene(_material("c", 0.5, alpha_mode="MASK", alpha=0.0), sky=True)
    folder = bake(scene, resolve_config(scene, workers=2, samples=256), out=tmp_path / "b", log=lambda m: None)
    e = _floor_under(scene, folder)
    assert abs(e.mean() / (np.pi * 0.5) - 1) < 0.02


@pytest.mark.parametrize("double_sided", [False, True])
def test_the_back_of_a_lit_surface_sends_none_of_its_front_light(tmp_path, double_sided):
    """The canopy's front (up) is in full sun; the floor under it sees only its back. One-sided:
    the back is no surface (black). Double-sided: the back is a surface with texels of its own
    (baker/sides.py), lit only by what reaches it from below; with a black floor nothing does, so
    it must read black too: never the front's light, which would be 0.8 x 2 / pi x (the view
    factor, ~0.6 at the centre) ~ 0.3 W/m^2 here. (tests/test_double_sided.py: a back that is lit.)"""
    scene = _canopy_scene(_material("c", 0.8, double_sided=double_sided), floor_albedo=0.0 if double_sided else 0.5)
    scene.bake.bounces = 2
    folder = bake(scene, resolve_config(scene, workers=2, samples=64), out=tmp_path / "b", log=lambda m: None)
    e = _floor_under(scene, folder, half=0.4)
    assert e.max() < 1e-3 * SUN_E


# ---------------------------------------------------------------- push-out
def test_push_out_moves_samples_behind_a_one_sided_wall_in_front_of_it():
    """A floor (y = 0) and a wall at x = 0 facing +x; samples behind it within 1.5 texels move to
    its front, in the floor's plane; samples in front, far behind or behind a double-sided wall stay."""
    floor = _quad([-2, 0, 2], [2, 0, 2], [-2, 0, -2], "floor", 0)
    wall = _quad([0, 0, -2], [0, 2, -2], [0, 0, 2], "wall", 1)  # faces +x
    for double_sided, moved in ((False, True), (True, False)):
        scene = _scene([floor, wall], [_material("f", 0.5), _material("w", 0.5, double_sided=double_sided)])
        from baker.bakefolder import AtlasMesh

        atlas = [AtlasMesh(vmap=np.arange(4, dtype=np.int32), indices=m.indices, uv1=np.zeros((4, 2), np.float32))
                 for m in scene.meshes]
        tris = flatten(scene, atlas)
        x = np.array([-0.05, 0.0, 0.3, -0.5])
        pos = np.column_stack([x, np.zeros(4), np.zeros(4)]).astype(np.float32)
        up = np.tile(np.float32([0, 1, 0]), (4, 1))
        tx = Texels(index=np.arange(4), position=pos, normal=up, face_normal=up, triangle=np.zeros(4, np.int32),
                    inside=np.ones(4, bool), size=(8, 8))
        out = push_out(Tracer(tris.positions), tris, tx, 1e-3, np.full(len(tris), 0.125, np.float32), tris.one_sided)
        assert np.allclose(out.position[:, 1], 0) and np.allclose(out.position[2:], pos[2:])
        if moved:
            assert out.pushed.tolist() == [True, True, False, False]
            assert np.all(out.position[:2, 0] > 0) and np.all(out.position[:2, 0] < 0.1)
            assert out.wall[0, :3].tolist() == pytest.approx([1, 0, 0]) and abs(out.wall[0, 3]) < 1e-6
        else:
            assert not out.pushed.any()


def test_a_masked_gltf_canopy_shades_the_quadrant_its_texture_says(tmp_path):
    """End to end through the glTF loader (pygltflib writes the file): an RGBA base colour
    texture opaque only in its top-left quarter (glTF uv in [0, 0.5)^2, image row 0 = v 0), on a
    canopy whose uv (0, 0) corner is at x = z = -1: under the sun overhead, only the floor's
    x < 0, z < 0 quarter under the canopy is in shadow."""
    rgba = np.full((8, 8, 4), 255, np.uint8)
    rgba[:, :, 3] = 0
    rgba[:4, :4, 3] = 255
    up = [[0, 1, 0]] * 4
    quads = [([[-3, 0, -3], [3, 0, -3], [3, 0, 3], [-3, 0, 3]], None, 0),  # the floor
             ([[-1, 1, -1], [1, 1, -1], [1, 1, 1], [-1, 1, 1]], [[0, 0], [1, 0], [1, 1], [0, 1]], 1)]  # the canopy
    _write_glb(tmp_path / "scene.glb", quads, up, rgba)
    (tmp_path / "scene.toml").write_text(
        'geometry = "scene.glb"\n[sun]\ndirection = [0, 1, 0]\nirradiance = [2, 2, 2]\nangular_diameter_deg = 0.1\n'
        "[bake]\ntexel_density = 8\nsamples = 16\nbounces = 0\n"
        '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
    from baker.scene import load_scene

    scene = load_scene(tmp_path / "scene.toml")
    floor_mesh = next(i for i, m in enumerate(scene.meshes) if len(m.positions) and m.positions[:, 1].max() < 0.5)
    folder = bake(scene, resolve_config(scene, workers=2), out=tmp_path / "b", log=lambda m: None)
    t = np.linspace(0.2, 0.8, 4)
    a, b = (v.ravel() for v in np.meshgrid(t, t))
    for sx, sz, lit in ((-1, -1, False), (1, -1, True), (-1, 1, True), (1, 1, True)):
        pts = np.column_stack([sx * a, np.zeros_like(a), sz * b])
        e = irradiance_at(scene, read_bake(folder), floor_mesh, pts, [0, 1, 0]).mean(1)
        assert np.allclose(e, SUN_E if lit else 0.0, atol=0.02 * SUN_E), (sx, sz, e)


def _write_glb(path: Path, quads, normals, rgba: np.ndarray) -> None:
    """pygltflib: one mesh per quad (positions (4, 3), TEXCOORD_0 or None, material), triangles
    (0, 2, 1), (0, 3, 2); material 0 grey Lambert, 1 the same MASK 0.5 with `rgba` as its PNG
    base colour texture."""
    import io

    import pygltflib as G
    from PIL import Image

    blob = bytearray()
    views, accessors = [], []

    def view(data: bytes, target=None) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append(G.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(data)
        return len(views) - 1

    def accessor(arr, kind, ctype=G.FLOAT, target=G.ARRAY_BUFFER, minmax=False) -> int:
        arr = np.ascontiguousarray(arr, np.uint32 if ctype == G.UNSIGNED_INT else np.float32)
        acc = G.Accessor(bufferView=view(arr.tobytes(), target), componentType=ctype, count=len(arr), type=kind)
        if minmax:
            acc.min, acc.max = arr.min(0).tolist(), arr.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    meshes = []
    for pos, uv, material in quads:
        attrs = G.Attributes(POSITION=accessor(pos, G.VEC3, minmax=True), NORMAL=accessor(normals, G.VEC3))
        if uv is not None:
            attrs.TEXCOORD_0 = accessor(uv, G.VEC2)
        idx = accessor([0, 2, 1, 0, 3, 2], G.SCALAR, G.UNSIGNED_INT, G.ELEMENT_ARRAY_BUFFER)
        meshes.append(G.Mesh(primitives=[G.Primitive(attributes=attrs, indices=idx, material=material)]))
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, format="PNG")
    image = G.Image(bufferView=view(buf.getvalue()), mimeType="image/png")
    grey = G.PbrMetallicRoughness(baseColorFactor=[0.5, 0.5, 0.5, 1.0], metallicFactor=0.0)
    masked = G.PbrMetallicRoughness(baseColorFactor=[0.5, 0.5, 0.5, 1.0], metallicFactor=0.0,
                                    baseColorTexture=G.TextureInfo(index=0))
    gltf = G.GLTF2(asset=G.Asset(version="2.0"), meshes=meshes, nodes=[G.Node(mesh=i) for i in range(len(meshes))],
                   scenes=[G.Scene(nodes=list(range(len(meshes))))], scene=0, accessors=accessors, bufferViews=views,
                   materials=[G.Material(pbrMetallicRoughness=grey),
                              G.Material(pbrMetallicRoughness=masked, alphaMode="MASK", alphaCutoff=0.5)],
                   images=[image], textures=[G.Texture(source=0)], buffers=[G.Buffer(byteLength=len(blob))])
    gltf.set_binary_blob(bytes(blob))
    gltf.save_binary(str(path))
