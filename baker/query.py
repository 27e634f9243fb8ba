"""Look up baked lighting at 3D points (tests and tools; the viewer samples textures instead)."""

from __future__ import annotations

import numpy as np

from baker import sh
from baker.bakefolder import Bake
from baker.integrate import bilinear
from baker.scene import Scene


def lightmap_uv(scene: Scene, bake: Bake, mesh: int, points: np.ndarray) -> np.ndarray:
    """points (n, 3) on mesh `mesh` -> (n, 2) lightmap UV of the triangle nearest to each point."""
    am = bake.atlas[mesh]
    p = scene.meshes[mesh].positions[am.vmap][am.indices].astype(np.float64)  # (m, 3, 3)
    uv = am.uv1[am.indices].astype(np.float64)  # (m, 3, 2)
    out = np.empty((len(points), 2))
    for i, q in enumerate(np.asarray(points, np.float64)):
        e0, e1, d = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0], q - p[:, 0]
        d00, d01, d11 = (e0 * e0).sum(1), (e0 * e1).sum(1), (e1 * e1).sum(1)
        d20, d21 = (d * e0).sum(1), (d * e1).sum(1)
        den = np.where(np.abs(d00 * d11 - d01 * d01) > 1e-20, d00 * d11 - d01 * d01, 1.0)
        v = (d11 * d20 - d01 * d21) / den
        w = (d00 * d21 - d01 * d20) / den
        u = 1 - v - w
        bary = np.stack([u, v, w], 1)
        outside = np.maximum(-bary.min(1), 0)
        plane = np.abs((d * np.cross(e0, e1)).sum(1)) / np.maximum(np.linalg.norm(np.cross(e0, e1), axis=1), 1e-20)
        k = int(np.argmin(outside + plane))
        b = np.clip(bary[k], 0, 1)
        b /= b.sum()
        out[i] = b @ uv[k]
    return out


def irradiance_at(scene: Scene, bake: Bake, mesh: int, points: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Bilinearly filtered baked irradiance (n, 3) at points on mesh `mesh` for a unit normal (3,)."""
    e_map = sh.irradiance(bake.sh, np.broadcast_to(np.asarray(normal, np.float32), bake.sh.shape[:2] + (3,)))
    return bilinear(e_map, lightmap_uv(scene, bake, mesh, points))
