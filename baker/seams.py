"""Lightmap seam stitching (the talk's §3; docs/design.md §3.5): least-squares repair of UV seams.

A mesh edge whose two triangles put it at different places in the lightmap is a seam: bilinear
lookups on the two sides read different texels, and the lighting jumps along it. Where the
shading is continuous across the edge (the shading normals of both sides agree at both ends:
coplanar triangles and smooth curved surfaces), we want the two bilinear samples equal:

    for every stitch point p on a seam:  w (bilinear_A(p) - bilinear_B(p)) = 0   (seam rows S)
    for every texel t the seams touch:   lambda (x_t - x0_t) = 0                 (data rows)

which is one sparse least-squares problem per channel with the same matrix. Its normal equations
(S^T S + lambda^2 I) x = lambda^2 x0 are symmetric positive definite for lambda > 0. We solve them
by conjugate gradients, matrix-free (S^T S is applied from S's rows, never formed), for the change
d = x - x0 from d = 0, every channel of every map in one block. Why not a factorisation (measured
on the 512^2 map full of seams, docs/seams.md): the seams of a map form a 2-D web, so a Cholesky
factor fills in like a 2-D grid (time ~ k^1.5: SuperLU 1.5 s, CHOLMOD 0.6-1.3 s to factor), while
lambda bounds the condition number independently of the map (kappa <= 1 + ||S||^2 / lambda^2), and
CG needs 23-24 iterations at every size measured, 3k to 460k unknowns: time and memory grow
linearly with the seam texels. CG stops at 1e-5 of the initial residual per channel: 1e-5..3e-4
from the exact solution, below the half-float rounding of the stored maps. Only texels inside some
footprint are unknowns. Texel values are values, never holes: a black texel is a black texel.

Bilinear footprints use exact texel-centre math: x = u W - 0.5, x0 = floor(x) (ands/seamoptimizer's
bug report #3 was a round() here), clamped to the map like GL's CLAMP_TO_EDGE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from baker.color import luminance
from baker.geometry import Triangles
from baker.solids import WELD, row_ids  # WELD: metres, positions this close are one vertex

UV_SAME = 1e-3  # texels: endpoints this close in the lightmap are the same place (not a seam)
SMOOTH_COS = 0.99  # shading normals of the two sides this aligned at both ends: continuous shading
DEFAULT_DENSITY = 4.0  # stitch points per texel of seam length (measured: docs/seams.md)
DEFAULT_LAMBDA = 0.1  # weight of "stay near the baked value" against the seam rows (w = 1)


@dataclass
class Seams:
    """k seam edges, each with its two sides' lightmap UVs at the two endpoints.

    uv_a, uv_b (k, 2, 2) float64 [endpoint, (u, v)]; length_texels (k,) the longer side's length
    in texels; crease (k,) bool edges in different UV places whose shading is not continuous
    (found, not stitched); positions (k, 2, 3) the endpoints in world space (the seam view)."""

    uv_a: np.ndarray
    uv_b: np.ndarray
    length_texels: np.ndarray
    crease: np.ndarray
    positions: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.uv_a)


def find_seams(tris: Triangles, size: tuple[int, int]) -> Seams:
    """Every edge shared by exactly two triangles (welded positions, across meshes/primitives)
    whose sides differ in lightmap UV at an endpoint."""
    w, h = size
    t = len(tris)
    if t == 0:
        return _empty()
    pos = tris.positions.reshape(-1, 3).astype(np.float64)
    key = np.round(pos / WELD).astype(np.int64)
    if tris.back is not None:  # the two sides of a split double-sided mesh (baker/sides.py) are never welded
        key = np.concatenate([key, np.repeat(tris.back, 3)[:, None].astype(np.int64)], 1)
    vid = row_ids(key).reshape(t, 3)
    corner = np.array([[0, 1], [1, 2], [2, 0]])
    e_tri = np.repeat(np.arange(t), 3)
    e_c = np.tile(corner, (t, 1))  # (3t, 2) corner indices of each edge
    ends = vid[e_tri[:, None], e_c]  # (3t, 2) welded vertex ids
    keep = ends[:, 0] != ends[:, 1]  # zero-length edges carry no seam
    e_tri, e_c, ends = e_tri[keep], e_c[keep], ends[keep]
    key = np.sort(ends, 1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    ks = key[order]
    start = np.ones(len(ks), bool)
    start[1:] = np.any(ks[1:] != ks[:-1], axis=1)
    group = np.cumsum(start) - 1
    count = np.bincount(group)
    pair = count[group] == 2
    first = order[start & pair]
    second = order[np.flatnonzero(start & pair) + 1]
    if len(first) == 0:
        return _empty()
    # orient side B like side A: B's corner matching A's first endpoint
    ta, ca = e_tri[first], e_c[first]
    tb, cb = e_tri[second], e_c[second]
    swap = ends[second, 0] != ends[first, 0]
    cb = np.where(swap[:, None], cb[:, ::-1], cb)
    scale = np.array([w, h], np.float64)
    uv_a = tris.uv1[ta[:, None], ca].astype(np.float64)  # (k, 2, 2)
    uv_b = tris.uv1[tb[:, None], cb].astype(np.float64)
    apart = np.linalg.norm((uv_a - uv_b) * scale, axis=2).max(1) > UV_SAME
    na = tris.normals[ta[:, None], ca].astype(np.float64)
    nb = tris.normals[tb[:, None], cb].astype(np.float64)
    na /= np.maximum(np.linalg.norm(na, axis=2, keepdims=True), 1e-20)
    nb /= np.maximum(np.linalg.norm(nb, axis=2, keepdims=True), 1e-20)
    smooth = np.all(np.sum(na * nb, axis=2) > SMOOTH_COS, axis=1)
    la = np.linalg.norm((uv_a[:, 1] - uv_a[:, 0]) * scale, axis=1)
    lb = np.linalg.norm((uv_b[:, 1] - uv_b[:, 0]) * scale, axis=1)
    sel = apart
    pos = tris.positions[ta[:, None], ca].astype(np.float64)
    return Seams(uv_a=uv_a[sel], uv_b=uv_b[sel], length_texels=np.maximum(la, lb)[sel], crease=~smooth[sel],
                 positions=pos[sel])


def _empty() -> Seams:
    z = np.zeros((0, 2, 2))
    return Seams(uv_a=z, uv_b=z.copy(), length_texels=np.zeros(0), crease=np.zeros(0, bool),
                 positions=np.zeros((0, 2, 3)))


def stitch_points(seams: Seams, density: float = DEFAULT_DENSITY) -> tuple[np.ndarray, np.ndarray]:
    """Points evenly along every stitchable seam (not creases): max(2, ceil(length x density)) per
    edge at the centres of equal segments (never on the endpoints, which other edges share).
    -> uv on side A, uv on side B, each (p, 2)."""
    ok = ~seams.crease
    a, b, length = seams.uv_a[ok], seams.uv_b[ok], seams.length_texels[ok]
    if len(a) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    n = np.maximum(2, np.ceil(length * density)).astype(np.int64)
    edge = np.repeat(np.arange(len(a)), n)
    local = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n)
    t = ((local + 0.5) / n[edge])[:, None]
    pa = a[edge, 0] * (1 - t) + a[edge, 1] * t
    pb = b[edge, 0] * (1 - t) + b[edge, 1] * t
    return pa, pb


def bilinear_footprint(uv: np.ndarray, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """GL_LINEAR + CLAMP_TO_EDGE taps of uv (p, 2) on a (W, H) map -> flat texel indices (p, 4)
    (row-major, row = v) and weights (p, 4) summing to 1. Texel centres sit at (i + 0.5) / W."""
    uv = np.ascontiguousarray(uv, np.float64).reshape(-1, 2)
    idx, wts = np.empty((len(uv), 4), np.int64), np.empty((len(uv), 4))
    _footprint(uv, int(size[0]), int(size[1]), idx, wts)
    return idx, wts


@numba.njit(cache=True)
def _footprint(uv, w, h, idx, wts):
    for i in range(uv.shape[0]):
        x, y = uv[i, 0] * w - 0.5, uv[i, 1] * h - 0.5
        x0, y0 = np.floor(x), np.floor(y)
        fx, fy = x - x0, y - y0
        xa, ya = min(max(int(x0), 0), w - 1), min(max(int(y0), 0), h - 1)
        xb, yb = min(max(int(x0) + 1, 0), w - 1), min(max(int(y0) + 1, 0), h - 1)
        idx[i, 0], idx[i, 1], idx[i, 2], idx[i, 3] = ya * w + xa, ya * w + xb, yb * w + xa, yb * w + xb
        wts[i, 0], wts[i, 1] = (1 - fx) * (1 - fy), fx * (1 - fy)
        wts[i, 2], wts[i, 3] = (1 - fx) * fy, fx * fy


CG_TOL = 1e-5  # per channel, of the initial residual: ~2e-5 mean, <= 3e-4 max from the exact solve of values in [0, 1] (tests)
CG_MAXITER = 5000
CG_BLOCK = 16  # channels solved together (the kernels stream the matrix once per block)


@numba.njit(cache=True, fastmath=True, parallel=True)
def _apply(idx, w, lam2, x, out, scratch):
    """out = (S^T S + lam2 I) x without forming S^T S; S row r has weights w[r] (8,) on the local
    texels idx[r] (8,); x, out (k, C). The rows are split between T threads, each scattering into
    its own scratch[t] (T, k, C), summed at the end."""
    nth = scratch.shape[0]
    p, (k, c) = idx.shape[0], x.shape
    for th in numba.prange(nth):
        acc = scratch[th]
        acc[:] = 0.0
        s = np.empty(c)
        for r in range(th * p // nth, (th + 1) * p // nth):
            for j in range(c):
                s[j] = 0.0
            for e in range(8):
                t, we = idx[r, e], w[r, e]
                for j in range(c):
                    s[j] += we * x[t, j]
            for e in range(8):
                t, we = idx[r, e], w[r, e]
                for j in range(c):
                    acc[t, j] += we * s[j]
    for t in numba.prange(k):
        for j in range(c):
            v = lam2 * x[t, j]
            for th in range(nth):
                v += scratch[th, t, j]
            out[t, j] = v


@numba.njit(cache=True, fastmath=True, parallel=True)
def _dot_columns(a, b, partial):
    """Column-wise sum of a * b over rows, (k, C) -> (C,); partial (T, C) per-thread sums."""
    nth = partial.shape[0]
    k, c = a.shape
    for th in numba.prange(nth):
        partial[th] = 0.0
        for t in range(th * k // nth, (th + 1) * k // nth):
            for j in range(c):
                partial[th, j] += a[t, j] * b[t, j]
    return partial.sum(axis=0)


@numba.njit(cache=True, fastmath=True, parallel=True)
def _step(d, r, p, q, alpha, partial):
    """d += alpha p, r -= alpha q (per column), and the new r.r, (C,)."""
    nth = partial.shape[0]
    k, c = d.shape
    for th in numba.prange(nth):
        partial[th] = 0.0
        for t in range(th * k // nth, (th + 1) * k // nth):
            for j in range(c):
                d[t, j] += alpha[j] * p[t, j]
                r[t, j] -= alpha[j] * q[t, j]
                partial[th, j] += r[t, j] * r[t, j]
    return partial.sum(axis=0)


@numba.njit(cache=True, fastmath=True, parallel=True)
def _direction(p, r, beta):
    """p = r + beta p, per column."""
    k, c = p.shape
    for t in numba.prange(k):
        for j in range(c):
            p[t, j] = r[t, j] + beta[j] * p[t, j]


def _cg(idx: np.ndarray, w: np.ndarray, lam2: float, b: np.ndarray, tol: float, maxiter: int,
        scratch: np.ndarray) -> tuple[np.ndarray, int]:
    """Conjugate gradients on (S^T S + lam2 I) d = b, every column (channel) at once, each with its
    own step; a column stops when ||r|| <= tol ||b||. b (k, C) -> (d (k, C), iterations). The
    kernels split their rows between numba's threads; scratch (threads, k, C) is their buffer."""
    k, c = b.shape
    partial = np.empty((scratch.shape[0], c))
    d, r, p, q = np.zeros((k, c)), b.copy(), b.copy(), np.empty((k, c))
    rr = _dot_columns(r, r, partial)
    stop = tol * tol * rr
    for it in range(maxiter):
        active = rr > stop
        if not active.any():
            return d, it
        _apply(idx, w, lam2, p, q, scratch)
        pq = _dot_columns(p, q, partial)
        alpha = np.where(active & (pq > 0), rr / np.where(pq > 0, pq, 1.0), 0.0)
        rr_new = _step(d, r, p, q, alpha, partial)
        beta = np.where(alpha != 0, rr_new / np.where(rr > 0, rr, 1.0), 0.0)
        _direction(p, r, beta)
        rr = np.where(alpha != 0, rr_new, rr)
    return d, maxiter


@dataclass
class StitchSystem:
    """The stitch problem over the seam texels: texels (k,) flat indices of the unknowns; idx, w
    (p, 8) each stitch point's local texel indices and weights (+ side A, - side B).
    solve(x0 (k, C)) -> stitched (k, C)."""

    texels: np.ndarray
    lam: float
    points: int
    idx: np.ndarray
    w: np.ndarray
    iterations: int = 0  # of the last solve

    def solve(self, x0: np.ndarray, tol: float = CG_TOL) -> np.ndarray:
        """x0 (k,) or (k, C) -> the stitched values, every channel in one block CG. Solves for the
        change d = x - x0: (S^T S + lam^2 I) d = -S^T S x0, started at d = 0."""
        x0 = np.asarray(x0, np.float64)
        if self.points == 0:
            return x0.copy()
        x = x0.reshape(len(self.texels), -1)
        out = np.empty_like(x)
        self.iterations = 0
        for c in range(0, x.shape[1], CG_BLOCK):  # at most CG_BLOCK channels in flight: memory ~ k
            xc = np.ascontiguousarray(x[:, c:c + CG_BLOCK])
            scratch = np.empty((numba.get_num_threads(), *xc.shape))
            sts = np.empty_like(xc)  # S^T S x0, by the CG's own operator with lambda 0
            _apply(self.idx, self.w, 0.0, xc, sts, scratch)
            d, its = _cg(self.idx, self.w, self.lam ** 2, np.negative(sts, out=sts), tol, CG_MAXITER, scratch)
            out[:, c:c + CG_BLOCK] = xc + d
            self.iterations = max(self.iterations, its)
        return out.reshape(x0.shape)

    def seam_residual(self, x: np.ndarray) -> np.ndarray:
        """|A - B| at every stitch point for values x (k, C) -> (p, C)."""
        x = np.ascontiguousarray(np.asarray(x, np.float64).reshape(len(self.texels), -1))
        out = np.empty((self.points, x.shape[1]))
        _rows(self.idx, self.w, x, out)
        return np.abs(out)


@numba.njit(cache=True, fastmath=True)
def _rows(idx, w, x, out):
    """out (p, C) = S x: bilinear(A) - bilinear(B) at every stitch point; x (k, C)."""
    c = x.shape[1]
    for r in range(idx.shape[0]):
        for j in range(c):
            out[r, j] = 0.0
        for e in range(8):
            t, we = idx[r, e], w[r, e]
            for j in range(c):
                out[r, j] += we * x[t, j]


def build_system(pa: np.ndarray, pb: np.ndarray, size: tuple[int, int], lam: float = DEFAULT_LAMBDA) -> StitchSystem:
    """The stitch system for points pa, pb (p, 2) on a (W, H) map with data weight lam > 0."""
    if not lam > 0 or not np.isfinite(lam):
        raise ValueError(f"stitch lambda must be positive and finite, got {lam}")
    if len(pa) == 0:
        return StitchSystem(texels=np.zeros(0, np.int64), lam=float(lam), points=0,
                            idx=np.zeros((0, 8), np.int64), w=np.zeros((0, 8)))
    ia, wa = bilinear_footprint(pa, size)
    ib, wb = bilinear_footprint(pb, size)
    cols = np.concatenate([ia, ib], 1)  # (p, 8) flat texel indices
    touched = np.zeros(size[0] * size[1], bool)  # 1 byte per map texel; the rest scales with the seams
    touched[cols.ravel()] = True
    texels = np.flatnonzero(touched)
    local = (np.cumsum(touched, dtype=np.int32) - 1)[cols]  # flat index -> unknown
    return StitchSystem(texels=texels, lam=float(lam), points=len(pa), idx=np.ascontiguousarray(local),
                        w=np.ascontiguousarray(np.concatenate([wa, -wb], 1)))


def stitch_maps(maps: dict[str, np.ndarray], system: StitchSystem) -> dict[str, np.ndarray]:
    """Apply the system to every (H, W, ...) map (same size) -> stitched copies. All channels of
    all maps go through one block solve."""
    if system.points == 0:
        return {name: img.copy() for name, img in maps.items()}
    k = system.texels
    flats = {name: img.reshape(img.shape[0] * img.shape[1], -1) for name, img in maps.items()}
    x0 = np.concatenate([f[k].astype(np.float64) for f in flats.values()], 1)  # (k, sum C)
    x = system.solve(x0)
    out, col = {}, 0
    for name, f in flats.items():
        new = f.copy()
        new[k] = x[:, col:col + f.shape[1]].astype(f.dtype)
        col += f.shape[1]
        out[name] = new.reshape(maps[name].shape)
    return out


def seam_metrics(system: StitchSystem, before: np.ndarray, after: np.ndarray) -> dict:
    """|A - B| of the luminance at the stitch points, before and after, and the mean relative
    change of the seam texels; before/after (k, 3) values of the system's texels."""
    if system.points == 0:
        return {"points": 0, "texels": 0, "mean_before": 0.0, "mean_after": 0.0, "p95_before": 0.0,
                "p95_after": 0.0, "texel_change": 0.0}
    r0 = system.seam_residual(luminance(before))[:, 0]
    r1 = system.seam_residual(luminance(after))[:, 0]
    scale = max(float(np.abs(luminance(before)).mean()), 1e-30)
    return {"points": int(system.points), "texels": int(len(system.texels)),
            "mean_before": float(r0.mean()), "mean_after": float(r1.mean()),
            "p95_before": float(np.percentile(r0, 95)), "p95_after": float(np.percentile(r1, 95)),
            "texel_change": float(np.abs(luminance(after) - luminance(before)).mean() / scale)}


def prepare(tris: Triangles, size: tuple[int, int], lam: float = DEFAULT_LAMBDA,
            density: float = DEFAULT_DENSITY) -> tuple[StitchSystem, dict]:
    """Seams, stitch points and the factored system of a bake -> (system, stats)."""
    import time

    t0 = time.perf_counter()
    seams = find_seams(tris, size)
    pa, pb = stitch_points(seams, density)
    system = build_system(pa, pb, size, lam)
    return system, {"seam_edges": int(len(seams)), "creases": int(seams.crease.sum()), "lambda": float(lam),
                    "density": float(density), "build_seconds": round(time.perf_counter() - t0, 4)}


def stitch_named(system: StitchSystem, maps: dict[str, np.ndarray], stats: dict) -> dict[str, np.ndarray]:
    """Stitch (H, W, ...) maps with one system; direction maps (names "direction*") are stitched as
    vectors and renormalised; the SH ("sh", (H, W, 9, 3)) is stitched coefficient by coefficient.
    Adds each map's seam metrics (luminance; the SH by its L00) and the solve time to `stats`."""
    import time

    t = time.perf_counter()
    out = stitch_maps(maps, system)
    stats["solve_seconds"] = round(stats.get("solve_seconds", 0.0) + time.perf_counter() - t, 4)
    # a solve that ran out of iterations is reported and stored, not passed off as converged
    stats["cg_iterations"] = max(stats.get("cg_iterations", 0), int(system.iterations))
    stats["converged"] = bool(stats.get("converged", True) and system.iterations < CG_MAXITER)
    for name, img in out.items():
        if name.startswith("direction") and not name.startswith("directional"):
            length = np.linalg.norm(img, axis=-1, keepdims=True)
            out[name] = np.where(length > 1e-12, img / np.maximum(length, 1e-30), maps[name]).astype(img.dtype)
        elif name == "sh":
            k = system.texels
            stats["sh_l00"] = seam_metrics(system, maps[name].reshape(-1, 9, 3)[k][:, 0], img.reshape(-1, 9, 3)[k][:, 0])
        elif not name.endswith(("_unfiltered", "_nosun")) and name != "sun_mask":
            k = system.texels
            stats[name] = seam_metrics(system, maps[name].reshape(-1, 3)[k], img.reshape(-1, 3)[k])
    return out


def summary(stats: dict) -> str:
    """One line for the bake log."""
    if not stats.get("enabled"):
        return "seams: not stitched (--no-stitch)"
    if not stats.get("converged", True):
        warn = (f"seams: WARNING: the stitch solve did not converge in {stats.get('cg_iterations')} conjugate-gradient "
                f"iterations (CG_MAXITER); its seams are only partly stitched\n")
    else:
        warn = ""
    m = stats.get("ambient") or stats.get("irradiance") or {}
    if not m or m.get("points", 0) == 0:
        return warn + f"seams: {stats['seam_edges']} seam edges, all creases (not stitched)"
    ratio = m["mean_before"] / max(m["mean_after"], 1e-30)
    return warn + (f"seams: {stats['seam_edges'] - stats['creases']} stitched edges ({stats['creases']} creases left), "
            f"{m['points']} points, {m['texels']} texels; ambient seam error mean {m['mean_before']:.2e} -> "
            f"{m['mean_after']:.2e} ({ratio:.0f}x), p95 {m['p95_before']:.2e} -> {m['p95_after']:.2e}, "
            f"seam texels changed {m['texel_change']:.2%}; solve {stats['solve_seconds'] * 1e3:.0f} ms")
