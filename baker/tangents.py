"""Per-vertex tangent frames for normal mapping, MikkTSpace-compatible in the ways that matter here.

Per face: the tangent T = dp/du and bitangent dp/dv from the uv0 derivatives (Lengyel 2001);
per vertex: the faces' tangents accumulated with the face's corner angle as weight (MikkTSpace
weights by angle too), Gram-Schmidt against the vertex normal, and the handedness sign

    w = sign(dot(cross(N, T), B_accumulated))

so that the shader's B = cross(N, T) * w points along +v. glTF normal maps: +X = +u, +Y = +v, and
our uv0 has v up (row 0 of a texture at v = 0), so a texel (r, g, b) means r T + g B + b N after
the (2c - 1) decode. Faces whose uv triangle has no area are skipped; a vertex with no usable face
gets any unit tangent perpendicular to its normal (w = +1). The result is never NaN.

Not MikkTSpace: no splitting of vertices whose faces disagree in handedness (a mirrored seam
shares a vertex only if the mesh already welded it), no degenerate-triangle special cases
beyond skipping them.
"""

from __future__ import annotations

import numpy as np

UV_AREA_EPS = 1e-12  # |du1 dv2 - du2 dv1| below this is a degenerate uv triangle
LENGTH_EPS = 1e-12  # vectors shorter than this are treated as zero


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) -> (unit vectors, ok mask: length above LENGTH_EPS); zero rows stay zero."""
    length = np.linalg.norm(v, axis=-1)
    ok = length > LENGTH_EPS
    return v / np.where(ok, length, 1.0)[:, None], ok


def any_perpendicular(n: np.ndarray) -> np.ndarray:
    """(k, 3) unit normals -> (k, 3) unit vectors perpendicular to them (Frisvad-style axis pick)."""
    axis = np.where((np.abs(n[:, 0]) < 0.9)[:, None], [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = axis - n * np.sum(n * axis, -1, keepdims=True)
    return t / np.linalg.norm(t, axis=-1, keepdims=True)


def compute_tangents(positions: np.ndarray, normals: np.ndarray, uv0: np.ndarray, indices: np.ndarray) -> np.ndarray:
    """positions (n, 3), normals (n, 3), uv0 (n, 2), indices (m, 3) -> tangents (n, 4) float32:
    xyz unit and perpendicular to the (normalised) vertex normal, w = +-1 handedness."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    nrm = np.asarray(normals, np.float64).reshape(-1, 3)
    uv = np.asarray(uv0, np.float64).reshape(-1, 2)
    tri = np.asarray(indices, np.int64).reshape(-1, 3)
    n = len(p)
    if nrm.shape != (n, 3) or uv.shape != (n, 2):
        raise ValueError(f"tangents: positions {p.shape}, normals {nrm.shape}, uv0 {uv.shape} disagree")
    if tri.size and (tri.min() < 0 or tri.max() >= n):
        raise ValueError("tangents: indices refer to vertices that do not exist")
    nrm = np.nan_to_num(nrm)
    nrm, n_ok = _unit(nrm)
    nrm[~n_ok] = (0.0, 0.0, 1.0)
    t_acc = np.zeros((n, 3))
    b_acc = np.zeros((n, 3))
    if tri.size:
        p0, p1, p2 = p[tri[:, 0]], p[tri[:, 1]], p[tri[:, 2]]
        w0, w1, w2 = uv[tri[:, 0]], uv[tri[:, 1]], uv[tri[:, 2]]
        e1, e2 = p1 - p0, p2 - p0
        d1, d2 = w1 - w0, w2 - w0
        det = d1[:, 0] * d2[:, 1] - d2[:, 0] * d1[:, 1]
        ok = np.isfinite(det) & (np.abs(det) > UV_AREA_EPS)
        r = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)[:, None]
        # [e1 e2] = [T B] [d1 d2]  ->  T = (e1 dv2 - e2 dv1) / det, B = (e2 du1 - e1 du2) / det
        ft = (e1 * d2[:, 1:2] - e2 * d1[:, 1:2]) * r
        fb = (e2 * d1[:, 0:1] - e1 * d2[:, 0:1]) * r
        # Only the direction of a face's frame counts (MikkTSpace normalises before weighting).
        ft, ok_t = _unit(np.nan_to_num(ft))
        fb, ok_b = _unit(np.nan_to_num(fb))
        ok &= ok_t & ok_b
        for k in range(3):
            a = p[tri[:, (k + 1) % 3]] - p[tri[:, k]]
            b = p[tri[:, (k + 2) % 3]] - p[tri[:, k]]
            a, _ = _unit(a)
            b, _ = _unit(b)
            angle = np.arccos(np.clip(np.sum(a * b, -1), -1.0, 1.0))
            wgt = np.where(ok, angle, 0.0)[:, None]
            np.add.at(t_acc, tri[:, k], ft * wgt)
            np.add.at(b_acc, tri[:, k], fb * wgt)
    t = t_acc - nrm * np.sum(nrm * t_acc, -1, keepdims=True)
    t, t_ok = _unit(t)
    if not t_ok.all():
        # No usable face, or the faces' tangents cancel / are parallel to the normal: use the
        # bitangent's perpendicular if there is one, else any perpendicular direction.
        b = b_acc - nrm * np.sum(nrm * b_acc, -1, keepdims=True)
        b, b_ok = _unit(b)
        from_b = np.cross(b, nrm)
        fix = ~t_ok
        t[fix & b_ok] = from_b[fix & b_ok]
        rest = fix & ~b_ok
        if rest.any():
            t[rest] = any_perpendicular(nrm[rest])
    w = np.where(np.sum(np.cross(nrm, t) * b_acc, -1) < 0.0, -1.0, 1.0)
    return np.concatenate([t, w[:, None]], 1).astype(np.float32)


def mesh_tangents(mesh) -> np.ndarray:
    """A scene Mesh -> (n, 4) float32 tangents: Mesh.tangents when the loader provides them, else
    computed from uv0 (a mesh without uv0 gets any perpendicular tangent)."""
    given = getattr(mesh, "tangents", None)
    n = len(mesh.positions)
    if given is not None:
        given = np.asarray(given, np.float32)
        if given.shape != (n, 4):
            raise ValueError(f"mesh '{mesh.name}': tangents have shape {given.shape}, expected ({n}, 4)")
        return given
    uv = mesh.uv0 if mesh.uv0 is not None else np.zeros((n, 2), np.float32)
    return compute_tangents(mesh.positions, mesh.normals, uv, mesh.indices)
