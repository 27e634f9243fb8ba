"""Occlusion volumes of rigid props (docs/design.md §3.9, the talk's last technique; Kontkanen & Laine 2005):
for each [[occluder]] kind = "prop", the occlusion cone of its mesh (baker/propcones.py) on a grid
in the prop's own frame, stored in the bake folder as 3D textures (props.npz), read by the
viewer's prop occluder pass (viewer/passes/props.py, shaders/props.glsl).

Frames. The grid is baked around the mesh with its scale applied ("prop frame": the glTF's
metres x the entry's scale, unrotated), so a non-uniform scale is baked exactly; the rotation and
the path's translation are rigid, applied at runtime: p_prop = R^T (p_world - t), and directions
turn the same way, so the occlusion rotates with the prop.

Grid. Cubic cells: `resolution` cells along the longest axis of the mesh's box grown by the
influence margin on every side (the occluder's influence, metres: its entry, else [shadows],
else PROP_MARGIN x the box's largest extent), the other axes ceil(extent / cell) cells (at least
2), centred on the box. Each cell centre holds (mean hidden direction x hidden fraction, fraction):
  cone (nz, ny, nx, 4)  xyz = the mean over all rays of hit * direction (length <= fraction), w = f
so the axis is normalize(xyz) and the cone's cosine 1 - 2 f; both filter linearly, and an empty
cell (f = 0) has no direction to interpolate. Cells inside the mesh carry their nearest outside
cell's cone (no trilinear bleed of "fully occluded" into the outside) and inside = 1 in a separate
occupancy grid, which the pass reads to occlude points inside the prop fully.

Memory: nx ny nz x (8 bytes RGBA16F + 1 byte R8) per prop.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baker import forking
from baker.errors import DirlightError

FILE = "props.npz"
PROP_MARGIN = 0.5  # x the box's largest extent: the margin when neither the entry nor [shadows] sets an influence
DEFAULT_RESOLUTION = 32  # cells along the grid's longest axis
DEFAULT_RAYS = 256  # sphere rays per cell
MAX_CELLS = 1 << 21  # per prop (2 M cells, 18 MB): bigger settings are refused
CHUNK_CELLS = 2048  # cells per worker task; chunks are seeded by index, so workers do not change the result
BYTES_PER_CELL = 9  # RGBA16F cone + R8 occupancy


@dataclass
class PropMesh:
    """A prop's triangles in its prop frame (glTF node transforms and the entry's scale applied)."""

    positions: np.ndarray  # (v, 3) float32
    normals: np.ndarray  # (v, 3) float32 unit
    indices: np.ndarray  # (t, 3) int32
    albedo: np.ndarray  # (v, 3) float32 linear base colour of each vertex's material

    @property
    def triangles(self) -> np.ndarray:
        """(t, 3, 3) float64 triangle soup."""
        return self.positions.astype(np.float64)[self.indices]

    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corner."""
        return np.stack([self.positions.min(0), self.positions.max(0)]).astype(np.float64)

    def placed(self, matrix: np.ndarray) -> PropMesh:
        """The mesh moved by a rigid matrix (4, 4) (baker.props.rigid): world positions and normals."""
        m = np.asarray(matrix, np.float64)
        return PropMesh((self.positions.astype(np.float64) @ m[:3, :3].T + m[:3, 3]).astype(np.float32),
                        (self.normals.astype(np.float64) @ m[:3, :3].T).astype(np.float32), self.indices, self.albedo)


@dataclass
class PropVolume:
    """One prop's baked cones (see the module docstring); arrays [z, y, x] like the probe grid."""

    owner: int  # index into scene.occluders
    origin: np.ndarray  # (3,) the first cell centre, prop frame
    spacing: float  # metres per cell (cubic)
    cone: np.ndarray  # (nz, ny, nx, 4) float32: mean hidden direction x fraction, fraction
    inside: np.ndarray  # (nz, ny, nx) bool
    box: np.ndarray  # (2, 3) the mesh's bounds, prop frame
    margin: float  # metres: the influence; the occlusion fades out by this distance from the box

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz)."""
        nz, ny, nx = self.inside.shape
        return nx, ny, nz

    @property
    def nbytes(self) -> int:
        """Texture memory: RGBA16F cone + R8 occupancy."""
        return int(np.prod(self.shape)) * BYTES_PER_CELL


def load_prop_mesh(path: Path, scale) -> PropMesh:
    """A prop's glTF -> PropMesh in the prop frame (every mesh of the file; its node transforms
    and then `scale` (3,) applied; normals by the inverse transpose)."""
    from baker.scene import load_geometry

    meshes, materials, _ = load_geometry(Path(path))
    s = np.asarray(scale, np.float64).reshape(3)
    pos, nrm, idx, alb = [], [], [], []
    base = 0
    for m in meshes:
        p = m.positions.astype(np.float64) * s
        n = m.normals.astype(np.float64) / s
        n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
        colour = np.asarray(materials[m.material].base_color, np.float64)[:3]
        pos.append(p)
        nrm.append(n)
        idx.append(m.indices.astype(np.int64) + base)
        alb.append(np.broadcast_to(colour, p.shape))
        base += len(p)
    return PropMesh(np.concatenate(pos).astype(np.float32), np.concatenate(nrm).astype(np.float32),
                    np.concatenate(idx).astype(np.int32), np.concatenate(alb).astype(np.float32))


def prop_meshes(scene) -> dict[int, PropMesh]:
    """[[occluder]] index -> PropMesh of every kind = "prop" entry of `scene`."""
    from baker.scene import PropOccluder

    return {i: load_prop_mesh(o.mesh, o.scale) for i, o in enumerate(scene.occluders) if isinstance(o, PropOccluder)}


def prop_margin(occ, scene, box: np.ndarray) -> float:
    """The influence margin of prop entry `occ` in `scene` (metres, see the module docstring)."""
    if occ.influence is not None:
        return float(occ.influence)
    if scene.shadows.influence is not None:
        return float(scene.shadows.influence)
    return PROP_MARGIN * float(np.max(box[1] - box[0]))


def grid_layout(box: np.ndarray, margin: float, resolution: int) -> tuple[np.ndarray, float, tuple[int, int, int]]:
    """(origin (3,) first cell centre, spacing, (nx, ny, nz)) of the grid over box (2, 3) + margin."""
    if resolution < 2:
        raise DirlightError(f"prop grid resolution must be at least 2, got {resolution}")
    lo, hi = np.asarray(box[0], np.float64) - margin, np.asarray(box[1], np.float64) + margin
    extent = np.maximum(hi - lo, 1e-9)
    spacing = float(extent.max()) / resolution
    count = np.maximum(np.ceil(extent / spacing - 1e-9).astype(int), 2)
    if int(np.prod(count)) > MAX_CELLS:
        raise DirlightError(f"prop grid of {count.tolist()} cells exceeds {MAX_CELLS}: lower the resolution")
    centre = 0.5 * (lo + hi)
    origin = centre - 0.5 * (count - 1) * spacing
    return origin, spacing, (int(count[0]), int(count[1]), int(count[2]))


def cell_centres(origin: np.ndarray, spacing: float, shape: tuple[int, int, int]) -> np.ndarray:
    """(nz * ny * nx, 3) cell centres, x fastest ([z, y, x] order)."""
    nx, ny, nz = shape
    z, y, x = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return origin + spacing * np.stack([x, y, z], -1).reshape(-1, 3)


_TRIS: np.ndarray | None = None  # the prop being baked, inherited by forked workers


def _chunk_task(args: tuple) -> tuple[int, dict]:
    from baker.propcones import prop_cones

    k, points, rays, seed = args
    assert _TRIS is not None
    return k, prop_cones(_TRIS, points, rays=rays, seed=seed * 1_000_003 + k)


def _cluster_task(tris: np.ndarray, task: tuple) -> tuple[int, dict]:
    """On a Dask worker (baker.cluster): one chunk of bake_volume."""
    from baker.propcones import prop_cones

    k, points, rays, seed = task
    return k, prop_cones(tris, points, rays=rays, seed=seed * 1_000_003 + k)


def bake_volume(mesh: PropMesh, margin: float, resolution: int = DEFAULT_RESOLUTION, rays: int = DEFAULT_RAYS,
                seed: int = 0, workers: int = 1, owner: int = 0, cluster=None) -> tuple[PropVolume, dict]:
    """One prop's volume and its stats ({"cells", "rays", "seconds", "bytes", "inside"}); on
    `workers` forked processes, or on a Dask cluster (a baker.cluster.DaskPool)."""
    global _TRIS
    from scipy.ndimage import distance_transform_edt

    t0 = time.perf_counter()
    box = mesh.bounds()
    origin, spacing, shape = grid_layout(box, margin, resolution)
    points = cell_centres(origin, spacing, shape)
    chunks = [(k, points[s:s + CHUNK_CELLS], rays, seed) for k, s in enumerate(range(0, len(points), CHUNK_CELLS))]
    _TRIS = mesh.triangles
    try:
        if cluster is not None:
            parts = dict(cluster.map(_cluster_task, mesh.triangles, chunks, what="prop volume"))
        elif workers > 1 and len(chunks) > 1:
            with forking.fork_pool(min(workers, len(chunks))) as pool:
                parts = dict(pool.imap_unordered(_chunk_task, chunks))
        else:
            parts = dict(map(_chunk_task, chunks))
    finally:
        _TRIS = None
    res = {key: np.concatenate([parts[k][key] for k in range(len(chunks))]) for key in ("mean", "fraction", "inside")}
    nx, ny, nz = shape
    cone = np.concatenate([res["mean"], res["fraction"][:, None]], 1).reshape(nz, ny, nx, 4)
    inside = res["inside"].reshape(nz, ny, nx)
    if inside.any() and not inside.all():
        _, nearest = distance_transform_edt(inside, return_indices=True)
        cone = cone[tuple(nearest)]
    vol = PropVolume(owner=owner, origin=origin, spacing=spacing, cone=cone.astype(np.float32), inside=inside,
                     box=box, margin=float(margin))
    seconds = time.perf_counter() - t0
    return vol, {"cells": int(len(points)), "shape": list(shape), "rays": int(len(points) * rays),
                 "seconds": round(seconds, 3), "bytes": vol.nbytes, "inside": int(inside.sum())}


def bake_props(scene, resolution: int = DEFAULT_RESOLUTION, rays: int = DEFAULT_RAYS, seed: int = 0,
               workers: int = 1, log=None, cluster=None) -> tuple[list[PropVolume], dict]:
    """Every prop of `scene` -> (volumes, stats {"props": [per-prop stats], "seconds"})."""
    vols, stats = [], []
    t0 = time.perf_counter()
    for i, mesh in prop_meshes(scene).items():
        occ = scene.occluders[i]
        vol, st = bake_volume(mesh, prop_margin(occ, scene, mesh.bounds()), resolution, rays, seed, workers, owner=i,
                               cluster=cluster)
        vols.append(vol)
        stats.append({"mesh": occ.mesh.name, **st})
        if log is not None:
            log(f"prop {occ.mesh.name}: {'x'.join(map(str, st['shape']))} cells, {st['rays'] / 1e6:.1f} M rays, "
                f"{st['seconds']:.1f} s, {st['bytes'] / 1024:.0f} KiB")
    return vols, {"props": stats, "seconds": round(time.perf_counter() - t0, 3), "resolution": resolution,
                  "rays": rays}


def write(path, volumes: list[PropVolume]) -> None:
    """props.npz: per prop k the arrays owner_k, origin_k (3,), spacing_k, cone_k (nz, ny, nx, 4)
    float16, inside_k (nz, ny, nx) uint8, box_k (2, 3), margin_k."""
    arrays = {"count": np.array(len(volumes), np.int32)}
    for k, v in enumerate(volumes):
        arrays |= {f"owner_{k}": np.array(v.owner, np.int32), f"origin_{k}": v.origin, f"spacing_{k}": np.array(v.spacing),
                   f"cone_{k}": v.cone.astype(np.float16), f"inside_{k}": v.inside.astype(np.uint8),
                   f"box_{k}": v.box, f"margin_{k}": np.array(v.margin)}
    np.savez_compressed(path, **arrays)


def read(path) -> list[PropVolume]:
    """props.npz -> volumes; ValueError when its arrays disagree."""
    out = []
    with np.load(path) as z:
        for k in range(int(z["count"])):
            cone, inside = z[f"cone_{k}"].astype(np.float32), z[f"inside_{k}"].astype(bool)
            if cone.shape != inside.shape + (4,):
                raise ValueError(f"prop {k}: cone {cone.shape} and occupancy {inside.shape} disagree")
            out.append(PropVolume(int(z[f"owner_{k}"]), z[f"origin_{k}"], float(z[f"spacing_{k}"]), cone, inside,
                                  z[f"box_{k}"], float(z[f"margin_{k}"])))
    return out


def sample(vol: PropVolume, points: np.ndarray, grid: np.ndarray | None = None) -> np.ndarray:
    """numpy twin of the pass's LINEAR, CLAMP_TO_EDGE lookup of the cone texture (or of `grid`
    (nz, ny, nx, c), e.g. the occupancy) at prop-frame points (m, 3) -> (m, 4) (or (m, c))."""
    values = vol.cone if grid is None else np.asarray(grid, np.float64).reshape(vol.inside.shape + (-1,))
    nx, ny, nz = vol.shape
    g = (np.asarray(points, np.float64) - vol.origin) / vol.spacing
    g = np.clip(g, 0.0, np.array([nx - 1, ny - 1, nz - 1], np.float64))
    i0 = np.minimum(np.floor(g).astype(int), np.array([nx - 2, ny - 2, nz - 2]))
    t = g - i0
    out = np.zeros((len(g), values.shape[-1]))
    for dz in (0, 1):
        for dy in (0, 1):
            for dx in (0, 1):
                w = ((t[:, 0] if dx else 1 - t[:, 0]) * (t[:, 1] if dy else 1 - t[:, 1])
                     * (t[:, 2] if dz else 1 - t[:, 2]))
                out += w[:, None] * values[i0[:, 2] + dz, i0[:, 1] + dy, i0[:, 0] + dx]
    return out


def cone_of(sampled: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(m, 4) texture values -> (axis (m, 3) unit, cos_aperture (m,)); an empty cone points up."""
    m = np.asarray(sampled, np.float64)
    length = np.linalg.norm(m[:, :3], axis=1, keepdims=True)
    axis = np.where(length > 1e-12, m[:, :3] / np.maximum(length, 1e-30), [0.0, 1.0, 0.0])
    return axis, np.clip(1.0 - 2.0 * m[:, 3], -1.0, 1.0)


def prop_visibility(vol: PropVolume, matrix: np.ndarray, p: np.ndarray, n: np.ndarray, d: np.ndarray,
                    cone_rad: float, influence: float | None = None,
                    method: str = "exact") -> tuple[np.ndarray, np.ndarray]:
    """numpy twin of shaders/props.glsl: (ambient, directional) visibility (m,) each at world points
    p (m, 3) with unit normals n (m, 3) and light directions d (m, 3), for the prop placed by the
    rigid `matrix`; influence defaults to the baked margin (and never exceeds it)."""
    from baker.occlusion import FADE_START, _smoothstep, box_distance, cone_ao, cone_directional_visibility

    m = np.asarray(matrix, np.float64)
    rot_t = m[:3, :3].T
    q = (np.asarray(p, np.float64) - m[:3, 3]) @ rot_t.T
    reach = vol.margin if influence is None else min(influence, vol.margin)
    fade = 1.0 - _smoothstep(FADE_START * reach, reach, box_distance(q, vol.box[0], vol.box[1]))
    inside = sample(vol, q, vol.inside.astype(np.float64))[:, 0] > 0.5
    c = sample(vol, q)
    axis, cos = cone_of(c)
    empty = (c[:, 3] <= 0.0) | (np.linalg.norm(c[:, :3], axis=1) <= 1e-6)
    amb = 1.0 - fade * cone_ao(np.asarray(n) @ rot_t.T, axis, cos)
    dirv = 1.0 - fade * (1.0 - cone_directional_visibility(np.asarray(d) @ rot_t.T, axis, cos, cone_rad, method))
    amb = np.where(empty | (fade <= 0), 1.0, amb)
    dirv = np.where(empty | (fade <= 0), 1.0, dirv)
    amb = np.where(inside & (fade > 0), 0.0, amb)
    dirv = np.where(inside & (fade > 0), 0.0, dirv)
    return np.clip(amb, 0.0, 1.0), np.clip(dirv, 0.0, 1.0)


def rigid(matrix: np.ndarray, scale) -> np.ndarray:
    """A prop's model matrix (4, 4), R S | t (baker/occluders.py), -> its rigid part R | t, which
    places the prop frame (the scale is baked into the mesh and the volume)."""
    m = np.array(matrix, np.float64)
    m[:3, :3] = m[:3, :3] / np.asarray(scale, np.float64)[None, :]
    return m
