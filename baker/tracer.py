"""The one wrapper around embreex: float32 casts and the ray count, in one place."""

from __future__ import annotations

import numpy as np


class Tracer:
    """Closest-hit and occlusion queries against a fixed triangle soup (T, 3, 3)."""

    def __init__(self, positions: np.ndarray):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self._scene = rtcore_scene.EmbreeScene()
        TriangleMesh(self._scene, np.ascontiguousarray(positions, np.float32))
        self.rays_cast = 0

    def intersect(self, origins: np.ndarray, dirs: np.ndarray) -> dict[str, np.ndarray]:
        """Closest hits as embree returns them: geomID (n,) (-1 = miss), primID, u, v, tfar, Ng."""
        o = np.ascontiguousarray(origins, np.float32)
        d = np.ascontiguousarray(dirs, np.float32)
        self.rays_cast += len(o)
        return self._scene.run(o, d, output=1)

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
