"""SH L2 irradiance probes: a grid over the scene that lights what has no lightmap (docs/design.md §3.11).

Dynamic objects (characters, props) carry no lightmap; the viewer lights them from this grid.
Each probe projects the radiance arriving from the whole sphere onto L2 SH (9 x RGB, the basis
and order of baker/sh.py):
  rays     a Fibonacci sphere of `samples` directions, turned by a random rotation per probe
           (seeded per chunk, so the grid does not depend on the worker count); weight 4 pi / k;
  miss     sees the sky;
  hit      a front face sees the surface's diffuse exitant radiance albedo / pi x E + emission,
           with E the irradiance at the hit's shading normal from the finished (stitched) SH
           lightmap, read bilinearly at the hit's lightmap UV; a back face carries nothing;
  direct   the sun (cone of its angular diameter, shadow rays) and the punctual lights are added
           as deltas with shadow rays, as baker/integrate.py does for texels (a miss does not see
           the sun: the sky radiance excludes it).
Albedo is the bake's bounce albedo (integrate.bounce_albedo), so a probe sees a surface exactly
as the lightmap's last bounce did.

Placement: the scene's bounding box, cut into cells of about `spacing` metres (per axis the
extent / ceil(extent / spacing), so the grid fits the box exactly), one probe at each cell centre
(half a cell inside the box: no probe sits on the outer floor or walls); at most MAX_PROBES,
coarsening the spacing evenly when the box needs more. The [[occluder]] paths are not used to
bound the grid: they are not validated yet, props and spheres have none, and 1 m probes over the
whole courtyard are 2420 probes, 1.0-1.6 s of a 16-24 s bake (one process, shared 2-core machine).

Probes inside geometry see the back faces of closed meshes (integrate.BACKFACE_REJECT of their
rays or more): they are marked invalid and filled with the mean of their filled 26-neighbours,
layer by layer outwards from the valid ones, so trilinear lookups next to a wall do not blend in
black. Without any valid probe the whole grid is zero.

ProbeGrid.sample is the numpy twin of a GL 3D texture lookup (LINEAR, CLAMP_TO_EDGE) at
uvw = ((p - origin) / spacing + 0.5) / (nx, ny, nz), the array (nz, ny, nx) being its
(depth, height, width) layout.

This module imports only numpy-level baker modules at the top: the bake-folder reader (and so the
viewer) loads ProbeGrid without the ray tracer's compiled kernels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from baker import forking, sh
from baker.sampling import stratified, to_world, uniform_cone
from baker.scene import Light, Sky, Sun

if TYPE_CHECKING:  # the ray tracer and the geometry are the bake's: the bake folder's reader needs neither
    from baker.geometry import Triangles
    from baker.scene import Scene
    from baker.tracer import Tracer

MAX_PROBES = 4096  # probes per grid; more coarsens the spacing
CHUNK_PROBES = 64  # probes per worker task; ~65k rays at 1024 samples
# rays below which the probes run in the bake's own process. Two forked workers beat it from two
# chunks up: courtyard (2.6 M rays) 1.15 -> 0.69 s, street (3.0 M) 1.38 -> 0.81 s, room (0.66 M)
# 0.33 -> 0.24 s; a fork costs ~0.02 s (this machine, 2 cores)
PARALLEL_RAYS = 100_000
FILE = "probes.npz"  # in the bake folder


@dataclass
class ProbeGrid:
    """An axis-aligned grid of SH L2 radiance probes.

    origin (3,) float64 world position of probe [0, 0, 0], metres; spacing (3,) float64 metres
    between neighbouring probes along x, y, z (> 0); sh (nz, ny, nx, 9, 3) float32 incident-
    radiance SH per probe (baker/sh.py basis); valid (nz, ny, nx) bool, False where the probe sat
    inside geometry and its value was filled from its neighbours. Probe [k, j, i] lies at
    origin + (i, j, k) * spacing.
    """

    origin: np.ndarray
    spacing: np.ndarray
    sh: np.ndarray
    valid: np.ndarray
    # the sun layer (docs/sun.md): the sun's direct share of sh (nz, ny, nx, 9, 3) and its
    # visibility from each probe (nz, ny, nx) in [0, 1]; None in scenes without a sun
    sun_sh: np.ndarray | None = None
    sun_visibility: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.origin = np.asarray(self.origin, np.float64).reshape(3)
        self.spacing = np.asarray(self.spacing, np.float64).reshape(3)
        self.sh = np.asarray(self.sh, np.float32)
        self.valid = np.asarray(self.valid, bool)
        if self.sh.ndim != 5 or self.sh.shape[3:] != (sh.N_COEFFS, 3) or min(self.sh.shape[:3]) < 1:
            raise ValueError(f"probe sh must be (nz, ny, nx, 9, 3), got {self.sh.shape}")
        if self.valid.shape != self.sh.shape[:3]:
            raise ValueError(f"probe valid must be {self.sh.shape[:3]}, got {self.valid.shape}")
        if not (np.all(self.spacing > 0) and np.all(np.isfinite(self.spacing)) and np.all(np.isfinite(self.origin))):
            raise ValueError(f"probe spacing must be finite and > 0, origin finite: {self.spacing}, {self.origin}")
        if (self.sun_sh is None) != (self.sun_visibility is None):
            raise ValueError("probe sun_sh and sun_visibility come together")
        if self.sun_sh is not None:
            self.sun_sh = np.asarray(self.sun_sh, np.float32)
            self.sun_visibility = np.asarray(self.sun_visibility, np.float32)
            if self.sun_sh.shape != self.sh.shape or self.sun_visibility.shape != self.sh.shape[:3]:
                raise ValueError(f"probe sun layer shapes {self.sun_sh.shape}, {self.sun_visibility.shape} "
                                 f"do not match sh {self.sh.shape}")

    def layer(self, sun_layer: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """The SH the viewer uploads and the sun visibility beside it: with the sun layer the SH
        without the sun's direct light (the viewer adds the sun per pixel), else all of it and None."""
        if sun_layer and self.sun_sh is not None:
            return self.sh - self.sun_sh, self.sun_visibility
        return self.sh, None

    @property
    def shape(self) -> tuple[int, int, int]:
        """(nx, ny, nz) probes along x, y, z."""
        nz, ny, nx = self.sh.shape[:3]
        return nx, ny, nz

    @property
    def count(self) -> int:
        return int(np.prod(self.sh.shape[:3]))

    def positions(self) -> np.ndarray:
        """(nz, ny, nx, 3) world position of every probe."""
        nx, ny, nz = self.shape
        k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
        return self.origin + np.stack([i, j, k], -1) * self.spacing

    def sample(self, points: np.ndarray) -> np.ndarray:
        """points (n, 3) -> (n, 9, 3) float32 SH, trilinear between the 8 surrounding probes;
        points outside the grid take the value at the nearest point of the grid's box."""
        p = np.asarray(points, np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be (n, 3), got {p.shape}")
        dims = np.array(self.shape)
        g = np.clip((p - self.origin) / self.spacing, 0, dims - 1)
        i0 = np.minimum(np.floor(g), np.maximum(dims - 2, 0)).astype(np.int64)
        f = g - i0
        i1 = np.minimum(i0 + 1, dims - 1)
        out = np.zeros((len(p), sh.N_COEFFS, 3))
        for cz in (0, 1):
            z, wz = (i1[:, 2], f[:, 2]) if cz else (i0[:, 2], 1 - f[:, 2])
            for cy in (0, 1):
                y, wy = (i1[:, 1], f[:, 1]) if cy else (i0[:, 1], 1 - f[:, 1])
                for cx in (0, 1):
                    x, wx = (i1[:, 0], f[:, 0]) if cx else (i0[:, 0], 1 - f[:, 0])
                    out += (wx * wy * wz)[:, None, None] * self.sh[z, y, x]
        return out.astype(np.float32)

    def irradiance(self, points: np.ndarray, normals: np.ndarray) -> np.ndarray:
        """points (n, 3), unit normals (n, 3) -> (n, 3) irradiance E(n) of the sampled SH
        (Ramamoorthi & Hanrahan 2001 cosine lobe, A_hat = pi, 2 pi / 3, pi / 4: baker.sh)."""
        nrm = np.asarray(normals, np.float64)
        if nrm.shape != np.shape(points):
            raise ValueError(f"normals must match points {np.shape(points)}, got {nrm.shape}")
        return sh.irradiance(self.sample(points).astype(np.float64), nrm).astype(np.float32)


# ---------------------------------------------------------------- placement
def grid_layout(lo: np.ndarray, hi: np.ndarray, spacing: float,
                max_probes: int = MAX_PROBES) -> tuple[np.ndarray, np.ndarray, tuple[int, int, int]]:
    """The box lo..hi (3,) cut into cells of at most `spacing` metres, a probe at each centre ->
    origin (3,), spacing per axis (3,), shape (nx, ny, nz) with nx * ny * nz <= max_probes.

    An axis thinner than one cell gets one probe at its middle (its spacing is then nominal)."""
    lo, hi = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    if lo.shape != (3,) or hi.shape != (3,) or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise ValueError(f"bounds must be two finite (3,) points, got {lo}, {hi}")
    if not (math.isfinite(spacing) and spacing > 0) or max_probes < 1:
        raise ValueError(f"spacing must be > 0 and max_probes >= 1, got {spacing}, {max_probes}")
    extent = np.maximum(hi - lo, 0)
    s = float(spacing)
    for _ in range(64):  # each step grows s by >= 1%: far more than any real scene needs
        dims = np.maximum(1, np.ceil(extent / s - 1e-9)).astype(np.int64)
        if dims.prod() <= max_probes:
            break
        s *= max(1.01, (dims.prod() / max_probes) ** (1 / 3))
    else:
        dims = np.ones(3, np.int64)
    step = np.where(extent > 0, extent / dims, s)
    origin = np.where(extent > 0, lo + step / 2, lo)
    return origin, step, (int(dims[0]), int(dims[1]), int(dims[2]))


# ---------------------------------------------------------------- tracing
def fibonacci_sphere(k: int) -> np.ndarray:
    """(k, 3) unit directions, evenly spread over the sphere (equal-area Fibonacci lattice)."""
    i = np.arange(k) + 0.5
    z = 1 - 2 * i / k
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)


def random_rotations(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3, 3) rotation matrices, uniform over SO(3) (Shoemake 1992, uniform unit quaternions)."""
    u1, u2, u3 = rng.random((3, n))
    a, b = np.sqrt(1 - u1), np.sqrt(u1)
    x, y, z, w = a * np.sin(2 * np.pi * u2), a * np.cos(2 * np.pi * u2), b * np.sin(2 * np.pi * u3), b * np.cos(2 * np.pi * u3)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
    ], 1)


@dataclass
class ProbeWork:
    """Everything a probe worker needs; inherited by fork, the tracer is built once per process.

    sh_map (H, W, 9, 3) float32 the finished SH lightmap; albedo (T, 3) float32 bounce albedo / pi
    per triangle (radiance out per irradiance in); emission (T, 3) float32 emitted radiance;
    samples sphere rays per probe; light_samples shadow rays to the sun cone per probe."""

    tris: Triangles
    sh_map: np.ndarray
    albedo: np.ndarray
    emission: np.ndarray
    sky: Sky | None
    sun: Sun | None
    lights: list[Light]
    samples: int
    light_samples: int
    seed: int
    tracer: Tracer | None = None

    def get_tracer(self) -> Tracer:
        if self.tracer is None:
            self.tracer = self.tris.tracer()  # alpha holes, as the texels' rays
        return self.tracer

    def __getstate__(self) -> dict:
        """Pickled without the tracer (an embree scene cannot be): a Dask worker may hand this
        object on to another worker after a task has traced with it."""
        return {**self.__dict__, "tracer": None}


def make_work(scene: Scene, tris: Triangles, sh_map: np.ndarray, albedo: np.ndarray, samples: int,
              light_samples: int, seed: int = 0, tracer: Tracer | None = None) -> ProbeWork:
    """The probe context of a baked scene: tris traced (their uv1 index sh_map (H, W, 9, 3)),
    albedo (T, 3) the bake's bounce albedo (integrate.bounce_albedo), the scene's sky, sun,
    punctual lights and emission."""
    emission = np.stack([m.emission for m in scene.materials] or [np.zeros(3)]).astype(np.float32)[tris.material]
    return ProbeWork(tris=tris, sh_map=np.asarray(sh_map, np.float32),
                     albedo=(np.asarray(albedo, np.float64) / np.pi).astype(np.float32), emission=emission,
                     sky=scene.sky, sun=scene.sun, lights=scene.lights, samples=int(samples),
                     light_samples=int(light_samples), seed=int(seed), tracer=tracer)


def trace(w: ProbeWork, points: np.ndarray, chunk: int = 0) -> tuple[np.ndarray, np.ndarray, int]:
    """Incident radiance at points (n, 3) projected to SH -> sh (n, 9, 3) float32, the fraction
    of sphere rays that hit a back face of a closed mesh (n,), and the rays cast."""
    return trace_layers(w, points, chunk)[:3]


def shade_rays(w: ProbeWork, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Radiance along rays (m, 3) from the baked scene -> (m, 3) float32 and (m,) bool "hit the
    back face of a closed mesh": a front face is albedo / pi E(n) + emission from the SH lightmap,
    the back of a split double-sided triangle is seen through its twin's texels (baker/sides.py),
    a miss sees the sky. The probes' and the reflection probes' (baker/reflections.py) shading."""
    from baker.integrate import bilinear  # the compiled kernels: bake side only

    flat = np.ascontiguousarray(dirs, np.float32)
    hits = w.get_tracer().intersect(origins, flat)  # (float32 there)
    prim = np.where(hits["geomID"] >= 0, hits["primID"], -1)
    rad = np.zeros((len(flat), 3), np.float32)
    miss = prim < 0
    if w.sky is not None:
        rad[miss] = w.sky.radiance(flat[miss])
    hit = np.nonzero(~miss)[0]
    tri = prim[hit]
    front = np.einsum("mc,mc->m", w.tris.face_normal[tri], flat[hit]) < 0
    back = np.zeros(len(flat), bool)
    back[hit] = ~front & w.tris.closed[tri]
    twin_uv1, has_twin = w.tris.back_uv1()
    seen = front | has_twin[tri]
    hit, tri, front = hit[seen], tri[seen], front[seen]
    if len(hit):
        u, v = hits["u"][hit], hits["v"][hit]
        bary = np.stack([1 - u - v, u, v], 1)[:, None]  # (m, 1, 3)
        uv = np.matmul(bary, np.where(front[:, None, None], w.tris.uv1[tri], twin_uv1[tri]))[:, 0]
        nrm = np.matmul(bary, w.tris.normals[tri])[:, 0] * np.where(front, 1, -1).astype(np.float32)[:, None]
        nrm /= np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), np.float32(1e-12))
        hh, ww = w.sh_map.shape[:2]
        coeffs = bilinear(w.sh_map.reshape(hh, ww, -1), uv).reshape(-1, sh.N_COEFFS, 3)
        e = np.maximum(np.matmul((sh.basis(nrm) * sh.A_HAT).astype(np.float32)[:, None], coeffs)[:, 0], 0)
        rad[hit] = w.albedo[tri] * e + w.emission[tri]
    return rad, back


def trace_layers(w: ProbeWork, points: np.ndarray, chunk: int = 0) -> tuple:
    """trace() and the sun layer: + the sun's direct share of sh (n, 9, 3) and its visibility
    from each point (n,) (zeros without a sun)."""
    from baker.integrate import _punctual_falloff  # the compiled kernels: bake side only

    tr = w.get_tracer()
    before = tr.rays_cast
    rng = np.random.default_rng([w.seed, 3, chunk])
    p = np.asarray(points, np.float64)
    n, k = len(p), w.samples
    # float32 from here to the projection: the lookups are memory-bound (float64 doubles their cost)
    dirs = np.matmul(random_rotations(rng, n), fibonacci_sphere(k).T).transpose(0, 2, 1).astype(np.float32)
    flat = dirs.reshape(-1, 3)
    rad, back = shade_rays(w, np.repeat(p, k, 0), flat)
    basis = sh.basis(dirs)  # (n, k, 9)
    out = np.matmul(basis.transpose(0, 2, 1), rad.reshape(n, k, 3)).astype(np.float64) * (4 * np.pi / k)

    sun_sh, sun_vis = np.zeros_like(out), np.zeros(n)
    if w.sun is not None and w.sun.irradiance.max() > 0:
        cos_max = math.cos(math.radians(w.sun.angular_diameter_deg) / 2)
        m = w.light_samples
        sd = to_world(uniform_cone(stratified(rng, n, m), cos_max), np.broadcast_to(w.sun.direction, (n, 3)).copy())
        vis = ~tr.occluded(np.repeat(p, m, 0), sd.reshape(-1, 3)).reshape(n, m)
        # uniform in the cone: its radiance integral is E_sun 2 / (1 + cos_max) (integrate.direct)
        weight = vis * (2 / (1 + cos_max) / m)
        sun_sh = np.einsum("nkj,nk->nj", sh.basis(sd), weight)[:, :, None] * w.sun.irradiance
        sun_vis = vis.mean(1)
        out += sun_sh
    for light in w.lights:
        to_l = light.position[None] - p
        d2 = np.maximum(np.einsum("nc,nc->n", to_l, to_l), 1e-12)
        dist = np.sqrt(d2)
        ld = to_l / dist[:, None]
        vis = ~tr.occluded(p, to_l, np.full(n, 1 - 1e-4))
        out += sh.basis(ld)[:, :, None] * (vis * _punctual_falloff(light, ld, dist) / d2)[:, None, None] * light.intensity
    return (out.astype(np.float32), back.reshape(n, k).mean(1), tr.rays_cast - before,
            sun_sh.astype(np.float32), sun_vis.astype(np.float32))


_WORK: ProbeWork | None = None  # set in the parent before fork; inherited by the workers
_POINTS: np.ndarray | None = None


def _task(args: tuple[int, int, int]) -> tuple:
    chunk, start, stop = args
    assert _WORK is not None and _POINTS is not None
    return (start, *trace_layers(_WORK, _POINTS[start:stop], chunk))


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent (as baker.bake's workers do)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _cluster_task(shared: tuple, task: tuple[int, int, int]) -> tuple:
    """On a Dask worker (baker.cluster): one chunk of trace_all. shared: (ProbeWork, points (n, 3),
    bake_tracer: a function -> the worker's bake tracer or None); that tracer when the worker holds
    one (the same triangles), else one built once per worker."""
    w, points, bake_tracer = shared
    if w.tracer is None:  # cached on the shared object: ProbeWork pickles without it (another worker may fetch it)
        w.tracer = bake_tracer() or w.tris.tracer()
    chunk, start, stop = task
    return (start, *trace_layers(w, points[start:stop], chunk))


def trace_all(w: ProbeWork, points: np.ndarray, workers: int = 1, progress=None,
              parallel_rays: int | None = None, cluster=None) -> tuple[np.ndarray, np.ndarray, int, np.ndarray, np.ndarray]:
    """trace_layers() over points (n, 3) in chunks of CHUNK_PROBES, on `workers` forked processes
    when there is more than one chunk and at least `parallel_rays` (default PARALLEL_RAYS, read
    at the call) sphere rays, or on a Dask
    cluster (a baker.cluster.DaskPool); the result does not depend on the worker count.
    progress(probes) is called as chunks finish.
    -> sh (n, 9, 3), backface fraction (n,), rays, sun_sh (n, 9, 3), sun visibility (n,)."""
    global _WORK, _POINTS
    n = len(points)
    out = np.zeros((n, sh.N_COEFFS, 3), np.float32)
    sun_out = np.zeros((n, sh.N_COEFFS, 3), np.float32)
    sun_vis = np.zeros(n, np.float32)
    back = np.zeros(n)
    tasks = [(c, s, min(s + CHUNK_PROBES, n)) for c, s in enumerate(range(0, n, CHUNK_PROBES))]
    min_rays = PARALLEL_RAYS if parallel_rays is None else parallel_rays
    _WORK, _POINTS = w, np.asarray(points, np.float64)
    pool = None
    try:
        if cluster is not None:
            results = cluster.map(_cluster_task, (replace(w, tracer=None), _POINTS, cluster.bake_tracer), tasks,
                                  what="probes")
        elif workers > 1 and len(tasks) > 1 and n * w.samples >= min_rays:
            pool = forking.fork_pool(min(workers, len(tasks)), initializer=_ignore_sigint)
            results = pool.imap_unordered(_task, tasks)
        else:
            results = map(_task, tasks)
        rays = 0
        for start, o, b, r, so, sv in results:
            out[start : start + len(o)] = o
            back[start : start + len(o)] = b
            sun_out[start : start + len(o)] = so
            sun_vis[start : start + len(o)] = sv
            rays += r
            if progress is not None:
                progress(len(o))
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
        _WORK = _POINTS = None
    return out, back, rays, sun_out, sun_vis


# ---------------------------------------------------------------- invalid probes
_NEIGHBOURS = [(dz, dy, dx) for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1) if (dz, dy, dx) != (0, 0, 0)]


def fill_invalid(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """values (nz, ny, nx, ...) and valid (nz, ny, nx) bool -> a copy whose invalid probes hold the
    mean of their already known 26-neighbours, filled one layer outwards per step from the valid
    ones; all zero when no probe is valid."""
    valid = np.asarray(valid, bool)
    out = np.array(values, np.float64)
    if not valid.any():
        return np.zeros_like(out).astype(np.asarray(values).dtype)
    known = valid.copy()
    pad = [(1, 1)] * 3
    for _ in range(sum(valid.shape)):  # each step fills a layer: the grid's diameter bounds it
        if known.all():
            break
        vals = np.pad(out * known[(...,) + (None,) * (out.ndim - 3)], pad + [(0, 0)] * (out.ndim - 3))
        kn = np.pad(known, pad).astype(np.float64)
        total = np.zeros_like(out)
        count = np.zeros(valid.shape)
        nz, ny, nx = valid.shape
        for dz, dy, dx in _NEIGHBOURS:
            sl = (slice(1 + dz, 1 + dz + nz), slice(1 + dy, 1 + dy + ny), slice(1 + dx, 1 + dx + nx))
            total += vals[sl]
            count += kn[sl]
        new = ~known & (count > 0)
        out[new] = total[new] / count[new][(...,) + (None,) * (out.ndim - 3)]
        known |= new
    return out.astype(np.asarray(values).dtype)


# ---------------------------------------------------------------- the bake stage
def bake_probes(scene: Scene, tris: Triangles, sh_map: np.ndarray, albedo: np.ndarray, spacing: float,
                samples: int, light_samples: int, seed: int = 0, workers: int = 1, tracer: Tracer | None = None,
                progress=None, cluster=None) -> tuple[ProbeGrid, dict]:
    """The probe grid of a baked scene -> (ProbeGrid, stats).

    tris the traced triangles (their uv1 index sh_map), sh_map (H, W, 9, 3) the finished SH
    lightmap, albedo (T, 3) bounce albedo; spacing metres (grid_layout), samples sphere rays per
    probe, light_samples shadow rays per probe to the sun; tracer: one already built for tris in
    this process (reused when the probes run here); cluster: a baker.cluster.DaskPool to run them
    on instead of `workers` processes. stats: count, invalid, seconds, samples,
    rays, shape (nx, ny, nz), spacing (3,)."""
    t0 = time.perf_counter()
    origin, step, dims = grid_layout(*scene.bounds(), spacing)
    work = make_work(scene, tris, sh_map, albedo, samples, light_samples, seed, tracer)
    nx, ny, nz = dims
    grid = ProbeGrid(origin, step, np.zeros((nz, ny, nx, sh.N_COEFFS, 3), np.float32), np.ones((nz, ny, nx), bool))
    coeffs, back, rays, sun_coeffs, sun_vis = trace_all(work, grid.positions().reshape(-1, 3), workers, progress,
                                                             cluster=cluster)
    from baker.integrate import BACKFACE_REJECT

    valid = (back < BACKFACE_REJECT).reshape(nz, ny, nx)
    shape = (nz, ny, nx, sh.N_COEFFS, 3)
    has_sun = scene.sun is not None and float(np.max(scene.sun.irradiance)) > 0
    grid = ProbeGrid(origin, step, fill_invalid(coeffs.reshape(shape), valid), valid,
                     fill_invalid(sun_coeffs.reshape(shape), valid) if has_sun else None,
                     fill_invalid(sun_vis.reshape(shape[:3]), valid) if has_sun else None)
    stats = {"count": grid.count, "invalid": int((~valid).sum()), "seconds": round(time.perf_counter() - t0, 3),
             "samples": int(samples), "rays": int(rays), "shape": list(dims), "spacing": [round(float(s), 6) for s in step]}
    return grid, stats


def summary(stats: dict) -> str:
    """The bake log's one line for the probe stage."""
    nx, ny, nz = stats["shape"]
    sp = ", ".join(f"{s:.2f}" for s in stats["spacing"])
    return (f"probes: {stats['count']} ({nx}x{ny}x{nz}, spacing {sp} m), {stats['invalid']} inside geometry "
            f"(filled), {stats['samples']} rays each, {stats['seconds']:.1f} s")


# ---------------------------------------------------------------- bake folder
def write(path, grid: ProbeGrid) -> None:
    """The grid as probes.npz: origin (3,), spacing (3,), shape (3,) int32 (nx, ny, nz),
    sh (nz, ny, nx, 9, 3) float32, valid (nz, ny, nx) bool; with a sun, sun_sh (nz, ny, nx, 9, 3)
    and sun_visibility (nz, ny, nx) float32 (the sun layer)."""
    sun = {} if grid.sun_sh is None else {"sun_sh": grid.sun_sh, "sun_visibility": grid.sun_visibility}
    np.savez_compressed(path, origin=grid.origin, spacing=grid.spacing, shape=np.array(grid.shape, np.int32),
                        sh=grid.sh.astype(np.float32), valid=grid.valid, **sun)


def read(path) -> ProbeGrid:
    """probes.npz -> ProbeGrid; ValueError when its arrays disagree."""
    with np.load(path) as z:
        sun = (z["sun_sh"], z["sun_visibility"]) if "sun_sh" in z.files else (None, None)
        grid = ProbeGrid(z["origin"], z["spacing"], z["sh"], z["valid"], *sun)
        if tuple(int(s) for s in z["shape"]) != grid.shape:
            raise ValueError(f"probe shape {z['shape'].tolist()} does not match its sh {grid.sh.shape}")
    return grid
