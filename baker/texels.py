"""Lightmap texels: rasterise every triangle in lightmap space into sample points.

A texel is claimed by the triangle nearest to its centre (distance 0 when the centre is inside).
Texels that a triangle only partly covers still get a sample: the closest point of the triangle
to the texel centre, so lightmap edges are baked where bilinear lookups will read them.

Open geometry (docs/gltf.md): real levels are one-sided quads, walls stood on a floor that runs
under them, ceilings that overhang, walls that run past each other at corners. A texel whose
sample lies just behind such a wall (the floor's strip under and outside it, the end of a wall
past a corner) would bake the outside's light, and the bilinear lookups and the gather filter of
the texels beside it, inside, would read it. `push_out` moves every sample that sees the back of
a one-sided surface within PUSH_RADIUS texels, along its own surface's plane, to just in front of
that surface (Godot's lightmapper and ands/lightmapper treat such texels the same way: the light
a texel holds is the light of the side its neighbours are on). The outside strip then holds the
inside's light: it is seen from outside only where the wall's back is seen, which the viewer
culls, and it is at most PUSH_RADIUS texels wide. Bounce rays still see the outside's light
there: a hit behind a pushed texel's wall reads its donor, the nearest unpushed texel on that
side (kernels.shade_gather); without that, a window looking onto the sunlit ground at the wall's
foot read 5% dark on the ceiling beside it. `filter_labels` keeps the gather filter from
blurring across the pushed band, and push_out's clearance tells integrate which texels' sun
footprints may reach a surface.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baker.geometry import Triangles

COVER_RADIUS = 0.7072  # texels: a texel square overlaps a triangle within sqrt(2)/2 of its centre
PUSH_RADIUS = 1.5  # texels: samples this close to the back of a one-sided surface move in front of it
PUSH_DIRECTIONS = 16  # probe rays per sample: 8 in its plane, 8 tilted PUSH_TILT_DEG off it
PUSH_TILT_DEG = 20.0  # degrees above the plane of the tilted probe rays
PUSH_ROUNDS = 3  # a sample behind two walls (an outside corner) crosses one per round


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
    pushed: np.ndarray | None = None  # (N,) bool: moved in front of a one-sided surface (push_out)
    # for bounce rays that land behind the wall, on the pushed texel's own side (push_out):
    # wall (N, 4) f32 the plane a . p = b (a its unit normal, towards its front) of the first wall crossed,
    # donor (N,) int64 flat lightmap index of an unpushed texel on that side (-1: none)
    wall: np.ndarray | None = None
    donor: np.ndarray | None = None
    # (N,) f32 metres along the sample's plane to the nearest surface its push_out rays saw (inf:
    # none within PUSH_RADIUS texels; None: not probed): a texel footprint inside it is clear
    clearance: np.ndarray | None = None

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


def texel_world_size(tris: Triangles, size: tuple[int, int]) -> np.ndarray:
    """(T,) metres per lightmap texel on each triangle: sqrt(world area / lightmap area in texels)."""
    w, h = size
    d = (tris.uv1[:, 1:] - tris.uv1[:, :1]).astype(np.float64) * [w, h]
    uv_area = 0.5 * np.abs(d[:, 0, 0] * d[:, 1, 1] - d[:, 0, 1] * d[:, 1, 0])
    return np.sqrt(tris.area.astype(np.float64) / np.maximum(uv_area, 1e-12)).astype(np.float32)


def _plane_directions(normal: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(n, PUSH_DIRECTIONS, 3) unit directions: half of them evenly round each normal's plane
    (turned by a random angle per sample), half tilted PUSH_TILT_DEG towards the normal."""
    from baker.sampling import frame

    t, b = frame(normal.astype(np.float64))
    k = PUSH_DIRECTIONS // 2
    phi = rng.random(len(normal))[:, None] * 2 * np.pi + np.arange(k)[None] * (2 * np.pi / k)
    ring = np.cos(phi)[..., None] * t[:, None] + np.sin(phi)[..., None] * b[:, None]  # (n, k, 3)
    tilt = np.radians(PUSH_TILT_DEG)
    up = ring * np.cos(tilt) + normal[:, None].astype(np.float64) * np.sin(tilt)
    return np.concatenate([ring, up], 1)


def push_out(tracer, tris: Triangles, texels: Texels, eps: float, texel_size: np.ndarray, one_sided: np.ndarray,
             seed: int = 0) -> Texels:
    """Move the samples that lie behind one-sided surfaces in front of them (module docstring).

    tracer: baker.tracer.Tracer of tris; eps the bake's ray offset (m); texel_size (T,) metres per
    texel of each triangle (texel_world_size); one_sided (T,) bool: triangles whose back is not a
    surface (glTF doubleSided false). Each round casts PUSH_DIRECTIONS rays from every sample
    (offset eps along its face normal, started 2 eps behind it so that a wall through the sample
    counts) up to PUSH_RADIUS texels along its plane; the nearest hit on
    a one-sided back face moves the sample along the ray's in-plane direction to 4 eps past it.
    Returns a copy with the new positions, `pushed`, `clearance`, and for each pushed sample the wall it first
    crossed and a donor: bounce rays that hit the lightmap behind that wall read the donor's
    light instead of the pushed texel's (kernels.shade_gather), so the outside strip still sends
    the outside's light on (a window looks out onto the sunlit ground right at the wall's foot).
    The texel's original position is texels.position, the returned one the pushed one."""
    rng = np.random.default_rng([seed, 7])
    pos = texels.position.astype(np.float64).copy()
    fn = texels.face_normal.astype(np.float64)
    radius = PUSH_RADIUS * texel_size[texels.triangle].astype(np.float64)
    pushed = np.zeros(len(texels), bool)
    wall = np.zeros((len(texels), 4))
    clearance = np.full(len(texels), np.inf)
    todo = np.arange(len(texels))
    for _ in range(PUSH_ROUNDS):
        if len(todo) == 0:
            break
        n, k = len(todo), PUSH_DIRECTIONS
        dirs = _plane_directions(fn[todo], rng)  # (n, k, 3)
        along = np.sqrt(np.maximum(1 - np.einsum("nkc,nc->nk", dirs, fn[todo]) ** 2, 1e-12))  # in-plane length
        reach = radius[todo][:, None] / along  # ray length whose in-plane part is the radius
        # each ray starts 2 eps behind the sample, so that a wall through the sample itself is seen
        flat = dirs.reshape(-1, 3)
        o = np.repeat(pos[todo] + fn[todo] * eps, k, 0) - flat * (2 * eps)
        hits = tracer.intersect(o, flat)
        prim = np.where(hits["geomID"] >= 0, hits["primID"], -1)
        t = np.where(prim >= 0, hits["tfar"] - 2 * eps, np.inf).reshape(n, k)
        clearance[todo] = (np.maximum(t, 0) * along).min(1)  # to any surface, from where the sample now is
        p = np.maximum(prim, 0)
        back = (prim >= 0) & one_sided[p] & (np.einsum("mc,mc->m", tris.face_normal[p], flat) > 0)
        t = np.where(back.reshape(n, k) & (t < reach), np.maximum(t, 0), np.inf)
        plane = t * along  # in-plane distance to a back face
        best = np.argmin(plane, 1)
        rows = np.arange(n)
        dist = plane[rows, best]
        hit = np.isfinite(dist)
        if not hit.any():
            break
        sel = todo[hit]
        d = dirs[np.nonzero(hit)[0], best[hit]]
        d_plane = d - np.einsum("nc,nc->n", d, fn[sel])[:, None] * fn[sel]
        d_plane /= np.linalg.norm(d_plane, axis=1, keepdims=True)
        first = ~pushed[sel]
        if first.any():  # the wall crossed first: its plane, its normal towards its front
            f = sel[first]
            wn = tris.face_normal[p.reshape(n, k)[rows, best][hit][first]].astype(np.float64)
            at = pos[f] + fn[f] * eps + d[first] * t[rows, best][hit][first][:, None]
            wall[f, :3] = wn
            wall[f, 3] = np.einsum("nc,nc->n", wn, at)
        pos[sel] += d_plane * (dist[hit] + 4 * eps)[:, None]
        pushed[sel] = True
        todo = sel
    donor = _donors(texels, pushed, wall, radius, eps)
    return Texels(index=texels.index, position=pos.astype(np.float32), normal=texels.normal,
                  face_normal=texels.face_normal, triangle=texels.triangle, inside=texels.inside,
                  size=texels.size, pushed=pushed, wall=wall.astype(np.float32), donor=donor,
                  clearance=clearance.astype(np.float32))


DONOR_CANDIDATES = 16  # nearest unpushed samples looked at for a pushed sample's donor


def _donors(texels: Texels, pushed: np.ndarray, wall: np.ndarray, radius: np.ndarray, eps: float) -> np.ndarray:
    """(N,) flat lightmap index of each pushed sample's donor: the unpushed sample nearest to its
    original position that lies in its plane, on the original side of the wall and within
    2 PUSH_RADIUS texels (-1: none, and everywhere for unpushed samples)."""
    from scipy.spatial import cKDTree

    donor = np.full(len(texels), -1, np.int64)
    ids = np.nonzero(pushed)[0]
    rest = np.nonzero(~pushed)[0]
    if len(ids) == 0 or len(rest) == 0:
        return donor
    orig = texels.position[ids].astype(np.float64)
    tree = cKDTree(texels.position[rest].astype(np.float64))
    k = min(DONOR_CANDIDATES, len(rest))
    dist, cand = tree.query(orig, k=k)
    dist, cand = dist.reshape(len(ids), k), rest[cand.reshape(len(ids), k)]
    q = texels.position[cand].astype(np.float64)  # (P, k, 3)
    fn = texels.face_normal[ids].astype(np.float64)
    coplanar = (np.einsum("pkc,pc->pk", texels.face_normal[cand].astype(np.float64), fn) > 0.999) & (
        np.abs(np.einsum("pkc,pc->pk", q - orig[:, None], fn)) < 4 * eps)
    behind = np.einsum("pkc,pc->pk", q, wall[ids, :3]) < wall[ids, 3:4]
    ok = coplanar & behind & (dist < 2 * radius[ids][:, None])
    first = np.argmax(ok, 1)
    has = ok[np.arange(len(ids)), first]
    donor[ids[has]] = texels.index[cand[np.arange(len(ids)), first][has]]
    return donor


def push_out_of_walls(tris: Triangles, texels: Texels, eps: float, seed: int = 0, threads: int = 1) -> Texels:
    """push_out with a tracer of its own (the bake's workers build theirs after the fork), its rays
    on `threads` threads (the result is the same)."""
    if not tris.one_sided.any():
        return texels
    tracer = tris.tracer(threads)
    return push_out(tracer, tris, texels, eps, texel_world_size(tris, texels.size), tris.one_sided, seed)


def filter_labels(texels: Texels, size: tuple[int, int]) -> np.ndarray:
    """(H, W) int32 the regions the lightmap filters may blur within (0 = no texel): the charts,
    cut where push_out moved samples. The pushed band holds the light of the wall's front side and
    the texels beyond it the back side's: each is its own region, so the filters (a few texels
    wide, wider than the band) do not carry the outside's light across the wall."""
    from baker.post import chart_labels, to_map

    covered = to_map(np.ones(len(texels), bool), texels.index, size).astype(bool)
    if texels.pushed is None or not texels.pushed.any():
        return chart_labels(covered)
    pushed = to_map(texels.pushed, texels.index, size).astype(bool)
    rest = chart_labels(covered & ~pushed)
    band = chart_labels(pushed)
    return np.where(pushed, band + rest.max(), rest).astype(np.int32)
