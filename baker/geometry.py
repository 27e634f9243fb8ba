"""The scene's atlas meshes flattened into per-triangle arrays, the form the baker traces."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from baker.atlasmesh import AtlasMesh
from baker.errors import DirlightError
from baker.scene import Scene
from baker.solids import closed_meshes
from baker.tracer import Cutout, Tracer


@dataclass
class Triangles:
    """All triangles of the scene, T of them, in world space.

    positions (T, 3, 3) f32, normals (T, 3, 3) f32 shading normals per corner,
    uv0 (T, 3, 2) f32 texture coordinates (zeros where a mesh has none),
    uv1 (T, 3, 2) f32 lightmap UV, material (T,) int32, face_normal (T, 3) f32 unit,
    area (T,) f32 in m^2, closed (T,) bool (its mesh is a closed solid: back faces are inside it),
    double_sided (T,) bool (glTF doubleSided: the back is a surface too; None: all one-sided),
    cutout: the alpha of MASK / BLEND materials for the tracer (None: every triangle opaque).
    Double-sided meshes split into two sides (baker/sides.py): traced, the number of leading
    triangles the tracer sees (None: all; the back copies come after them and are never traced),
    back (T,) bool the back copies, twin_uv1 (T, 3, 2) f32 for a traced triangle with a back copy
    the back copy's lightmap UV in this triangle's corner order (what a ray that hits its back
    reads), has_twin (T,) bool which triangles have one (None, None: no triangle has).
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
    traced: int | None = None
    back: np.ndarray | None = None
    twin_uv1: np.ndarray | None = None
    has_twin: np.ndarray | None = None
    _no_twins: tuple | None = field(default=None, repr=False, compare=False)

    def tracer(self, threads: int = 1) -> Tracer:
        """The Tracer of the traced triangles (all but the back copies of split double-sided meshes):
        its primID indexes these arrays. threads: Tracer's (its closest-hit batches split over them)."""
        if self.traced is None or self.traced == len(self):
            return Tracer(self.positions, self.cutout, threads)
        n = self.traced
        cut = self.cutout
        if cut is not None:
            cut = replace(cut, mode=cut.mode[:n], cutoff=cut.cutoff[:n], alpha=cut.alpha[:n], uv0=cut.uv0[:n],
                          texture=cut.texture[:n])
        return Tracer(self.positions[:n], cut, threads)

    def back_uv1(self) -> tuple[np.ndarray, np.ndarray]:
        """(T, 3, 2) twin_uv1 and (T,) has_twin, zeros and False where nothing is split (made once:
        every gather chunk asks)."""
        if self.twin_uv1 is None or self.has_twin is None:
            if self._no_twins is None:
                self._no_twins = (np.zeros((len(self), 3, 2), np.float32), np.zeros(len(self), bool))
            return self._no_twins
        return self.twin_uv1, self.has_twin

    @property
    def one_sided(self) -> np.ndarray:
        """(T,) bool: triangles whose back is no surface (glTF doubleSided false)."""
        if self.double_sided is None:
            return np.ones(len(self), bool)
        return ~self.double_sided

    def __len__(self) -> int:
        return len(self.material)


def _twin_corners(src_front: np.ndarray, src_back: np.ndarray, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Front triangles (m, 3) and back triangles (m, 3) as source vertex ids -> for each front
    triangle its back triangle (m,) and, per front corner, the back corner at the same vertex (m, 3)."""
    def key(s):
        return np.sort(s, 1)
    kf, kb = key(src_front), key(src_back)
    of = np.lexsort(kf.T[::-1])
    ob = np.lexsort(kb.T[::-1])
    if len(of) != len(ob) or not np.array_equal(kf[of], kb[ob]):
        raise DirlightError(f"mesh '{name}': its back copy's triangles do not match the front's")
    match = np.empty(len(of), np.int64)
    match[of] = ob
    b = src_back[match]  # (m, 3) the back triangle of each front triangle
    corner = np.argmax(b[:, None, :] == src_front[:, :, None], axis=2)  # (m, 3) front corner -> back corner
    return match, corner


def flatten(scene: Scene, atlas: list[AtlasMesh]) -> Triangles:
    """The scene's triangles with `atlas`'s lightmap UVs; double-sided meshes split into their two
    sides first where the atlas was made for the split scene (baker/sides.py for_atlas)."""
    from baker.sides import for_atlas

    scene = for_atlas(scene, len(atlas))
    pos, nrm, uv0, uv1, mat, closed, alpha = [], [], [], [], [], [], []
    srcs, starts, ds_mesh, back_mesh = [], [], [], []
    start = 0
    mesh_closed = closed_meshes([(m.positions, m.indices) for m in scene.meshes])
    for mesh, am, is_closed_mesh in zip(scene.meshes, atlas, mesh_closed, strict=True):
        tri = am.indices
        src = am.vmap[tri]  # (m, 3) source vertex of every corner
        srcs.append(src)
        starts.append(start)
        start += len(tri)
        ds_mesh.append(np.full(len(tri), getattr(mesh, "twin", -1) >= 0))
        back_mesh.append(np.full(len(tri), bool(getattr(mesh, "back", False))))
        pos.append(mesh.positions[src])
        nrm.append(mesh.normals[src])
        uv0.append(mesh.uv0[src] if mesh.uv0 is not None else np.zeros((*tri.shape, 2), np.float32))
        uv1.append(am.uv1[tri])
        mat.append(np.full(len(tri), mesh.material, np.int32))
        closed.append(np.full(len(tri), is_closed_mesh))
        colors = getattr(mesh, "colors", None)
        alpha.append(colors[src, 3] if colors is not None else np.ones(tri.shape, np.float32))
    p = np.concatenate(pos).astype(np.float32)
    cross = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    length = np.linalg.norm(cross, axis=1)
    face_n = cross / np.maximum(length, 1e-20)[:, None]
    uv1_all = np.concatenate(uv1).astype(np.float32)
    traced = twin_uv1 = has_twin = back = None
    if any(getattr(m, "twin", -1) >= 0 for m in scene.meshes):
        back = np.concatenate(back_mesh)
        traced = int((~back).sum())
        if back[:traced].any():
            raise DirlightError("the back copies of double-sided meshes must come after all other meshes")
        twin_uv1 = np.zeros_like(uv1_all)
        has_twin = np.zeros(len(p), bool)
        for i, mesh in enumerate(scene.meshes):
            if getattr(mesh, "back", False) or getattr(mesh, "twin", -1) < 0:
                continue
            j = mesh.twin
            match, corner = _twin_corners(srcs[i], srcs[j], mesh.name)
            rows = starts[i] + np.arange(len(match))
            brows = starts[j] + match
            twin_uv1[rows] = uv1_all[brows[:, None], corner]
            has_twin[rows] = True
    material = np.concatenate(mat)
    ds_mat = np.array([bool(getattr(m, "double_sided", False)) for m in scene.materials] or [False])[material]
    return Triangles(
        positions=p,
        normals=np.concatenate(nrm).astype(np.float32),
        uv0=np.concatenate(uv0).astype(np.float32),
        uv1=uv1_all,
        material=np.concatenate(mat),
        face_normal=face_n.astype(np.float32),
        area=(0.5 * length).astype(np.float32),
        closed=np.concatenate(closed),
        double_sided=ds_mat | np.concatenate(ds_mesh),
        cutout=Cutout.of(scene.materials, np.concatenate(mat), np.concatenate(uv0).astype(np.float32),
                         np.concatenate(alpha).astype(np.float32)),
        traced=traced, back=back, twin_uv1=twin_uv1, has_twin=has_twin,
    )
