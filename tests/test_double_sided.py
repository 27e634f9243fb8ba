"""Double-sided surfaces get a lightmap side each (baker/sides.py, docs/leaks.md).

A double-sided quad lit only from behind (the sun on its back side, nothing else in the scene):
its back must bake and show the Lambert radiance albedo / pi x E_sun cos(theta) of the sun on the
back; its front, which no light reaches, must be dark. Before the split the back read the front's
texels, baked over the front hemisphere: black.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import make_scene, material, quad

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.geometry import flatten
from baker.query import irradiance_at
from baker.scene import Camera, Sun
from baker.sides import split_double_sided
from baker.variant import Base, Variant, default_variant
from viewer.camera import View
from viewer.options import FrameOptions
from viewer.renderer import LINEAR, Renderer

ALBEDO = np.array([0.8, 0.6, 0.4])
SUN_E = 3.0
SUN_DIR = np.array([0.0, 0.5, -np.sqrt(0.75)])  # towards the sun: behind the quad (normal +z), 30 deg up
COS = float(np.sqrt(0.75))  # cos(theta) of the sun on the back (normal -z)
SIZE = 32
BEHIND = Camera("behind", np.array([0.0, 0.0, -1.5]), np.array([0.0, 0.0, 0.0]), 60.0)
FRONT = Camera("front", np.array([0.0, 0.0, 1.5]), np.array([0.0, 0.0, 0.0]), 60.0)
TOL = 0.01  # relative: half-float maps (2^-11) and the sun cone's Monte Carlo (0.1 deg wide)


def _scene(double_sided: bool = True):
    m = material(ALBEDO, name="leaf")
    m.specular = 0.0  # Lambert only: the closed form has no specular lobe
    m.double_sided = double_sided
    scene = make_scene([quad((0, 0, 0), (2, 0, 0), (0, 2, 0), 0, "leaf")], [m], [BEHIND, FRONT],
                       size=(SIZE, SIZE))
    scene.sun = Sun(direction=SUN_DIR, irradiance=np.full(3, SUN_E), angular_diameter_deg=0.1)
    return scene


@pytest.fixture(scope="module")
def baked(tmp_path_factory):
    scene = _scene()
    cfg = resolve_config(scene, workers=2, samples=16, bounces=1, texel_density=4.0)
    folder = bake(scene, cfg, out=tmp_path_factory.mktemp("ds") / "b", log=lambda m: None)
    return scene, read_bake(folder)


def test_split_gives_the_back_its_own_mesh_and_one_sided_materials():
    scene = _scene()
    split = split_double_sided(scene)
    assert len(split.meshes) == 2 and split.meshes[1].back and split.meshes[0].twin == 1
    front, back = split.meshes
    assert not split.materials[front.material].double_sided and front.material == back.material
    np.testing.assert_array_equal(back.normals, -front.normals)
    np.testing.assert_array_equal(back.indices, front.indices[:, [0, 2, 1]])
    p = back.positions[back.indices]
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    assert np.all(n[:, 2] < 0)  # the back copy's winding faces -z
    assert split_double_sided(split) is split
    one = _scene(double_sided=False)
    assert split_double_sided(one) is one  # nothing double-sided: the scene itself, unchanged


def test_the_back_bakes_the_sun_behind_and_the_front_nothing(baked):
    scene, b = baked
    split = split_double_sided(scene)
    t = np.linspace(-1.5, 1.5, 7)
    x, y = (a.ravel() for a in np.meshgrid(t, t))
    pts = np.column_stack([x, y, np.zeros_like(x)])
    e_back = irradiance_at(split, b, 1, pts, [0, 0, -1.0])
    e_front = irradiance_at(split, b, 0, pts, [0, 0, 1.0])
    np.testing.assert_allclose(e_back, SUN_E * COS, rtol=TOL)
    assert np.abs(e_front).max() < 1e-3 * SUN_E


def test_the_tracer_sees_one_surface_and_a_ray_from_behind_reads_the_back(baked):
    scene, b = baked
    tris = flatten(scene, b.atlas)
    assert len(tris) == 4 and tris.traced == 2 and tris.back.tolist() == [False, False, True, True]
    tr = tris.tracer()
    hits = tr.intersect(np.array([[0.3, 0.2, -1.0]]), np.array([[0.0, 0.0, 1.0]]))
    assert hits["geomID"][0] >= 0 and hits["primID"][0] < 2 and abs(hits["tfar"][0] - 1.0) < 1e-5


def _render(ctx, scene, b, cam, mode):
    # `mode` with the scene's default sun layer (its [sun] layer, where the bake holds it)
    variant = Variant(Base(mode), sun=default_variant(scene).sun and b.has_sun_layer)
    r = Renderer(ctx, scene, b, FrameOptions.for_scene(scene, variant, deferred=False))
    try:
        frame = r.frame(View.from_camera(cam), (SIZE, SIZE))
        r.render(frame, outputs=LINEAR)
        return r.read_radiance()
    finally:
        r.release()


@pytest.mark.parametrize("mode", ["sh", "ad", "flat"])
def test_seen_from_behind_it_is_lit_and_from_the_front_dark(ctx, baked, mode):
    scene, b = baked
    want = ALBEDO / np.pi * SUN_E * COS  # Lambert: albedo / pi x E_sun cos(theta)
    back = _render(ctx, scene, b, BEHIND, mode)
    np.testing.assert_allclose(back, np.broadcast_to(want, back.shape), rtol=TOL)
    front = _render(ctx, scene, b, FRONT, mode)
    assert np.abs(front).max() < 1e-3 * want.max()


def test_texcoord_1_mode_keeps_the_front_layout_and_charts_the_back():
    """lightmap_uv = "TEXCOORD_1": the file's layout is the front's; the back copy, which has
    none, is charted by xatlas instead of stopping the bake."""
    from baker.atlas import build_atlas

    scene = _scene()
    scene.meshes[0].uv1 = (0.1 + 0.8 * scene.meshes[0].uv0).astype(np.float32)  # inside [0, 1] with a margin
    split = split_double_sided(scene)
    atlas, size = build_atlas(split.meshes, 4.0, "TEXCOORD_1")
    assert [a.source for a in atlas] == ["TEXCOORD_1", "xatlas"]
    tris = flatten(split, atlas)
    w, h = size
    # the two sides' charts do not overlap in the lightmap
    front = tris.uv1[:2].reshape(-1, 2) * [w, h]
    back = tris.uv1[2:].reshape(-1, 2) * [w, h]
    assert front[:, 0].max() < back[:, 0].min() or back[:, 0].max() < front[:, 0].min() \
        or front[:, 1].max() < back[:, 1].min() or back[:, 1].max() < front[:, 1].min()


def test_the_back_copy_reverses_the_normal_mapped_normal_as_the_flipped_path_did(ctx, tmp_path):
    """The back copy carries the front's tangents negated (xyz and w): its normal-mapped normal is
    the front's reversed (glTF 2.0 §3.9.5), what the viewer's flipped-normal path gave the back
    face of an unsplit double-sided quad (tests/test_viewer_alpha.py). A 40 degree tilt toward +u
    under SH light from a sun; each side's texels hold the same SH, so only the normal differs."""
    from conftest import constant_sh, make_bake
    from test_viewer_alpha import FG, L_BG, L_FG, away_quad, check_image, lambert, layered_scene, render

    from baker import sh

    t = np.radians(40.0)
    texel = (np.array([np.sin(t), 0.0, np.cos(t)]) + 1) / 2
    # the sun off both tangent axes, so a tilt toward -u would not read the same as toward +u
    coeffs = constant_sh((0.05, 0.05, 0.05)) + sh.project_delta(np.array([0.48, 0.36, 0.8]), L_FG).astype(np.float32)
    for mesh, n_geo in ((quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0), (0, 0, 1.0)), (away_quad(), (0, 0, -1.0))):
        front = lambert(FG, "bumpy")
        front.double_sided = True
        front.normal_texture = np.tile(texel, (4, 4, 1)).astype(np.float32)
        scene, _ = layered_scene(front, mesh)
        split = split_double_sided(scene)
        assert [m.back for m in split.meshes] == [False, False, True]
        bake_ = make_bake(split, [coeffs, constant_sh(L_BG), coeffs])  # an atlas of the split scene
        tangent = np.array([1.0, 0.0, 0.0]) if n_geo[2] > 0 else np.array([0.0, 1.0, 0.0])  # dp/du
        n_front = np.sin(t) * tangent + np.cos(t) * np.array(n_geo)
        n_seen = n_front if n_geo[2] > 0 else -n_front
        want = np.broadcast_to(FG / np.pi * sh.irradiance(coeffs.astype(np.float64), n_seen), (16, 16, 3))
        check_image(render(ctx, scene, bake_, mode="sh"), want, tmp_path, f"split_normal_map_side{n_geo[2]:+.0f}",
                    rtol=3e-3)


def _view_factor_parallel_square(half: float, h: float) -> float:
    """A point facing a parallel square of half-width `half` centred `h` below it: the four
    corner-rectangle view factors (Howell's catalogue, B-3: differential area to a parallel
    rectangle over one corner)."""
    a = b = half / h
    qa, qb = np.sqrt(1 + a * a), np.sqrt(1 + b * b)
    return 4 * (a / qa * np.arctan(b / qa) + b / qb * np.arctan(a / qb)) / (2 * np.pi)


def test_a_bounce_ray_that_hits_the_back_reads_the_backs_light(tmp_path):
    """A 20 x 20 m double-sided plane whose back faces up into the sun (30 deg above the horizon:
    cos = 0.5 on the back), and a 1 x 1 m black one-sided receiver 2 m above it facing down, which
    sees only the plane's back (its gather rays hit the traced front copy from behind). The back is
    Lambertian with L = albedo / pi x E_sun cos, so the receiver's irradiance is L pi F, F the
    view factor of the square. Before the split the back was black to bounce rays: 0.
    Tolerance 2%: the receiver's own shadow on the plane (1 m^2 at 4 m, ~0.1% of F), the
    hemisphere rays' noise over the receiver's 16 texels, half-float maps."""
    plane_m = material((0.8, 0.8, 0.8), name="plane")
    plane_m.specular = 0.0
    plane_m.double_sided = True
    recv_m = material((0.0, 0.0, 0.0), name="receiver")
    recv_m.specular = 0.0
    plane = quad((0, 0, 0), (10, 0, 0), (0, 0, 10), 0, "plane")  # u x v = -y: the front faces down
    receiver = quad((0, 2, 0), (0.5, 0, 0), (0, 0, 0.5), 1, "receiver")  # faces down at y = 2
    scene = make_scene([plane, receiver], [plane_m, recv_m], [FRONT])
    sun = np.array([0.0, 0.5, np.sqrt(0.75)])  # 30 deg up, towards +z: cos 0.5 on the back (+y)
    scene.sun = Sun(direction=sun, irradiance=np.full(3, SUN_E), angular_diameter_deg=0.1)
    cfg = resolve_config(scene, workers=2, samples=256, bounces=1, texel_density=4.0)
    b = read_bake(bake(scene, cfg, out=tmp_path / "b", log=lambda m: None))
    split = split_double_sided(scene)
    assert [m.back for m in split.meshes] == [False, False, True]
    e_back = irradiance_at(split, b, 2, np.array([[3.0, 0.0, -3.0]]), [0, 1.0, 0])  # away from the receiver's shadow
    np.testing.assert_allclose(e_back, SUN_E * 0.5, rtol=TOL)
    t = np.linspace(-0.3, 0.3, 3)
    x, z = (a.ravel() for a in np.meshgrid(t, t))
    e = irradiance_at(split, b, 1, np.column_stack([x, np.full_like(x, 2.0), z]), [0, -1.0, 0])
    want = 0.8 * SUN_E * 0.5 * _view_factor_parallel_square(10.0, 2.0)
    np.testing.assert_allclose(e.mean(0), want, rtol=0.02)  # measured: -0.15%
