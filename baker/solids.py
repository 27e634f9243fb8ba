"""Closed solids: which meshes are closed (every edge, vertices welded by position, used exactly
twice, once each way), so that their back faces are an inside. baker/geometry.py marks the
triangles of closed meshes (Triangles.closed), baker/sides.py does not split a closed
double-sided mesh into two sides.
"""

from __future__ import annotations

import numpy as np

WELD = 1e-5  # metres: positions this close are one vertex (the closedness test, the seams, the lightmap UVs)


def is_closed(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Every edge, with vertices welded by position, is used exactly twice, once each way."""
    return bool(closed_meshes([(positions, indices)])[0])


def closed_meshes(meshes: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """is_closed of every (positions (v, 3), indices (m, 3)) pair -> (M,) bool, in one pass over all
    of them (a level's thousands of small meshes cost one sort, not thousands of small ones).

    Vertices are welded within their mesh (the mesh index leads the weld key, so the welded ids of
    mesh i are all below those of mesh i + 1); an edge a -> b is the int64 key a V + b, so the
    sorted forward keys and the sorted reversed keys are both grouped by mesh, with the same
    count per mesh. A mesh is closed where it has triangles, no forward key repeats, and its
    sorted forward keys equal its sorted reversed keys (every edge has one twin the other way)."""
    n = len(meshes)
    nv = np.array([len(p) for p, _ in meshes], np.int64)
    nt = np.array([len(t) for _, t in meshes], np.int64)
    if n == 0 or nt.sum() == 0:
        return np.zeros(n, bool)
    q = np.concatenate([np.round(np.asarray(p, np.float64).reshape(-1, 3) / WELD).astype(np.int64) for p, _ in meshes])
    weld = row_ids(np.column_stack([np.repeat(np.arange(n), nv), q]))  # (sum v,)
    first = np.concatenate([[0], np.cumsum(nv)[:-1]])
    tri = weld[np.concatenate([np.asarray(t, np.int64).reshape(-1, 3) + o for (_, t), o in zip(meshes, first, strict=True)])]
    a, b = tri.ravel(), tri[:, [1, 2, 0]].ravel()
    edge_mesh = np.repeat(np.repeat(np.arange(n), nt), 3)
    keep = a != b  # a degenerate edge is no edge
    a, b = a[keep], b[keep]
    big = np.int64(weld.max() + 1)
    fwd, rev = np.sort(a * big + b), np.sort(b * big + a)
    at = np.repeat(np.arange(n), np.bincount(edge_mesh[keep], minlength=n))  # the mesh of each sorted key
    bad = np.zeros(n, bool)
    bad[at[fwd != rev]] = True
    bad[at[:-1][fwd[1:] == fwd[:-1]]] = True  # equal keys never span two meshes
    return (nt > 0) & ~bad


def row_ids(keys: np.ndarray) -> np.ndarray:
    """(n, k) int64 rows -> (n,) the rank of each row among the distinct rows in lexicographic
    order: np.unique(keys, axis=0, return_inverse=True)[1], by one lexsort of the columns.
    np.unique sorts the rows as opaque byte strings (argsort of a void view), which on a
    228k-triangle level took 2.2 of find_seams' 3.4 s; the lexsort takes a fifth of that."""
    if len(keys) == 0:
        return np.zeros(0, np.int64)
    order = np.lexsort(keys.T[::-1])
    sk = keys[order]
    new = np.r_[True, np.any(sk[1:] != sk[:-1], axis=1)]
    ids = np.empty(len(keys), np.int64)
    ids[order] = np.cumsum(new) - 1
    return ids
