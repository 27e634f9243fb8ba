"""Lightmap texels: rasterise every triangle in lightmap space into sample points.

A texel is claimed by the triangle nearest to its centre (distance 0 when the centre is inside).
Texels that a triangle only partly covers still get a sample: the closest point of the triangle
to the texel centre, so lightmap edges are baked where bilinear lookups will read them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baker.geometry import Triangles

COVER_RADIUS = 0.7072  # texels: a texel square overlaps a triangle within sqrt(2)/2 of its centre


@dataclass
class Texels:
    """N sample points. index (N,) int64 flat texel index j * W + i; position, normal (shading),
    face_normal (N, 3) f32; triangle (N,) int32; inside (N,) bool (the centre lies in the triangle)."""

    index: np.ndarray
    position: np.ndarray
    normal: np.ndarray
    face_normal: np.ndarray
    triangle: np.ndarray
    inside: np.ndarray
    size: tuple[int, int]

    def __len__(self) -> int:
        return len(self.index)


def _closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """2D closest point on triangles (a, b, c) (n, 2) to points p (n, 2).

    Returns barycentrics (n, 3) of the closest point and its distance (n,). Degenerate
    (zero-area) triangles fall back to their nearest edge.
    """
    def seg(p, a, b):
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-20), 0, 1)
        q = a + t[:, None] * ab
        return t, np.linalg.norm(p - q, axis=1)

    v0, v1, v2 = b - a, c - a, p - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    ok = np.abs(den) > 1e-12
    safe = np.where(ok, den, 1.0)
    w1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / safe
    w2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / safe
    w0 = 1 - w1 - w2
    inside = ok & (w0 >= 0) & (w1 >= 0) & (w2 >= 0)
    t_ab, d_ab = seg(p, a, b)
    t_bc, d_bc = seg(p, b, c)
    t_ca, d_ca = seg(p, c, a)
    d = np.stack([d_ab, d_bc, d_ca], 1)
    k = np.argmin(d, 1)
    bary = np.zeros((len(p), 3))
    r = np.arange(len(p))
    edge_bary = np.stack([
        np.stack([1 - t_ab, t_ab, np.zeros_like(t_ab)], 1),
        np.stack([np.zeros_like(t_bc), 1 - t_bc, t_bc], 1),
        np.stack([t_ca, np.zeros_like(t_ca), 1 - t_ca], 1),
    ], 1)
    bary[:] = edge_bary[r, k]
    bary[inside] = np.stack([w0, w1, w2], 1)[inside]
    dist = np.where(inside, 0.0, d[r, k])
    return bary, dist


def rasterize(tris: Triangles, size: tuple[int, int], inset: float = 0.0) -> Texels:
    """Sample points for every texel that some triangle covers at least partly.

    A texel only partly covered gets the closest point of its triangle, which lies on an edge;
    where that edge meets other geometry (two walls in a corner) half its rays would pass behind
    the other surface, so such points move `inset` metres towards the triangle's centroid.
    """
    w, h = size
    uv = tris.uv1.astype(np.float64) * np.array([w, h]) - 0.5  # texel centres at integers
    lo = np.ceil(uv.min(1) - 0.5 - 1e-9).astype(np.int64)
    hi = np.floor(uv.max(1) + 0.5 + 1e-9).astype(np.int64)
    lo = np.clip(lo, 0, [w - 1, h - 1])
    hi = np.clip(hi, 0, [w - 1, h - 1])
    nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
    counts = nx * ny
    tri = np.repeat(np.arange(len(tris)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    ix = lo[tri, 0] + local % nx[tri]
    iy = lo[tri, 1] + local // nx[tri]
    centre = np.stack([ix, iy], 1).astype(np.float64)
    bary, dist = _closest_on_triangles(centre, uv[tri, 0], uv[tri, 1], uv[tri, 2])
    keep = dist < COVER_RADIUS
    tri, ix, iy, bary, dist = tri[keep], ix[keep], iy[keep], bary[keep], dist[keep]
    flat = iy * w + ix
    # nearest triangle wins; ties go to the lower triangle index (stable lexsort)
    order = np.lexsort((tri, dist, flat))
    first = np.ones(len(order), bool)
    first[1:] = flat[order][1:] != flat[order][:-1]
    sel = order[first]
    tri, bary, flat, dist = tri[sel], bary[sel], flat[sel], dist[sel]
    pos = np.einsum("nk,nkc->nc", bary, tris.positions[tri])
    edge = dist > 0
    if inset > 0 and edge.any():
        to_c = tris.positions[tri[edge]].mean(1) - pos[edge]
        length = np.linalg.norm(to_c, axis=1, keepdims=True)
        pos[edge] += to_c * np.minimum(0.5, inset / np.maximum(length, 1e-12))
    nrm = np.einsum("nk,nkc->nc", bary, tris.normals[tri])
    fn = tris.face_normal[tri]
    bad = np.linalg.norm(nrm, axis=1) < 1e-6
    nrm[bad] = fn[bad]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    return Texels(
        index=flat, position=pos.astype(np.float32), normal=nrm.astype(np.float32),
        face_normal=fn.astype(np.float32), triangle=tri.astype(np.int32), inside=dist == 0, size=size,
    )
