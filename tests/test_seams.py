"""Seam stitching (baker/seams.py): footprints, detection, the solve, and where it can fail."""

from __future__ import annotations

import numpy as np
import pytest

from baker import seams as S
from baker.geometry import Triangles


def _tris(positions, uv1, normals=None) -> Triangles:
    """(T, 3, 3) positions, (T, 3, 2) uv1 -> Triangles with flat normals unless given."""
    p = np.asarray(positions, np.float32)
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(cross, axis=1)
    fn = cross / np.maximum(length, 1e-20)[:, None]
    nrm = np.repeat(fn[:, None], 3, 1) if normals is None else np.asarray(normals, np.float32)
    t = len(p)
    return Triangles(positions=p, normals=nrm.astype(np.float32), uv0=np.zeros((t, 3, 2), np.float32),
                     uv1=np.asarray(uv1, np.float32), material=np.zeros(t, np.int32), face_normal=fn.astype(np.float32),
                     area=(0.5 * length).astype(np.float32), closed=np.zeros(t, bool))


SIZE = (16, 16)
QUAD = [[[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 0, 0], [1, 1, 0], [0, 1, 0]]]  # shared edge (0,0,0)-(1,1,0)


def _split_quad(offset=(8.0, 0.0)):
    """The quad's two triangles in two charts: the second one moved by `offset` texels."""
    ox, oy = offset[0] / SIZE[0], offset[1] / SIZE[1]
    uv_a = [[2 / 16, 2 / 16], [6 / 16, 2 / 16], [6 / 16, 6 / 16]]
    uv_b = [[2 / 16 + ox, 2 / 16 + oy], [6 / 16 + ox, 6 / 16 + oy], [2 / 16 + ox, 6 / 16 + oy]]
    return _tris(QUAD, [uv_a, uv_b])


# --- footprints -------------------------------------------------------------------------------

def test_footprint_at_a_texel_centre_is_that_texel():
    idx, wts = S.bilinear_footprint(np.array([[(3 + 0.5) / 16, (5 + 0.5) / 16]]), SIZE)
    assert wts[0, 0] == pytest.approx(1.0) and idx[0, 0] == 5 * 16 + 3
    assert np.allclose(wts.sum(1), 1)


def test_footprint_uses_floor_not_round():
    # x = u W - 0.5 = 3.4: taps 3 and 4 with weights 0.6, 0.4 (round() would centre it on 3)
    idx, wts = S.bilinear_footprint(np.array([[3.9 / 16, 0.5 / 16]]), SIZE)
    got = {int(i): w for i, w in zip(idx[0], wts[0], strict=True) if w > 0}
    assert got.keys() == {3, 4} and got[3] == pytest.approx(0.6) and got[4] == pytest.approx(0.4)


def test_footprint_matches_gl_linear_sampling(ctx):
    """The same weights as the GPU: sample a random texture at random uvs both ways."""
    import moderngl

    from viewer.context import release_framebuffer

    rng = np.random.default_rng(0)
    img = rng.random((16, 16)).astype(np.float32)
    uv = rng.uniform(-0.05, 1.05, (64, 2))
    idx, wts = S.bilinear_footprint(uv, SIZE)
    expected = np.sum(img.ravel()[idx] * wts, 1)
    tex = ctx.texture(SIZE, 1, img.tobytes(), dtype="f4")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    prog = ctx.program(
        vertex_shader="#version 330\nin vec2 in_uv; out vec2 v_uv; uniform int n;\n"
                      "void main(){ v_uv = in_uv; float x = (float(gl_VertexID) + 0.5) / float(n) * 2.0 - 1.0;\n"
                      "gl_Position = vec4(x, 0.0, 0.0, 1.0); gl_PointSize = 1.0; }",
        fragment_shader="#version 330\nin vec2 v_uv; uniform sampler2D t; out vec4 f;\nvoid main(){ f = vec4(texture(t, v_uv).r); }")
    prog["n"].value = len(uv)
    vbo = ctx.buffer(uv.astype(np.float32).tobytes())
    vao = ctx.vertex_array(prog, [(vbo, "2f", "in_uv")])
    target = ctx.texture((len(uv), 1), 4, dtype="f4")
    fbo = ctx.framebuffer([target])
    fbo.use()
    fbo.clear()
    tex.use(0)
    vao.render(moderngl.POINTS)
    got = np.frombuffer(target.read(), np.float32).reshape(len(uv), 4)[:, 0]
    release_framebuffer(fbo)
    for o in (vao, vbo, target, tex, prog):
        o.release()
    assert np.abs(got - expected).max() < 2e-3  # GL's 8-bit subtexel weights


# --- detection --------------------------------------------------------------------------------

def test_a_split_quad_has_one_seam_and_a_welded_quad_none():
    seams = S.find_seams(_split_quad(), SIZE)
    assert len(seams) == 1 and not seams.crease[0]
    assert seams.length_texels[0] == pytest.approx(np.hypot(4, 4), rel=1e-5)
    joined = _split_quad(offset=(0.0, 0.0))
    assert len(S.find_seams(joined, SIZE)) == 0


def test_a_hard_crease_is_found_but_not_stitched():
    # two faces of a box edge at 90 degrees, in separate charts, flat normals
    pos = [[[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]]]
    uv = [[[1 / 16, 1 / 16], [5 / 16, 1 / 16], [5 / 16, 5 / 16]],
          [[9 / 16, 1 / 16], [13 / 16, 1 / 16], [13 / 16, 5 / 16]]]
    seams = S.find_seams(_tris(pos, uv), SIZE)
    assert len(seams) == 1 and seams.crease[0]
    pa, pb = S.stitch_points(seams)
    assert len(pa) == 0


def test_a_smooth_curved_surface_is_stitched():
    # the same 90-degree fold, but with shared smooth normals (a curved surface's tessellation)
    pos = [[[0, 0, 0], [1, 0, 0], [1, 0, 1]], [[0, 0, 0], [1, 0, 0], [1, 1, 0]]]
    n_edge = np.array([0, -1, -1]) / np.sqrt(2)
    normals = [[n_edge, n_edge, [0, -1, 0]], [n_edge, n_edge, [0, 0, -1]]]
    uv = [[[1 / 16, 1 / 16], [5 / 16, 1 / 16], [5 / 16, 5 / 16]],
          [[9 / 16, 1 / 16], [13 / 16, 1 / 16], [13 / 16, 5 / 16]]]
    seams = S.find_seams(_tris(pos, uv, normals), SIZE)
    assert len(seams) == 1 and not seams.crease[0]


def test_points_are_evenly_spaced_and_never_on_the_endpoints():
    seams = S.find_seams(_split_quad(), SIZE)
    pa, pb = S.stitch_points(seams, density=2.0)
    n = int(np.ceil(np.hypot(4, 4) * 2))
    assert len(pa) == n
    t = (pa[:, 0] - 2 / 16) / (4 / 16)
    assert np.allclose(np.diff(np.sort(t)), 1 / n) and t.min() > 0 and t.max() < 1
    assert np.allclose(pb - pa, [8 / 16, 0])


# --- the solve --------------------------------------------------------------------------------

def _field(seed=1):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.2, 1.0, (16, 16, 3)).astype(np.float32)


def _system(tris, lam=S.DEFAULT_LAMBDA, density=S.DEFAULT_DENSITY):
    pa, pb = S.stitch_points(S.find_seams(tris, SIZE), density)
    return S.build_system(pa, pb, SIZE, lam)


def test_stitching_closes_the_seam_and_touches_only_footprint_texels():
    img = _field()
    system = _system(_split_quad())
    out = S.stitch_maps({"m": img}, system)["m"]
    x0 = img.reshape(-1, 3)[system.texels]
    x1 = out.reshape(-1, 3)[system.texels]
    before, after = system.seam_residual(x0).mean(), system.seam_residual(x1).mean()
    assert after < before / 20
    untouched = np.ones(16 * 16, bool)
    untouched[system.texels] = False
    assert np.array_equal(out.reshape(-1, 3)[untouched], img.reshape(-1, 3)[untouched])


def test_lambda_to_zero_and_to_infinity():
    img = _field()
    tight = _system(_split_quad(), lam=1e-4)
    x0 = img.reshape(-1, 3)[tight.texels]
    assert tight.seam_residual(tight.solve(x0)).max() < 1e-5 * np.abs(x0).max()
    loose = _system(_split_quad(), lam=1e4)
    x = loose.solve(img.reshape(-1, 3)[loose.texels])
    assert np.abs(x - img.reshape(-1, 3)[loose.texels]).max() < 1e-6
    for bad in (0.0, -1.0, np.inf, np.nan):
        with pytest.raises(ValueError):
            S.build_system(np.zeros((1, 2)), np.zeros((1, 2)), SIZE, bad)


def test_black_texels_are_values_not_holes():
    img = _field()
    system = _system(_split_quad())
    img.reshape(-1, 3)[system.texels[: len(system.texels) // 2]] = 0.0  # one side black
    out = S.stitch_maps({"m": img}, system)["m"]
    x1 = out.reshape(-1, 3)[system.texels]
    assert system.seam_residual(x1).mean() < system.seam_residual(img.reshape(-1, 3)[system.texels]).mean() / 20
    assert np.isfinite(out).all()


def test_several_seams_sharing_texels_and_chart_corners():
    # a fan of 4 triangles around one vertex, each its own chart, corners packed next to each other
    c = [0.5, 0.5, 0]
    ring = [[1, 0.5, 0], [0.5, 1, 0], [0, 0.5, 0], [0.5, 0, 0]]
    pos = [[c, ring[i], ring[(i + 1) % 4]] for i in range(4)]
    base = [(3, 3), (5, 3), (5, 5), (3, 5)]  # chart corners one texel apart: footprints overlap
    uv = [[[(bx) / 16, (by) / 16], [(bx + 1.5) / 16, by / 16], [bx / 16, (by + 1.5) / 16]] for bx, by in base]
    tris = _tris(pos, uv)
    seams = S.find_seams(tris, SIZE)
    assert len(seams) == 4 and not seams.crease.any()
    img = _field(3)
    system = _system(tris)
    out = S.stitch_maps({"m": img}, system)["m"]
    assert np.isfinite(out).all()
    x0, x1 = img.reshape(-1, 3)[system.texels], out.reshape(-1, 3)[system.texels]
    assert system.seam_residual(x1).mean() < system.seam_residual(x0).mean() / 20


def test_an_edge_shorter_than_a_texel_and_zero_area_uv_triangles():
    short = _split_quad()
    short.uv1[:] = short.uv1 * 0.02 + 4 / 16  # the whole quad inside one texel: edges of 0.1 texel
    pa, pb = S.stitch_points(S.find_seams(short, SIZE))
    assert len(pa) >= 2 and np.isfinite(pa).all()
    img = _field()
    out = S.stitch_maps({"m": img}, S.build_system(pa, pb, SIZE))["m"]
    assert np.isfinite(out).all()
    flat = _split_quad()
    flat.uv1[1] = flat.uv1[1, 0]  # side B collapsed to one UV point
    system = _system(flat)
    out = S.stitch_maps({"m": img}, system)["m"]
    assert np.isfinite(out).all()


def test_no_seams_changes_nothing():
    tris = _split_quad(offset=(0.0, 0.0))
    system = _system(tris)
    img = _field()
    out = S.stitch_maps({"m": img, "sh": np.repeat(img[:, :, None], 9, 2)}, system)
    assert system.points == 0 and np.array_equal(out["m"], img)


def test_the_benchmark_grid_is_all_seams_and_stitches():
    from lab import seambench

    tris, size = seambench.grid_of_charts(3, cell=4, pad=2)
    seams = S.find_seams(tris, size)
    assert size == (20, 20) and len(seams) == 2 * 3 * 2 and not seams.crease.any()  # 12 interior edges
    r = seambench.measure(3)
    assert r["seam_edges"] == 12 and r["residual_ratio"] > 20


def _chart_field(tris, size, system, seed=0):
    """Per-chart offsets plus a gentle gradient at the system's texels (the shape of real seam
    errors: smooth along the seam, a jump across it) -> (k, 3)."""
    rng = np.random.default_rng(seed)
    tx, ty = system.texels % size[0], system.texels // size[0]
    chart = (tx // 6) * 1000 + ty // 6  # seambench charts are 4 texels + 2 padding
    offsets = rng.random((chart.max() + 1, 3))
    return offsets[chart] + 0.01 * (tx / size[0])[:, None]


@pytest.mark.parametrize("n", [8, 24])
def test_cg_matches_a_direct_solve_in_a_size_independent_number_of_iterations(n):
    from scipy import sparse
    from scipy.sparse.linalg import splu

    from lab.seambench import grid_of_charts

    tris, size = grid_of_charts(n)
    system, _ = S.prepare(tris, size)
    x0 = _chart_field(tris, size, system)
    x = system.solve(x0)
    k, p = len(system.texels), system.points
    rows = sparse.csr_matrix((system.w.ravel(), system.idx.ravel(), np.arange(0, 8 * p + 1, 8)), shape=(p, k))
    normal = (rows.T @ rows + system.lam ** 2 * sparse.identity(k)).tocsc()
    exact = splu(normal).solve(system.lam ** 2 * x0)
    err = np.abs(x - exact)
    assert err.mean() < 1e-4 and err.max() < 1e-3, (err.mean(), err.max())
    assert 5 < system.iterations <= 40  # measured 23-24 from 3k to 460k unknowns (docs/seams.md)
    assert system.seam_residual(x).mean() < system.seam_residual(x0).mean() / 20


def test_a_solve_that_does_not_converge_is_reported_and_stored(monkeypatch):
    """CG stopped after one iteration (CG_MAXITER = 1) on a seam that needs ~20: the stats say
    converged False with the iterations spent, and the bake log's line warns; the default solve
    says converged True."""
    img = _field()
    system = _system(_split_quad())
    stats: dict = {"enabled": True, "seam_edges": 1, "creases": 0}
    S.stitch_named(system, {"ambient": img}, stats)
    assert stats["converged"] and 0 < stats["cg_iterations"] < S.CG_MAXITER
    assert "WARNING" not in S.summary(stats)
    monkeypatch.setattr(S, "CG_MAXITER", 1)
    stats = {"enabled": True, "seam_edges": 1, "creases": 0}
    S.stitch_named(system, {"ambient": img}, stats)
    assert stats["converged"] is False and stats["cg_iterations"] == 1
    assert S.summary(stats).startswith("seams: WARNING: the stitch solve did not converge in 1 ")


# --- the vertex welding at scale (docs/bake.md) ---------------------------------------------------

def test_row_ids_are_np_unique_inverse():
    """The column-lexsort welding gives np.unique(axis=0)'s ids exactly (so every seam, stitch
    point and row of S is where it was), with duplicates, negative keys and a 4th (side) column."""
    rng = np.random.default_rng(0)
    for cols in (3, 4):
        key = rng.integers(-5, 5, size=(2000, cols)).astype(np.int64)
        key[1000:] = key[rng.integers(0, 1000, 1000)]  # many exact repeats
        want = np.unique(key, axis=0, return_inverse=True)[1].reshape(-1)
        assert np.array_equal(S.row_ids(key), want)
    assert S.row_ids(np.zeros((0, 3), np.int64)).shape == (0,)


@pytest.mark.slow
def test_stitched_maps_equal_np_unique_welding(monkeypatch):
    """A bake's seams on a mesh with shared corners, creases and charts in random order, stitched
    with np.unique's welding over rows and with the column lexsort's: the same maps."""
    from lab import seambench

    tris, size = seambench.grid_of_charts(12, cell=4, pad=2)
    rng = np.random.default_rng(1)
    order = rng.permutation(len(tris.positions))  # triangles in a shuffled order, as a level's are
    tris = Triangles(positions=tris.positions[order], normals=tris.normals[order], uv0=tris.uv0[order],
                     uv1=tris.uv1[order], material=tris.material[order], face_normal=tris.face_normal[order],
                     area=tris.area[order], closed=tris.closed[order])
    w, h = size
    maps = {"sh": rng.random((h, w, 9, 3)).astype(np.float32), "irradiance": rng.random((h, w, 3)).astype(np.float32)}
    system, _ = S.prepare(tris, size)
    now = S.stitch_named(system, maps, {})
    monkeypatch.setattr(S, "row_ids", lambda key: np.unique(key, axis=0, return_inverse=True)[1].reshape(-1))
    old_system, _ = S.prepare(tris, size)
    before = S.stitch_named(old_system, maps, {})
    assert system.points > 0 and np.array_equal(system.idx, old_system.idx) and np.array_equal(system.w, old_system.w)
    for name in maps:
        np.testing.assert_allclose(now[name], before[name], rtol=0, atol=0)
        assert not np.array_equal(now[name], maps[name])
