"""Repack xatlas's charts: the same charts, moved by whole texels (and turned in steps of 90
degrees) into a smaller map, at the same texel density.

Why (docs/atlas.md): xatlas 0.0.11 packs with padding 2 plus its bilinear ring, and its packer
leaves a quarter to a half of the map between the padded charts (the street's 1187 charts in
516 x 515 texels hold 115k texels: 43 % of the map). The bake needs less: chart A's bilinear
lookups read its footprint F_A, the texels whose centres lie within Chebyshev distance < 1 of A,
and the dilation fills F_A from its 8-neighbours, so F_A and F_B must be at least two texels apart
(one empty texel between them: baker/lightmapuv.py's rule). xatlas puts every chart's bounding
box corners on texel centres (measured: within 1e-5 texel), so a chart spanning centres k .. k + e
has the footprint k .. k + e, e + 1 texels per side; boxes of e + 2 texels (the footprint and one
empty texel) packed edge to edge meet the rule.

The boxes go into a skyline (a height per column): tallest first, each at the column and turn
whose top is lowest, for a few map widths around sqrt(sum of box areas); the smallest map wins. A
move by whole texels keeps every texel's share of its chart, so the texel density, the charts'
sub-texel alignment and each chart's texels are those xatlas made; only where they sit changes.
A chart is moved as one piece: every xatlas output vertex belongs to one chart.
"""

from __future__ import annotations

import numba
import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from baker.atlasmesh import AtlasMesh
from baker.lightmapuv import FOOTPRINT_TOL as TOL  # texels: centres this near distance 1 are read with weight < TOL
from baker.lightmapuv import charts

GAP = 1  # empty texels between two charts' footprints (baker/lightmapuv.py: dilate8(F_A) and F_B disjoint)
WIDTHS = (0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.3, 1.4)  # map widths tried, x sqrt(sum of padded box areas)


def charts_of(positions: list[np.ndarray], atlas: list[AtlasMesh]) -> tuple[list[np.ndarray], int]:
    """Per mesh (positions (v, 3) of its source vertices, its AtlasMesh), the chart of each atlas
    vertex (k,) int64, numbered across the meshes; and their count. A chart: triangles joined by
    an edge with the same welded position and UV at both ends (lightmapuv.charts: xatlas joins
    faces whose input vertices are split, e.g. at hard edges, into one chart while their output
    vertices stay apart) or by a shared vertex, so every vertex moves with all its triangles.

    All meshes in one graph (a level's thousands of meshes cost one pass): vertices of mesh i come
    before those of mesh i + 1, and connected_components numbers components by their lowest node,
    so the charts are numbered mesh by mesh, as one mesh at a time would. A mesh with vertices but
    no triangle keeps chart 0 for them (nothing moves them apart)."""
    k = np.array([len(a.uv1) for a in atlas], np.int64)
    first = np.concatenate([[0], np.cumsum(k)[:-1]])
    live = [i for i, a in enumerate(atlas) if k[i] and len(a.indices)]
    out = [np.zeros(int(n), np.int64) for n in k]
    if not live:
        return out, 0
    t = [atlas[i].indices.astype(np.int64) for i in live]
    tri_p = np.concatenate([np.asarray(positions[i], np.float64)[atlas[i].vmap[ti]] for i, ti in zip(live, t, strict=True)])
    tri_uv = np.concatenate([atlas[i].uv1[ti].astype(np.float64) for i, ti in zip(live, t, strict=True)])
    group = np.repeat(np.arange(len(live)), [len(ti) for ti in t])
    tri, c, _ = charts(tri_p, tri_uv, group)
    # graph of all vertices, then the charts: each corner joins its vertex and its chart
    kv = int(k.sum())
    rows = np.concatenate([ti.ravel() + first[i] for i, ti in zip(live, t, strict=True)])
    cols = np.repeat(tri.astype(np.int64) + kv, 3)
    _, lab = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(kv + c, kv + c)),
                                  directed=False)
    # the components of the live meshes' vertices, renumbered 0 .. in the order they first appear
    # (a dead mesh's vertices are components of their own: they take no number)
    live_v = np.concatenate([np.arange(first[i], first[i] + k[i]) for i in live])
    _, ren = np.unique(lab[live_v], return_inverse=True)
    end = 0
    for i in live:
        out[i] = ren[end:end + k[i]].astype(np.int64)
        end += k[i]
    return out, int(ren.max()) + 1


def boxes(x: np.ndarray, label: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Texel-centre coordinates x (k, 2) of the vertices and their chart (k,) -> per chart the
    inclusive integer box (n, 2) lo and hi that holds its footprint (centres within distance
    < 1 - TOL) and the chart itself."""
    lo = np.full((n, 2), np.inf)
    hi = np.full((n, 2), -np.inf)
    np.minimum.at(lo, label, x)
    np.maximum.at(hi, label, x)
    foot_lo = np.floor(lo - 1 + TOL) + 1
    foot_hi = np.ceil(hi + 1 - TOL) - 1
    return (np.minimum(foot_lo, np.floor(lo + TOL)).astype(np.int64),
            np.maximum(foot_hi, np.ceil(hi - TOL)).astype(np.int64))


@numba.njit(cache=True)
def _skyline(sizes, order, width):
    """Place boxes sizes (n, 2) (w, h) in `order` on a skyline `width` columns wide: each at the
    column and turn (as given, or w and h swapped) whose top is lowest, then leftmost.
    -> (n, 2) lower-left corners, (n,) turned, the height used; height -1 when a box is wider
    than the map either way."""
    n = sizes.shape[0]
    sky = np.zeros(width, np.int64)
    pos = np.zeros((n, 2), np.int64)
    turned = np.zeros(n, np.bool_)
    dq = np.zeros(width, np.int64)
    top_all = 0
    for k in range(n):
        i = order[k]
        best_top, best_x, best_y, best_t = -1, 0, 0, False
        for t in range(2):
            w = sizes[i, 0] if t == 0 else sizes[i, 1]
            h = sizes[i, 1] if t == 0 else sizes[i, 0]
            if w > width or (t == 1 and sizes[i, 0] == sizes[i, 1]):
                continue
            # sliding-window maximum of sky over [x, x + w): a monotone deque of column indices
            head, tail = 0, 0
            for c in range(width):
                while tail > head and sky[dq[tail - 1]] <= sky[c]:
                    tail -= 1
                dq[tail] = c
                tail += 1
                if dq[head] <= c - w:
                    head += 1
                if c >= w - 1:
                    y = sky[dq[head]]
                    if best_top < 0 or y + h < best_top:
                        best_top, best_x, best_y, best_t = y + h, c - w + 1, y, t == 1
        if best_top < 0:
            return pos, turned, -1
        w = sizes[i, 1] if best_t else sizes[i, 0]
        for c in range(best_x, best_x + w):
            sky[c] = best_top
        pos[i, 0], pos[i, 1] = best_x, best_y
        turned[i] = best_t
        top_all = max(top_all, best_top)
    return pos, turned, top_all


def pack(sizes: np.ndarray, max_size: int) -> tuple[np.ndarray, np.ndarray, tuple[int, int]] | None:
    """Boxes (n, 2) (w, h) in texels, GAP included on their right and top -> lower-left corners
    (n, 2), turned (n,) and the map (W, H) (the last GAP column and row dropped) of the smallest
    map over WIDTHS; None when none fits in max_size x max_size."""
    sizes = np.ascontiguousarray(sizes, np.int64)
    order = np.lexsort((-sizes.max(1), -sizes.min(1)))  # tallest (shorter side) first, then longer
    side = np.sqrt(float((sizes[:, 0] * sizes[:, 1]).sum()))
    best = None
    for f in WIDTHS:
        width = int(min(max_size + GAP, max(int(sizes.min(1).max()), int(np.ceil(f * side)))))
        pos, turned, top = _skyline(sizes, order, width)
        if top < 0:
            continue
        wh = np.where(turned[:, None], sizes[:, ::-1], sizes)
        w, h = int((pos[:, 0] + wh[:, 0]).max()) - GAP, int(top) - GAP
        if max(w, h) <= max_size and (best is None or w * h < best[2][0] * best[2][1]):
            best = (pos, turned, (w, h))
    return best


def repack(positions: list[np.ndarray], atlas: list[AtlasMesh], size: tuple[int, int],
           max_size: int) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """xatlas's atlas (per mesh its source positions (v, 3) and AtlasMesh, uv1 in [0, 1] of a
    (W, H) map) -> the same charts in the smallest map the skyline finds (module doc), or the
    atlas as it was where that is not smaller."""
    labels, n = charts_of(positions, atlas)
    if n == 0:
        return atlas, size
    scale = np.asarray(size, np.float64)
    xs = [a.uv1.astype(np.float64) * scale - 0.5 for a in atlas]
    x, label = np.concatenate(xs), np.concatenate(labels)
    lo, hi = boxes(x, label, n)
    packed = pack(hi - lo + 1 + GAP, max_size)
    if packed is None:
        return atlas, size
    pos, turned, new = packed
    if new[0] * new[1] >= size[0] * size[1]:
        return atlas, size
    out = []
    for a, xa, la in zip(atlas, xs, labels, strict=True):
        local = xa - lo[la]  # in the chart's box: 0 .. box size - 1 (plus the sub-texel offsets)
        h = (hi - lo)[la, 1]
        t = turned[la]
        # a quarter turn about the box: (u, v) -> (h - v, u), the box's texel centres onto its turned box's
        moved = np.where(t[:, None], np.column_stack([h - local[:, 1], local[:, 0]]), local) + pos[la]
        out.append(AtlasMesh(a.vmap, a.indices, ((moved + 0.5) / np.asarray(new, np.float64)).astype(np.float32),
                             a.source, a.reason))
    return out, new
