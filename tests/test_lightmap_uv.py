"""Artists' lightmap UVs ([bake] lightmap_uv, baker/lightmapuv.py and baker/atlas.py).

The layouts are written here by hand, so every expectation comes from the case itself: where the
charts sit, how many texels apart, at which resolution R = ceil(density sqrt(world / UV area)).
"""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

from baker import lightmapuv, seams
from baker.atlas import build_atlas
from baker.errors import DirlightError
from baker.geometry import flatten
from baker.scene import Material, Mesh


def grid(name: str, rects: list[tuple], n: int = 2, z: float = 0.0, scale: float = 1.0) -> Mesh:
    """A flat mesh in the z = const plane: per rect ((x0, y0, sx, sy) metres, (u0, v0, su, sv)
    UV) one n x n grid of quads, its own vertices (so each rect is its own chart)."""
    pos, uv, idx = [], [], []
    for (x0, y0, sx, sy), (u0, v0, su, sv) in rects:
        t = np.linspace(0, 1, n + 1)
        gx, gy = np.meshgrid(t, t)
        s = np.stack([gx.ravel(), gy.ravel()], 1)
        base = sum(len(p) for p in pos)
        pos.append(np.column_stack([scale * (x0 + sx * s[:, 0]), scale * (y0 + sy * s[:, 1]), np.full(len(s), z)]))
        uv.append(np.column_stack([u0 + su * s[:, 0], v0 + sv * s[:, 1]]))
        i = np.arange(n)
        a = (i[None, :] + (n + 1) * i[:, None]).ravel() + base
        idx += [np.stack([a, a + 1, a + n + 2], 1), np.stack([a, a + n + 2, a + n + 1], 1)]
    p = np.concatenate(pos).astype(np.float32)
    return Mesh(name=name, positions=p, normals=np.tile(np.float32([0, 0, 1]), (len(p), 1)),
                indices=np.concatenate(idx).astype(np.int32), material=0,
                uv1=np.concatenate(uv).astype(np.float32))


def corners(m: Mesh):
    return m.positions[m.indices], m.uv1[m.indices]


def two_charts(gap_uv: float, width: float = 0.3) -> Mesh:
    """Two 1 x 1 m quads (5 m apart in the world) mapped to squares `width` wide, side by side,
    `gap_uv` apart, centred in [0, 1]."""
    u0 = 0.5 - width - gap_uv / 2
    return grid("pair", [((0, 0, 1, 1), (u0, 0.35, width, width)),
                         ((5, 0, 1, 1), (0.5 + gap_uv / 2, 0.35, width, width))])


# ---------------------------------------------------------------- the validity rule


def test_resolution_is_the_density_over_the_uv_scale():
    m = two_charts(0.1)  # 2 m^2 of world on 2 x 0.09 of UV area
    assert lightmapuv.resolution(*corners(m), 8.0) == math.ceil(8 * math.sqrt(2 / 0.18))


@pytest.mark.parametrize("gap_texels, ok", [(1.0, False), (1.9, False), (3.05, True), (5.0, True)])
def test_padding_between_charts_in_texels(gap_texels, ok):
    """Under 2 texels between charts never leave room for bilinear padding and the dilation
    ring, over 3 always do (module doc of lightmapuv)."""
    r = 100
    v = lightmapuv.check(*corners(two_charts(gap_texels / r)), (r, r), 30.0)
    assert v.ok is ok, v.reason
    assert v.charts == 2
    if not ok:
        assert "padding" in v.reason and f"{r}x{r}" in v.reason


def test_a_layout_valid_at_one_resolution_has_no_padding_room_at_a_lower_one():
    m = two_charts(0.04)  # 4 texels at R = 100, 1.2 at R = 30
    assert lightmapuv.check(*corners(m), (100, 100), 30.0).ok
    low = lightmapuv.check(*corners(m), (30, 30), 9.0)
    assert not low.ok and "padding" in low.reason


def test_half_texel_margin_at_the_map_border():
    r = 40
    inside = grid("m", [((0, 0, 1, 1), (0.5 / r, 0.5 / r, 1 - 1 / r, 1 - 1 / r))])
    assert lightmapuv.check(*corners(inside), (r, r), float(r)).ok
    touching = grid("m", [((0, 0, 1, 1), (0.0, 0.5 / r, 1 - 1 / r, 1 - 1 / r))])  # u = 0: half a texel short of the margin
    v = lightmapuv.check(*corners(touching), (r, r), float(r))
    assert not v.ok and "outside [0, 1]" in v.reason
    beyond = grid("m", [((0, 0, 1, 1), (0.1, 0.1, 1.1, 0.5))])
    v = lightmapuv.check(*corners(beyond), (r, r), float(r))
    assert not v.ok and "outside [0, 1]" in v.reason and "u in [0.1, 1.2]" in v.reason


def test_overlapping_charts_are_rejected():
    m = grid("stacked", [((0, 0, 1, 1), (0.1, 0.1, 0.5, 0.5)), ((3, 0, 1, 1), (0.3, 0.3, 0.5, 0.5))])
    v = lightmapuv.check(*corners(m), (64, 64), 20.0)
    assert not v.ok and v.reason.startswith("overlapping")
    # 0.3 x 0.3 of each 0.5 x 0.5 square is covered twice: 0.09 / (2 x 0.25 - 0.09) of the samples
    share = float(v.reason.split(": ")[1].split("%")[0]) / 100
    assert share == pytest.approx(0.09 / 0.41, abs=0.02)


def test_a_fold_inside_one_chart_is_rejected():
    m = grid("fold", [((0, 0, 1, 1), (0.1, 0.1, 0.8, 0.8))], n=4)
    uv = m.uv1.copy()
    centre = 2 * 5 + 2  # the grid's middle vertex, pushed past its right neighbour
    uv[centre, 0] += 0.35
    m.uv1 = uv
    v = lightmapuv.check(*corners(m), (64, 64), 20.0)
    assert not v.ok and "folded" in v.reason


@pytest.mark.parametrize("bad, words", [(np.nan, "NaN"), ("line", "degenerate")])
def test_nan_and_degenerate_uvs_are_invalid(bad, words):
    m = grid("m", [((0, 0, 1, 1), (0.1, 0.1, 0.8, 0.8))], n=2)
    uv = m.uv1.copy()
    tri = m.indices[3]
    if bad == "line":  # the triangle's third corner on the line through its first two
        uv[tri[2]] = uv[tri[0]] + 0.5 * (uv[tri[1]] - uv[tri[0]])
        m.uv1 = uv
        v = lightmapuv.check(*corners(m), (64, 64), 64.0)
    else:
        uv[tri[0]] = bad
        m.uv1 = uv
        v = lightmapuv.check(*corners(m), (64, 64), 64.0)
    assert not v.ok and words in v.reason


def test_xatlas_layouts_pass_the_padding_rule():
    """The rule is no stricter than the packing the bake has always used."""
    import trimesh

    box = trimesh.creation.box((1.0, 2.0, 0.5))
    sphere = trimesh.creation.icosphere(2, 1.0)
    meshes = [Mesh(name=n, positions=np.asarray(t.vertices, np.float32), normals=np.asarray(t.vertex_normals, np.float32),
                   indices=np.asarray(t.faces, np.int32), material=0) for n, t in (("box", box), ("ball", sphere))]
    atlas, size = build_atlas(meshes, 12.0, "generate")
    pos = np.concatenate([m.positions[a.vmap][a.indices] for m, a in zip(meshes, atlas, strict=True)])
    uv = np.concatenate([a.uv1[a.indices] for a in atlas])
    v = lightmapuv.check(pos, uv, size, 12.0)
    assert v.ok, v.reason
    assert v.charts >= 7


@pytest.mark.slow
def test_a_100k_triangle_layout_checks_in_well_under_two_seconds():
    rects = [((3 * i, 3 * j, 1, 1), (0.02 + 0.5 * i, 0.02 + 0.5 * j, 0.46, 0.46)) for i in range(2) for j in range(2)]
    m = grid("big", rects, n=112)
    pos, uv = corners(m)
    assert len(pos) == 100352
    lightmapuv.check(pos[:8], uv[:8], (1024, 1024), 1.0)  # numba's cached compile, once per process
    for r in (1024, 2048):
        t = time.perf_counter()
        v = lightmapuv.check(pos, uv, (r, r), r / 2.0)
        seconds = time.perf_counter() - t
        assert v.ok and v.charts == 4, v.reason
        assert seconds < 2.0, f"{seconds:.2f} s at {r}x{r}"
        print(f"100k triangles checked at {r}x{r} in {seconds:.3f} s")


# ---------------------------------------------------------------- the atlas


def test_a_valid_layout_is_used_exactly():
    m = two_charts(0.1)
    r = math.ceil(8 * math.sqrt(2 / 0.18))
    atlas, size = build_atlas([m], 8.0, "TEXCOORD_1")
    assert size == (r, r)
    assert atlas[0].source == "TEXCOORD_1"
    np.testing.assert_array_equal(atlas[0].indices, m.indices)
    np.testing.assert_array_equal(atlas[0].vmap, np.arange(len(m.positions)))
    np.testing.assert_allclose(atlas[0].uv1, m.uv1, atol=1e-6)


def _transform(uv_file, uv_atlas, size):
    """The packing transform, fitted: atlas texel edges = M (file UV) + t -> M (2, 2), t (2,), residual."""
    a = np.column_stack([uv_file, np.ones(len(uv_file))]).astype(np.float64)
    coef, *_ = np.linalg.lstsq(a, uv_atlas.astype(np.float64) * size, rcond=None)
    return coef[:2].T, coef[2], float(np.abs(a @ coef - uv_atlas * np.asarray(size)).max())


def assert_rigid(uv_file, uv_atlas, size, r):
    """The layout is only scaled by its R, turned or mirrored in 90 degree steps and moved by
    whole texels (so its texel grid lands on the atlas's)."""
    m, t, res = _transform(uv_file, uv_atlas, size)
    assert res < 1e-3
    p = m / r
    np.testing.assert_allclose(p, np.round(p), atol=1e-4)
    assert abs(np.linalg.det(np.round(p))) == 1
    np.testing.assert_allclose(t, np.round(t), atol=1e-3)


def test_each_mesh_its_own_layout_packed_as_rigid_blocks_at_its_density():
    """Two instances of one mesh (the same layout, so not one layout together), one twice as
    large in the world: each keeps its layout, scaled by its own R, at whole-texel offsets."""
    a = two_charts(0.1)
    b = two_charts(0.1)
    b.name = "pair2x"
    b.positions = (b.positions * 2 + np.float32([0, 20, 0])).astype(np.float32)
    density = 8.0
    r_a, r_b = math.ceil(density * math.sqrt(2 / 0.18)), math.ceil(density * math.sqrt(8 / 0.18))
    atlas, size = build_atlas([a, b], density, "TEXCOORD_1")
    assert [x.source for x in atlas] == ["TEXCOORD_1", "TEXCOORD_1"]
    for m, x, r in ((a, atlas[0], r_a), (b, atlas[1], r_b)):
        assert_rigid(m.uv1, x.uv1, size, r)
    # the blocks do not overlap, and the packed atlas is itself a valid layout at its size
    pos = np.concatenate([m.positions[m.indices] for m in (a, b)])
    uv = np.concatenate([x.uv1[x.indices] for x in atlas])
    v = lightmapuv.check(pos, uv, size, density)
    assert v.ok, v.reason
    assert v.charts == 4


def test_charts_that_span_meshes_stay_one_layout():
    """A chart split between two primitives (one quad strip, two materials) shares its edge in
    position and UV; both meshes keep the same transform, so the edge is no seam."""
    left = grid("left", [((0, 0, 1, 1), (0.1, 0.3, 0.4, 0.4))], n=4)
    right = grid("right", [((1, 0, 1, 1), (0.5, 0.3, 0.4, 0.4))], n=4)
    other = grid("other", [((0, 5, 1, 1), (0.2, 0.2, 0.6, 0.6))], n=2)  # overlaps both in UV: its own block
    atlas, size = build_atlas([left, right, other], 10.0, "TEXCOORD_1")
    m1, t1, _ = _transform(left.uv1, atlas[0].uv1, size)
    m2, t2, _ = _transform(right.uv1, atlas[1].uv1, size)
    np.testing.assert_allclose(m1, m2, atol=1e-4)
    np.testing.assert_allclose(t1, t2, atol=1e-4)
    scene = SimpleNamespace(meshes=[left, right], materials=[Material("m", np.ones(3, np.float32), np.zeros(3, np.float32))])
    tris = flatten(scene, atlas[:2])
    assert len(seams.find_seams(tris, size)) == 0


def test_auto_mixes_artist_blocks_and_xatlas_charts_and_says_why():
    good = two_charts(0.1)
    bad = grid("stacked", [((0, 9, 1, 1), (0.1, 0.1, 0.5, 0.5)), ((3, 9, 1, 1), (0.3, 0.3, 0.5, 0.5))])
    plain = grid("plain", [((0, 12, 2, 1), (0, 0, 1, 1))])
    plain.uv1 = None
    lines = []
    atlas, size = build_atlas([good, bad, plain], 8.0, "auto", log=lines.append)
    assert [a.source for a in atlas] == ["TEXCOORD_1", "xatlas", "xatlas"]
    assert atlas[1].reason.startswith("TEXCOORD_1 is not a valid lightmap layout: overlapping")
    assert atlas[2].reason == "no TEXCOORD_1"
    why = [s for s in lines if "'stacked'" in s]
    assert len(why) == 1 and "overlapping" in why[0] and "\n" not in why[0]
    assert not any("'pair'" in s or "'plain'" in s for s in lines)
    assert_rigid(good.uv1, atlas[0].uv1, size, math.ceil(8 * math.sqrt(2 / 0.18)))
    meshes = [good, bad, plain]
    pos = np.concatenate([m.positions[a.vmap][a.indices] for m, a in zip(meshes, atlas, strict=True)])
    uv = np.concatenate([a.uv1[a.indices] for a in atlas])
    v = lightmapuv.check(pos, uv, size, 8.0)  # the artist block and xatlas's block leave each other padding
    assert v.ok, v.reason


def test_texcoord_1_mode_stops_on_a_missing_or_invalid_layout():
    plain = grid("plain", [((0, 0, 1, 1), (0.1, 0.1, 0.8, 0.8))])
    plain.uv1 = None
    with pytest.raises(DirlightError, match=r"mesh 'plain' has no TEXCOORD_1"):
        build_atlas([plain], 8.0, "TEXCOORD_1")
    good = two_charts(0.1)
    with pytest.raises(DirlightError, match=r"mesh 'plain': no TEXCOORD_1"):
        build_atlas([good, plain], 8.0, "TEXCOORD_1")
    out = grid("out", [((0, 0, 1, 1), (0.5, 0.5, 0.8, 0.8))])
    with pytest.raises(DirlightError, match=r"mesh 'out': TEXCOORD_1 is not a valid lightmap layout: outside \[0, 1\]"):
        build_atlas([good, out], 8.0, "TEXCOORD_1")
    tight = two_charts(0.02)  # 0.7 texels apart at R = 27
    with pytest.raises(DirlightError, match=r"mesh 'pair': .*padding") as e:
        build_atlas([tight], 8.0, "TEXCOORD_1")
    assert "\n" not in str(e.value)


def test_generate_ignores_texcoord_1():
    atlas, _ = build_atlas([two_charts(0.1)], 8.0, "generate")
    assert atlas[0].source == "xatlas" and atlas[0].reason == ""


# ---------------------------------------------------------------- the bake


def test_a_tiny_bake_on_an_artist_layout(tmp_path):
    """A 4 x 4 m floor under a uniform sky, its TEXCOORD_1 two charts (the halves x < 0, x > 0)
    with a UV seam down the middle: the bake uses the layout as drawn, stitches the seam and
    bakes E = pi L everywhere on it (every ray escapes). 256 samples: the gather shares one
    stratified set of directions per chunk, whose quadrature error at 8 samples is -17.5% on
    every texel alike (on xatlas UVs too)."""
    from scenegen import quad, write_scene

    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake
    from baker.query import irradiance_at
    from baker.scene import load_scene

    L = np.array([0.3, 0.4, 0.6])
    path = write_scene(tmp_path / "floor", {"floor": quad([0, 0, 0], [4, 4], 1, "floor")},
                       f"[sky]\nradiance = {L.tolist()}\n[bake]\nlightmap_uv = \"TEXCOORD_1\"\n"
                       '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
    scene = load_scene(path)
    # in the floor's plane y = 0: grid x -> world x, grid y -> world -z (faces +y, counter-clockwise)
    m = grid("floor", [((-2, -2, 2, 4), (0.05, 0.1, 0.4, 0.8)), ((0, -2, 2, 4), (0.55, 0.1, 0.4, 0.8))], n=4)
    p = m.positions.copy()
    m.positions = np.column_stack([p[:, 0], p[:, 2], -p[:, 1]]).astype(np.float32)
    m.normals = np.tile(np.float32([0, 1, 0]), (len(p), 1))
    m.material = scene.meshes[0].material
    scene.meshes = [m]
    cfg = resolve_config(scene, "draft", samples=256, bounces=0, texel_density=8.0, workers=1, probe_spacing=4.0)
    assert cfg.lightmap_uv == "TEXCOORD_1"
    lines = []
    b = read_bake(bake(scene, cfg, out=tmp_path / "floor.bake", log=lines.append))
    r = math.ceil(8 * math.sqrt(16 / 0.64))  # 40: the charts 4 texels apart, 2 from the border
    assert b.size == (r, r)
    np.testing.assert_allclose(b.atlas[0].uv1, m.uv1, atol=1e-6)
    assert b.manifest["settings"]["lightmap_uv"] == "TEXCOORD_1"
    assert b.manifest["stats"]["lightmap_uv"] == [{"mesh": "floor", "source": "TEXCOORD_1"}]
    from baker.post import chart_labels

    assert chart_labels(b.valid).max() == 2  # the artist's two charts stay apart: the filters see two charts
    st = b.manifest["stats"]["seams"]
    assert st["seam_edges"] == 4 and st["creases"] == 0  # the 4 grid edges along x = 0, coplanar
    t = np.linspace(-1.9, 1.9, 9)
    x, z = np.meshgrid(t, t)
    pts = np.column_stack([x.ravel(), np.zeros(x.size), z.ravel()])
    e = irradiance_at(scene, b, 0, pts, [0, 1, 0])
    assert np.abs(e / (np.pi * L) - 1).max() < 0.01
    # the mode is part of the bake key: another mode is another bake
    assert resolve_config(scene, "draft", lightmap_uv="generate").key("h") != cfg.key("h")


def test_the_cli_flag_stops_with_one_line_where_a_mesh_has_no_texcoord_1(tmp_path, capsys):
    from scenegen import quad, write_scene

    from dirlight.cli import main

    path = write_scene(tmp_path / "plain", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")},
                       '[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 4\nbounces = 0\n'
                       '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
    code = main(["bake", str(path), "--workers", "1", "--lightmap-uv", "TEXCOORD_1"])
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2
    assert len(err) == 1 and "has no TEXCOORD_1" in err[0]
    assert not (tmp_path / "plain" / "plain.bake").exists()
