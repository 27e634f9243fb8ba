"""The scene's atlas meshes flattened into per-triangle arrays, the form the baker traces."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from baker.bakefolder import AtlasMesh
from baker.scene import Scene
from baker.tracer import Cutout


@dataclass
class Triangles:
    """All triangles of the scene, T of them, in world space.

    positions (T, 3, 3) f32, normals (T, 3, 3) f32 shading normals per corner,
    uv0 (T, 3, 2) f32 texture coordinates (zeros where a mesh has none),
    uv1 (T, 3, 2) f32 lightmap UV, material (T,) int32, face_normal (T, 3) f32 unit,
    area (T,) f32 in m^2, closed (T,) bool (its mesh is a closed solid: back faces are inside it),
    double_sided (T,) bool (glTF doubleSided: the back is a surface too; None: all one-sided),
    cutout: the alpha of MASK / BLEND materials for the tracer (None: every triangle opaque).
    """

    positions: np.ndarray
    normals: np.ndarray
    uv0: np.ndarray
    uv1: np.ndarray
    material: np.ndarray
    face_normal: np.ndarray
    area: np.ndarray
    closed: np.ndarray
    double_sided: np.ndarray | None = None
    cutout: Cutout | None = None

    @property
    def one_sided(self) -> np.ndarray:
        """(T,) bool: triangles whose back is no surface (glTF doubleSided false)."""
        if self.double_sided is None:
            return np.ones(len(self), bool)
        return ~self.double_sided

    def __len__(self) -> int:
        return len(self.material)


WELD = 1e-5  # metres: positions this close are one vertex for the closedness test


def is_closed(positions: np.ndarray, indices: np.ndarray) -> bool:
    """Every edge, with vertices welded by position, is used exactly twice, once each way."""
    if len(indices) == 0:
        return False
    _, weld = np.unique(np.round(positions / WELD).astype(np.int64), axis=0, return_inverse=True)
    tri = weld.ravel()[indices]
    edges = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = edges[edges[:, 0] != edges[:, 1]]
    fwd, n_fwd = np.unique(edges, axis=0, return_counts=True)
    rev, n_rev = np.unique(edges[:, ::-1], axis=0, return_counts=True)
    return bool(np.all(n_fwd == 1) and len(fwd) == len(rev) and np.array_equal(fwd, rev))


def flatten(scene: Scene, atlas: list[AtlasMesh]) -> Triangles:
    pos, nrm, uv0, uv1, mat, closed, alpha = [], [], [], [], [], [], []
    for mesh, am in zip(scene.meshes, atlas, strict=True):
        tri = am.indices
        src = am.vmap[tri]  # (m, 3) source vertex of every corner
        pos.append(mesh.positions[src])
        nrm.append(mesh.normals[src])
        uv0.append(mesh.uv0[src] if mesh.uv0 is not None else np.zeros((*tri.shape, 2), np.float32))
        uv1.append(am.uv1[tri])
        mat.append(np.full(len(tri), mesh.material, np.int32))
        closed.append(np.full(len(tri), is_closed(mesh.positions, mesh.indices)))
        colors = getattr(mesh, "colors", None)
        alpha.append(colors[src, 3] if colors is not None else np.ones(tri.shape, np.float32))
    p = np.concatenate(pos).astype(np.float32)
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(cross, axis=1)
    face_n = cross / np.maximum(length, 1e-20)[:, None]
    return Triangles(
        positions=p,
        normals=np.concatenate(nrm).astype(np.float32),
        uv0=np.concatenate(uv0).astype(np.float32),
        uv1=np.concatenate(uv1).astype(np.float32),
        material=np.concatenate(mat),
        face_normal=face_n.astype(np.float32),
        area=(0.5 * length).astype(np.float32),
        closed=np.concatenate(closed),
        double_sided=np.array([bool(getattr(m, "double_sided", False)) for m in scene.materials] or [False])[
            np.concatenate(mat)],
        cutout=Cutout.of(scene.materials, np.concatenate(mat), np.concatenate(uv0).astype(np.float32),
                         np.concatenate(alpha).astype(np.float32)),
    )
