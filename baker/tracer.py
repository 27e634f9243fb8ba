"""The one wrapper around embreex: float32 casts, the hit record, front/back faces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Hits:
    """For n rays: triangle (n,) int32 (-1 = miss), t (n,) f32, bary (n, 2) f32 (u, v of
    embree: the hit is (1-u-v) p0 + u p1 + v p2), front (n,) bool (hit the front face)."""

    triangle: np.ndarray
    t: np.ndarray
    bary: np.ndarray
    front: np.ndarray

    @property
    def hit(self) -> np.ndarray:
        return self.triangle >= 0


class Tracer:
    """Closest-hit and occlusion queries against a fixed triangle soup (T, 3, 3)."""

    def __init__(self, positions: np.ndarray, face_normal: np.ndarray):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, np.ascontiguousarray(positions, np.float32))
        self._face_normal = np.ascontiguousarray(face_normal, np.float32)
        self.rays_cast = 0

    def intersect(self, origins: np.ndarray, dirs: np.ndarray) -> Hits:
        """origins, dirs (n, 3); dirs need not be unit (t is then in units of |dir|)."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        r = self._scene.run(o, d, output=1)
        self.rays_cast += len(o)
        tri = r["primID"].astype(np.int32)
        hit = r["geomID"] >= 0
        tri[~hit] = -1
        front = np.zeros(len(o), bool)
        front[hit] = np.einsum("ij,ij->i", self._face_normal[tri[hit]], d[hit]) < 0
        return Hits(tri, r["tfar"], np.stack([r["u"], r["v"]], 1), front)

    def occluded(self, origins: np.ndarray, dirs: np.ndarray, dists: np.ndarray | None = None) -> np.ndarray:
        """(n,) bool: something lies along the ray within `dists` (default: infinity)."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        if dists is None:
            ids = self._scene.run(o, d)
        else:
            ids = self._scene.run(o, d, dists=np.ascontiguousarray(dists, np.float32))
        self.rays_cast += len(o)
        return ids >= 0
