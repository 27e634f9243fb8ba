"""The repacked atlas (baker/atlaspack.py): the skyline places boxes without overlap inside the map,
and a repacked xatlas atlas keeps every triangle's texel area and every chart's footprint while
passing the bake's padding rule (baker/lightmapuv.check) in a smaller map.

Expectations come from the boxes and the triangles themselves (areas in texels, the rule's
footprint), not from the packer."""

from __future__ import annotations

import numpy as np
import pytest

from baker import atlas as atlas_mod
from baker import atlaspack, lightmapuv
from baker.scene import Mesh


def _meshes(n: int = 12, seed: int = 3) -> list[Mesh]:
    import trimesh

    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        t = trimesh.creation.box(rng.uniform(0.2, 2.5, 3)) if i % 3 else trimesh.creation.icosphere(1, rng.uniform(0.2, 1))
        t.apply_translation(rng.uniform(-5, 5, 3))
        out.append(Mesh(name=f"m{i}", positions=np.asarray(t.vertices, np.float32),
                        normals=np.asarray(t.vertex_normals, np.float32), indices=np.asarray(t.faces, np.int32),
                        material=0))
    return out


def test_skyline_boxes_never_overlap_and_stay_in_the_map():
    rng = np.random.default_rng(0)
    sizes = rng.integers(2, 40, size=(300, 2))
    pos, turned, (w, h) = atlaspack.pack(sizes, 4096)
    wh = np.where(turned[:, None], sizes[:, ::-1], sizes)
    occ = np.zeros((h + atlaspack.GAP, w + atlaspack.GAP), np.int32)
    for (x, y), (bw, bh) in zip(pos, wh, strict=True):
        occ[y:y + bh, x:x + bw] += 1
    assert occ.max() == 1  # no texel in two boxes
    assert occ.sum() == int((sizes[:, 0] * sizes[:, 1]).sum())  # every box inside the map, whole
    assert (pos >= 0).all()
    # a skyline of boxes sorted by height packs well: at least 80 % of the map holds a box
    assert occ.sum() / occ.size > 0.8


def test_a_box_too_large_for_the_limit_leaves_no_packing():
    assert atlaspack.pack(np.array([[10, 10], [5000, 3]]), 4096) is None


def _texel_areas(meshes, atlas, size):
    """Per triangle its area in texels^2, and the corners (T, 3, 3) world and (T, 3, 2) UV."""
    pos = np.concatenate([m.positions[a.vmap][a.indices] for m, a in zip(meshes, atlas, strict=True)])
    uv = np.concatenate([a.uv1[a.indices] for a in atlas]).astype(np.float64)
    x = uv * np.asarray(size, np.float64)
    e1, e2 = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    return np.abs(0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])), pos, uv


@pytest.fixture(scope="module")
def packed(request):
    meshes = _meshes()
    old = atlas_mod.REPACK
    try:
        atlas_mod.REPACK = False
        raw, raw_size = atlas_mod._xatlas(meshes, 10.0)
        atlas_mod.REPACK = True
        new, new_size = atlas_mod._xatlas(meshes, 10.0)
    finally:
        atlas_mod.REPACK = old
    return meshes, raw, raw_size, new, new_size


def test_repacking_keeps_the_texel_density_and_shrinks_the_map(packed):
    meshes, raw, raw_size, new, new_size = packed
    a_raw, _, _ = _texel_areas(meshes, raw, raw_size)
    a_new, _, _ = _texel_areas(meshes, new, new_size)
    # the same triangles, each the same area in texels (moved and turned by whole texels), up to float32 UVs
    np.testing.assert_allclose(a_new, a_raw, rtol=1e-4, atol=1e-3)
    assert new_size[0] * new_size[1] < 0.8 * raw_size[0] * raw_size[1]
    for a, b in zip(raw, new, strict=True):
        assert np.array_equal(a.indices, b.indices) and np.array_equal(a.vmap, b.vmap)


def test_the_repacked_atlas_passes_the_padding_rule_with_each_charts_footprint(packed):
    meshes, raw, raw_size, new, new_size = packed
    _, pos, uv = _texel_areas(meshes, new, new_size)
    v = lightmapuv.check(pos, uv, new_size, 10.0)
    assert v.ok, v.reason
    _, pos_r, uv_r = _texel_areas(meshes, raw, raw_size)
    v_raw = lightmapuv.check(pos_r, uv_r, raw_size, 10.0)
    assert v_raw.ok, v_raw.reason
    # the same charts, and the same texels under them: a whole-texel move keeps each footprint
    assert v.charts == v_raw.charts
    assert v.texels == v_raw.texels


def test_charts_are_numbered_mesh_by_mesh_and_never_joined_across_meshes():
    """Three meshes at once: mesh 0 holds two quads apart in UV (two charts), mesh 1 has vertices
    and no triangle, mesh 2 is mesh 0's first quad again (same positions, same UVs): its own chart."""
    from baker.atlasmesh import AtlasMesh

    quad_p = np.array([[0, 0, 0], [1, 0, 0], [1, 0, 1], [0, 0, 1]], np.float64)
    quad_t = np.array([[0, 1, 2], [0, 2, 3]])
    uv_a = np.array([[0.1, 0.1], [0.3, 0.1], [0.3, 0.3], [0.1, 0.3]], np.float32)
    p0 = np.concatenate([quad_p, quad_p + [2, 0, 0]])
    m0 = AtlasMesh(np.arange(8), np.concatenate([quad_t, quad_t + 4]).astype(np.int32),
                   np.concatenate([uv_a, uv_a + 0.5]))
    m1 = AtlasMesh(np.arange(3), np.zeros((0, 3), np.int32), np.zeros((3, 2), np.float32))
    m2 = AtlasMesh(np.arange(4), quad_t.astype(np.int32), uv_a.copy())
    labels, n = atlaspack.charts_of([p0, quad_p[:3], quad_p], [m0, m1, m2])
    assert n == 3
    assert labels[0].tolist() == [0, 0, 0, 0, 1, 1, 1, 1]
    assert labels[1].tolist() == [0, 0, 0]  # nothing moves them apart from chart 0
    assert labels[2].tolist() == [2, 2, 2, 2]
