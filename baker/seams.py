"""Lightmap seam stitching (the talk's §3; DESIGN.md §4): least-squares repair of UV seams.

A mesh edge whose two triangles put it at different places in the lightmap is a seam: bilinear
lookups on the two sides read different texels, and the lighting jumps along it. Where the
shading is continuous across the edge (the shading normals of both sides agree at both ends:
coplanar triangles and smooth curved surfaces), we want the two bilinear samples equal:

    for every stitch point p on a seam:  w (bilinear_A(p) - bilinear_B(p)) = 0   (seam rows S)
    for every texel t the seams touch:   lambda (x_t - x0_t) = 0                 (data rows)

which is one sparse least-squares problem per channel with the same matrix. Its normal equations
(S^T S + lambda^2 I) x = lambda^2 x0 are symmetric positive definite for lambda > 0; we factor
them once (SuperLU, scipy.sparse.linalg.splu, in symmetric mode with a minimum-degree ordering:
exact, and one factor serves every channel of every map, solved together) instead of running CG
per channel: lambda = 0.1 makes the system badly conditioned for CG (kappa ~ 1e3), and the peer
ands/seamoptimizer also factors once. Only texels inside some footprint are unknowns, so memory grows with the seam
texels, not the map. Texel values are values, never holes: a black texel is a black texel.

Bilinear footprints use exact texel-centre math: x = u W - 0.5, x0 = floor(x) (the peer's
issue #3 was a round() here), clamped to the map like GL's CLAMP_TO_EDGE.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baker.geometry import Triangles

WELD = 1e-5  # metres: positions this close are one vertex
UV_SAME = 1e-3  # texels: endpoints this close in the lightmap are the same place (not a seam)
SMOOTH_COS = 0.99  # shading normals of the two sides this aligned at both ends: continuous shading
DEFAULT_DENSITY = 4.0  # stitch points per texel of seam length (measured: docs in README)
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
    _, vid = np.unique(np.round(pos / WELD).astype(np.int64), axis=0, return_inverse=True)
    vid = vid.reshape(t, 3)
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
    w, h = size
    x = uv[:, 0] * w - 0.5
    y = uv[:, 1] * h - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = x - x0, y - y0
    x0, y0 = x0.astype(np.int64), y0.astype(np.int64)
    xs = np.clip(np.stack([x0, x0 + 1, x0, x0 + 1], 1), 0, w - 1)
    ys = np.clip(np.stack([y0, y0, y0 + 1, y0 + 1], 1), 0, h - 1)
    wts = np.stack([(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy], 1)
    return ys * w + xs, wts


@dataclass
class StitchSystem:
    """The factored normal equations over the seam texels. texels (k,) flat indices of the
    unknowns; solve(x0 (k, C)) -> stitched (k, C)."""

    texels: np.ndarray
    lam: float
    points: int
    _solve: object
    _rows: object  # sparse (p, k) seam rows: A - B per stitch point

    def solve(self, x0: np.ndarray) -> np.ndarray:
        """x0 (k,) or (k, C) -> the stitched values, every channel in one triangular solve."""
        if len(self.texels) == 0:
            return np.asarray(x0, np.float64).copy()
        return self._solve.solve((self.lam ** 2) * np.asarray(x0, np.float64))

    def seam_residual(self, x: np.ndarray) -> np.ndarray:
        """|A - B| at every stitch point for values x (k, C) -> (p, C)."""
        if self.points == 0:
            return np.zeros((0, np.asarray(x).reshape(len(self.texels), -1).shape[1] if len(self.texels) else 1))
        return np.abs(self._rows @ np.asarray(x, np.float64).reshape(len(self.texels), -1))


def build_system(pa: np.ndarray, pb: np.ndarray, size: tuple[int, int], lam: float = DEFAULT_LAMBDA) -> StitchSystem:
    """The stitch system for points pa, pb (p, 2) on a (W, H) map with data weight lam > 0."""
    from scipy import sparse
    from scipy.sparse.linalg import splu

    if not lam > 0 or not np.isfinite(lam):
        raise ValueError(f"stitch lambda must be positive and finite, got {lam}")
    if len(pa) == 0:
        return StitchSystem(texels=np.zeros(0, np.int64), lam=float(lam), points=0, _solve=None,
                            _rows=sparse.csr_matrix((0, 0)))
    ia, wa = bilinear_footprint(pa, size)
    ib, wb = bilinear_footprint(pb, size)
    cols = np.concatenate([ia, ib], 1)  # (p, 8)
    vals = np.concatenate([wa, -wb], 1)
    texels, local = np.unique(cols.ravel(), return_inverse=True)
    p, k = len(pa), len(texels)
    rows = sparse.csr_matrix((vals.ravel(), (np.repeat(np.arange(p), 8), local.ravel())), shape=(p, k))
    normal = (rows.T @ rows + (lam ** 2) * sparse.identity(k, format="csr")).tocsc()
    # SPD: no pivoting, symmetric mode, minimum degree on A^T + A (measured on a 512^2 map of
    # seams: 1.3 s to factor against COLAMD's 2.0 s, half the fill; README "Seams")
    lu = splu(normal, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
    return StitchSystem(texels=texels, lam=float(lam), points=p, _solve=lu, _rows=rows)


def stitch_maps(maps: dict[str, np.ndarray], system: StitchSystem) -> dict[str, np.ndarray]:
    """Apply the system to every (H, W, ...) map (same size) -> stitched copies."""
    if len(system.texels) == 0:
        return {name: img.copy() for name, img in maps.items()}
    out = {}
    for name, img in maps.items():
        flat = img.reshape(-1, *img.shape[2:]) if img.ndim > 2 else img.reshape(-1)
        x0 = flat[system.texels].reshape(len(system.texels), -1)
        new = flat.copy()
        new[system.texels] = system.solve(x0).reshape(flat[system.texels].shape).astype(img.dtype)
        out[name] = new.reshape(img.shape)
    return out


def _luminance(x: np.ndarray) -> np.ndarray:
    """(k, 3) or (k, 9, 3) -> (k,) or (k, 9) Rec. 709 luminance."""
    return x @ np.array([0.2126, 0.7152, 0.0722])


def seam_metrics(system: StitchSystem, before: np.ndarray, after: np.ndarray) -> dict:
    """|A - B| of the luminance at the stitch points, before and after, and the mean relative
    change of the seam texels; before/after (k, 3) values of the system's texels."""
    if system.points == 0:
        return {"points": 0, "texels": 0, "mean_before": 0.0, "mean_after": 0.0, "p95_before": 0.0,
                "p95_after": 0.0, "texel_change": 0.0}
    r0 = system.seam_residual(_luminance(before))[:, 0]
    r1 = system.seam_residual(_luminance(after))[:, 0]
    scale = max(float(np.abs(_luminance(before)).mean()), 1e-30)
    return {"points": int(system.points), "texels": int(len(system.texels)),
            "mean_before": float(r0.mean()), "mean_after": float(r1.mean()),
            "p95_before": float(np.percentile(r0, 95)), "p95_after": float(np.percentile(r1, 95)),
            "texel_change": float(np.abs(_luminance(after) - _luminance(before)).mean() / scale)}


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
    for name, img in out.items():
        if name.startswith("direction") and not name.startswith("directional"):
            length = np.linalg.norm(img, axis=-1, keepdims=True)
            out[name] = np.where(length > 1e-12, img / np.maximum(length, 1e-30), maps[name]).astype(img.dtype)
        elif name == "sh":
            k = system.texels
            stats["sh_l00"] = seam_metrics(system, maps[name].reshape(-1, 9, 3)[k][:, 0], img.reshape(-1, 9, 3)[k][:, 0])
        elif not name.endswith("_unfiltered"):
            k = system.texels
            stats[name] = seam_metrics(system, maps[name].reshape(-1, 3)[k], img.reshape(-1, 3)[k])
    return out


def summary(stats: dict) -> str:
    """One line for the bake log."""
    if not stats.get("enabled"):
        return "seams: not stitched (--no-stitch)"
    m = stats.get("ambient") or stats.get("irradiance") or {}
    if not m or m.get("points", 0) == 0:
        return f"seams: {stats['seam_edges']} seam edges, all creases (not stitched)"
    ratio = m["mean_before"] / max(m["mean_after"], 1e-30)
    return (f"seams: {stats['seam_edges'] - stats['creases']} stitched edges ({stats['creases']} creases left), "
            f"{m['points']} points, {m['texels']} texels; ambient seam error mean {m['mean_before']:.2e} -> "
            f"{m['mean_after']:.2e} ({ratio:.0f}x), p95 {m['p95_before']:.2e} -> {m['p95_after']:.2e}, "
            f"seam texels changed {m['texel_change']:.2%}; solve {stats['solve_seconds'] * 1e3:.0f} ms")
