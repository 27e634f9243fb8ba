"""Artists' lightmap UVs (glTF TEXCOORD_1): is a layout usable as the lightmap at a resolution?

A layout is checked in its own texel grid of size (W, H): x = uv (W, H) - 0.5 puts texel centres
at integers (baker/texels.py's convention). It is valid when

* every UV is finite and every triangle with area in the world has area in UV (not degenerate);
* it lies inside [0, 1] with a half-texel margin: every x in [0, W - 1] (centres of the border
  texels), so no bilinear lookup clamps at the map's edge;
* no two triangles overlap: no fold (two triangles sharing a UV edge on the same side of it,
  exact) and no point of a 2x supersampled texel-centre grid strictly inside two triangles;
* its charts (UV islands: triangles joined by edges that share both position and UV) leave room
  for the bake's bilinear padding. Chart A's bilinear lookups read the texels whose centres lie
  within Chebyshev distance < 1 of A (its footprint F_A; a centre within FOOTPRINT_TOL of distance 1
  is read with a weight under FOOTPRINT_TOL and left out); the bake's dilation (baker/post.py)
  then fills each footprint texel from its 8 neighbours. So no footprint texel of one chart may
  be the 8-neighbour of another chart's footprint: dilate8(F_A) and F_B are disjoint. dilate8(F_A)
  is exactly the texels within Chebyshev distance < 2 of A. Depending on how the charts sit on
  the texel grid this needs a gap of 2 to 3 texels between charts (over 3 always suffices,
  under 2 never does; exactly 2 where both charts' edges sit on texel centres, as xatlas's do);
  xatlas's packing with padding 2 and bilinear on leaves that, and so does baker/atlaspack.py's
  repacking, with one empty texel between footprints (tests/test_lightmap_uv.py, tests/test_atlaspack.py).

The footprint and the sample grid are rasterised over each triangle's bounding box with exact
separating-axis and edge-function tests (numba loops into dense maps of the layout's size).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from baker.solids import WELD, row_ids  # WELD: metres, positions this close are one vertex

UV_QUANTUM = 2.0**-22  # UV units: corners this close are one UV vertex (float32 has 24 bits)
MARGIN_TOL = 1e-3  # texels: slack of the half-texel margin test (float32 UVs written by hand)
DEGENERATE = 1e-3  # a triangle whose UV area is below this fraction of its world-area share is degenerate
RES_TOL = 1e-3  # texels: a resolution this close above an integer is that integer (float32 UV areas)
SUPERSAMPLE = 2  # overlap samples per texel along each axis
SAMPLE_EPS = 1e-7  # texels: samples this close to an edge count as outside (shared edges are not overlaps)
# texels: a centre within this of Chebyshev distance 1 of a chart is outside its footprint. Bilinear
# reads it with weight 1 - d < FOOTPRINT_TOL, and float32 UVs put charts whose edges sit exactly on
# texel centres (xatlas's, baker/atlaspack.py's) up to 1e-5 texel either side of them
FOOTPRINT_TOL = 1e-3


@dataclass
class Verdict:
    """The check of one layout: ok, or the reason in a few words (no mesh name: the caller adds it).

    size (W, H) the texel grid it was checked at; charts the number of UV islands; texels the
    texels their footprints cover (what the layout occupies at that resolution)."""

    ok: bool
    reason: str
    size: tuple[int, int]
    charts: int = 0
    texels: int = 0


def triangle_areas(positions: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners (T, 3, 3) world and (T, 3, 2) UV -> world areas (T,) and signed UV areas (T,)."""
    p = positions.astype(np.float64)
    world = 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1)
    return world, _signed_area(uv.astype(np.float64))


def _signed_area(x: np.ndarray) -> np.ndarray:
    a, b = x[:, 1] - x[:, 0], x[:, 2] - x[:, 0]
    return 0.5 * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])


def resolution(positions: np.ndarray, uv: np.ndarray, texel_density: float) -> int:
    """Texels per side of the square lightmap at which the layout's mean density is texel_density
    texels per metre: density sqrt(world area / UV area); 0 when the UV area is zero or not finite."""
    world, signed = triangle_areas(positions, uv)
    area = float(np.abs(signed).sum())
    if not np.isfinite(area) or area <= 0:
        return 0
    return max(1, int(np.ceil(texel_density * np.sqrt(world.sum() / area) - RES_TOL)))


def charts(positions: np.ndarray, uv: np.ndarray, group: np.ndarray | None = None,
           ) -> tuple[np.ndarray, int, tuple[np.ndarray, ...]]:
    """UV islands of triangles (T, 3, 3) world, (T, 3, 2) UV: triangles joined through edges whose
    two ends are the same welded position and the same UV (and, given group (T,) int, the same
    group: several meshes' charts at once, none joined across two meshes).

    Returns the chart of each triangle (T,), the number of charts, and the interior edges as
    (triangle a, triangle b, corner ids (k, 2) of the edge in a, corner of a off the edge,
    corner of b off the edge)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    t = len(positions)
    pk = np.round(positions.reshape(-1, 3).astype(np.float64) / WELD).astype(np.int64)
    uk = np.round(uv.reshape(-1, 2).astype(np.float64) / UV_QUANTUM).astype(np.int64)
    keys = [pk, uk] if group is None else [np.repeat(np.asarray(group, np.int64), 3)[:, None], pk, uk]
    vid = row_ids(np.concatenate(keys, 1)).reshape(t, 3)
    ci = np.array([[0, 1], [1, 2], [2, 0]])
    off = np.array([2, 0, 1])  # the corner opposite each edge
    e_tri = np.repeat(np.arange(t), 3)
    e_c = np.tile(ci, (t, 1))
    e_off = np.tile(off, t)
    ends = np.sort(vid[e_tri[:, None], e_c], 1)
    keep = ends[:, 0] != ends[:, 1]
    e_tri, e_c, e_off, ends = e_tri[keep], e_c[keep], e_off[keep], ends[keep]
    order = np.lexsort((ends[:, 1], ends[:, 0]))
    se = ends[order]
    same = np.all(se[1:] == se[:-1], axis=1)  # consecutive edges with the same UV-and-position ends
    a, b = order[:-1][same], order[1:][same]
    graph = coo_matrix((np.ones(len(a)), (e_tri[a], e_tri[b])), shape=(t, t))
    n, label = connected_components(graph, directed=False)
    return label.astype(np.int32), int(n), (e_tri[a], e_tri[b], e_c[a], e_off[a], e_off[b])


@numba.njit(cache=True)
def _cover(y, gw, gh, eps, count):
    """Count, per sample of a (gh, gw) grid (samples at integer coordinates), the triangles y
    (T, 3, 2) (counter-clockwise) that hold it strictly inside -> (samples in >= 2, in >= 1)."""
    twice = 0
    once = 0
    for t in range(y.shape[0]):
        x0, y0, x1, y1, x2, y2 = y[t, 0, 0], y[t, 0, 1], y[t, 1, 0], y[t, 1, 1], y[t, 2, 0], y[t, 2, 1]
        lx = max(0, int(np.floor(min(x0, x1, x2))) + 1)
        hx = min(gw - 1, int(np.ceil(max(x0, x1, x2))) - 1)
        ly = max(0, int(np.floor(min(y0, y1, y2))) + 1)
        hy = min(gh - 1, int(np.ceil(max(y0, y1, y2))) - 1)
        e0 = eps * np.hypot(x1 - x0, y1 - y0)
        e1 = eps * np.hypot(x2 - x1, y2 - y1)
        e2 = eps * np.hypot(x0 - x2, y0 - y2)
        for j in range(ly, hy + 1):
            for i in range(lx, hx + 1):
                if ((x1 - x0) * (j - y0) - (y1 - y0) * (i - x0) > e0
                        and (x2 - x1) * (j - y1) - (y2 - y1) * (i - x1) > e1
                        and (x0 - x2) * (j - y2) - (y0 - y2) * (i - x2) > e2):
                    k = j * gw + i
                    c = count[k]
                    if c == 0:
                        once += 1
                    elif c == 1:
                        twice += 1
                    if c < 2:
                        count[k] = c + 1
    return twice, once


@numba.njit(cache=True)
def _footprint(x, label, w, h, fmap, reach):
    """Mark in fmap (h * w int32, zero) chart + 1 of every texel centre within Chebyshev distance
    < reach (1 - FOOTPRINT_TOL) of each triangle x (T, 3, 2), -1 where two charts' footprints meet.
    The triangle meets the open square of half-width reach around the centre (separating axes:
    the two box axes, by the loop's range, and the three edge normals); centres off the map clamp
    to its border (CLAMP_TO_EDGE)."""
    for t in range(x.shape[0]):
        lx = int(np.floor(min(x[t, 0, 0], x[t, 1, 0], x[t, 2, 0]) - reach)) + 1
        hx = int(np.ceil(max(x[t, 0, 0], x[t, 1, 0], x[t, 2, 0]) + reach)) - 1
        ly = int(np.floor(min(x[t, 0, 1], x[t, 1, 1], x[t, 2, 1]) - reach)) + 1
        hy = int(np.ceil(max(x[t, 0, 1], x[t, 1, 1], x[t, 2, 1]) + reach)) - 1
        v = label[t] + 1
        for j in range(ly, hy + 1):
            for i in range(lx, hx + 1):
                hit = True
                for a in range(3):
                    b = (a + 1) % 3
                    m = (a + 2) % 3
                    nx = x[t, a, 1] - x[t, b, 1]
                    ny = x[t, b, 0] - x[t, a, 0]
                    sa = nx * x[t, a, 0] + ny * x[t, a, 1]
                    sm = nx * x[t, m, 0] + ny * x[t, m, 1]
                    sc = nx * i + ny * j
                    r = reach * (abs(nx) + abs(ny))
                    if not (min(sa, sm) < sc + r and max(sa, sm) > sc - r):
                        hit = False
                        break
                if hit:
                    k = min(max(j, 0), h - 1) * w + min(max(i, 0), w - 1)
                    if fmap[k] == 0:
                        fmap[k] = v
                    elif fmap[k] != v:
                        fmap[k] = -1


@numba.njit(cache=True)
def _clashes(fmap, w, h):
    """Footprint texels (fmap (h * w) from _footprint) read by two charts or 8-neighbours of
    another chart's footprint -> how many."""
    bad = 0
    for j in range(h):
        for i in range(w):
            v = fmap[j * w + i]
            if v == 0:
                continue
            if v < 0:
                bad += 1
                continue
            for dj in range(-1, 2):
                for di in range(-1, 2):
                    jj, ii = j + dj, i + di
                    if 0 <= jj < h and 0 <= ii < w:
                        u = fmap[jj * w + ii]
                        if u != 0 and u != v:
                            bad += 1
                            break
                else:
                    continue
                break
    return bad


def footprint_map(x: np.ndarray, label: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """(H, W) int32: chart + 1 of every texel the bilinear lookups of x (T, 3, 2) texel
    coordinates read (with a weight over FOOTPRINT_TOL), -1 where two charts read it, 0 elsewhere."""
    w, h = size
    fmap = np.zeros(h * w, np.int32)
    _footprint(np.ascontiguousarray(x, np.float64), np.ascontiguousarray(label, np.int32), w, h, fmap,
               1.0 - FOOTPRINT_TOL)
    return fmap.reshape(h, w)


def covered_twice(x: np.ndarray, size: tuple[int, int], supersample: int = SUPERSAMPLE) -> tuple[int, int]:
    """Samples on a supersample x supersample grid per texel that lie strictly inside two or more
    triangles (x (T, 3, 2) texel coordinates) -> (such samples, samples inside any triangle)."""
    s = supersample
    y = (x.astype(np.float64) + 0.5) * s - 0.5  # the sample grid's own coordinates: samples at integers
    y = np.where((_signed_area(y) < 0)[:, None, None], y[:, ::-1], y)  # counter-clockwise
    count = np.zeros(size[0] * s * size[1] * s, np.uint8)
    return _cover(np.ascontiguousarray(y), size[0] * s, size[1] * s, SAMPLE_EPS * s, count)


def check(positions: np.ndarray, uv: np.ndarray, size: tuple[int, int], texel_density: float) -> Verdict:
    """Is the layout uv (T, 3, 2) of triangles positions (T, 3, 3) valid at size (W, H)? (module doc)"""
    w, h = int(size[0]), int(size[1])
    if len(uv) == 0:
        return Verdict(False, "no triangles", (w, h))
    if not np.all(np.isfinite(uv)):
        return Verdict(False, f"{int((~np.isfinite(uv)).any(axis=(1, 2)).sum())} triangles with NaN or infinite UVs", (w, h))
    if w < 1 or h < 1:
        return Verdict(False, "zero UV area", (w, h))
    x = uv.astype(np.float64) * np.array([w, h]) - 0.5
    lo, hi = x.reshape(-1, 2).min(0), x.reshape(-1, 2).max(0)
    if np.any(lo < -MARGIN_TOL) or np.any(hi > np.array([w, h]) - 1 + MARGIN_TOL):
        u0, v0 = (lo + 0.5) / [w, h]
        u1, v1 = (hi + 0.5) / [w, h]
        return Verdict(False, f"outside [0, 1] with a half-texel margin at {w}x{h} "
                              f"(u in [{u0:.4g}, {u1:.4g}], v in [{v0:.4g}, {v1:.4g}])", (w, h))
    world, _ = triangle_areas(positions, uv)
    tex_area = np.abs(_signed_area(x))
    expect = world * texel_density**2  # texels each triangle would get at the mean density
    degenerate = (world > 0) & (tex_area < DEGENERATE * expect)
    if degenerate.any():
        return Verdict(False, f"{int(degenerate.sum())} of {len(x)} triangles degenerate in UV "
                              f"(area < {DEGENERATE:g} of their share at {w}x{h})", (w, h))
    label, n, (ta, tb, ce, oa, ob) = charts(positions, uv)
    # fold: the two triangles of an interior UV edge lie on the same side of it
    p0, p1 = x[ta, ce[:, 0]], x[ta, ce[:, 1]]
    e = p1 - p0
    qa, qb = x[ta, oa] - p0, x[tb, ob] - p0
    sa = e[:, 0] * qa[:, 1] - e[:, 1] * qa[:, 0]
    sb = e[:, 0] * qb[:, 1] - e[:, 1] * qb[:, 0]
    folds = int(np.count_nonzero(sa * sb > 0))
    if folds:
        return Verdict(False, f"overlapping: {folds} UV edges folded over", (w, h), n)
    twice, inside = covered_twice(x, (w, h))
    if twice:
        return Verdict(False, f"overlapping: {twice / max(inside, 1):.2%} of its UV samples lie in two triangles "
                              f"at {w}x{h}", (w, h), n)
    fmap = footprint_map(x, label, (w, h))
    texels = int(np.count_nonzero(fmap))
    bad = int(_clashes(fmap.ravel(), w, h)) if n > 1 else 0
    if bad:
        return Verdict(False, f"charts closer than bilinear padding needs at {w}x{h} "
                              f"({bad} texels read by or next to two charts)", (w, h), n, texels)
    return Verdict(True, "", (w, h), n, texels)
