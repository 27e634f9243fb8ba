"""Baked reflection probes for glossy surfaces (docs/reflections.md).

A probe is a point that the scene names ([[reflection_probe]], baker/scene.py) with a box around
it. The bake captures the baked scene's radiance seen from the point, prefilters it per roughness
for the GGX lobe and stores it with the box; the viewer (shaders/include/reflections.glsl) looks it up
along the parallax-corrected reflection vector and weighs it by the split-sum environment BRDF.

Capture: an octahedral map (Cigolle et al. 2014, "A Survey of Efficient Representations for
Independent Unit Vectors") of `resolution`^2 texels, SUPERSAMPLE^2 jittered embree primary rays per
texel. A front-face hit sees the surface's diffuse exitant radiance albedo / pi x E + emission,
E the irradiance at the hit's shading normal from the finished (stitched) SH lightmap (exactly as
the SH probes of baker/probes.py see it: albedo is the bake's bounce albedo); a miss sees the
sky. The sun's disc is left out: the sun reaches glossy surfaces through the sun layer's own
per-pixel specular (viewer/shading.py shade_sun, with its baked mask), or in the talk's pair
through the directional highlight; the probe sees the sun's light where it lands (the sunlit
floor is in the lightmap).

Prefilter (Karis 2013, "Real Shading in Unreal Engine 4", the split sum): level m of K holds
  L_m(R) = int L(l) D(h) (n.l)+ dl / int D(h) (n.l)+ dl,   n = v = R, h = normalize(R + l),
at roughness r_m = m / (K - 1), as a quadrature over the texels of a source level (box-downsampled
capture at min(2 N_m, PREFILTER_SOURCE) texels a side, each weighed by its solid angle): the
expectation of Karis's importance-sampled loop (pdf D (n.h) / (4 v.h) = D / 4 when n = v).
Level m is N >> m texels a side, K = log2(N) - 1 levels (down to 4 x 4). The environment BRDF
half of the split sum is baker/brdf.py's LUT (A, B): S(v) = F0 A + B.

Irradiance for the normalisation (Unreal's reflection-capture normalisation): each probe's SH L2
radiance projection of its capture (sh, no sun) and the sun's direct share seen from the point
(sun_sh: visibility x E_sun as a delta, baker/sh.py project_delta), which the viewer adds where
its lightmap holds the sun (the talk's pair without the sun layer).

Inside geometry: INSIDE_RAYS rays from the point; at BACKFACE_REJECT back faces of closed meshes
or more the probe is moved to the nearest free spot of MOVE_STEPS (inside its box) or refused,
with one log line either way.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from baker import exr, probes, sh
from baker.color import luminance

if TYPE_CHECKING:
    from baker.geometry import Triangles
    from baker.probes import ProbeWork
    from baker.scene import Scene

FILE = "reflections.json"  # in the bake folder, beside reflection_<i>.exr
SUPERSAMPLE = 2  # jittered rays per texel along each axis of the capture
MIN_LEVEL = 4  # texels a side of the coarsest prefiltered level
PREFILTER_SOURCE = 64  # most texels a side of the source of a prefiltered level
CHUNK = 2048  # output texels per prefilter block (x source texels float32: ~100 MB at 64^2 sources)
INSIDE_RAYS = 256  # rays of the inside-geometry test
MOVE_STEPS = (0.1, 0.2, 0.35, 0.5, 0.75)  # metres: the distances a probe inside geometry may move
GLOSSY_ROUGHNESS = 0.6  # a material at most this rough (factor x its texture's minimum) is glossy
MAX_PROBES = 4  # per scene: one sampler each in the lighting shader


# ---------------------------------------------------------------- octahedral map
def oct_encode(d: np.ndarray) -> np.ndarray:
    """Unit directions (..., 3) -> octahedral map coordinates (..., 2) in [0, 1]^2 (x, z fold; +y up
    is the map's centre)."""
    d = np.asarray(d, np.float64)
    x, y, z = d[..., 0], d[..., 2], d[..., 1]  # the map's z axis is the world's y: up at the centre
    s = np.abs(x) + np.abs(y) + np.abs(z)
    px, py = x / s, y / s
    low = z < 0
    fx = (1 - np.abs(py)) * np.where(px >= 0, 1.0, -1.0)
    fy = (1 - np.abs(px)) * np.where(py >= 0, 1.0, -1.0)
    px, py = np.where(low, fx, px), np.where(low, fy, py)
    return np.stack([px, py], -1) * 0.5 + 0.5


def oct_decode(uv: np.ndarray) -> np.ndarray:
    """(..., 2) in [0, 1]^2 -> (..., 3) unit directions (the inverse of oct_encode) and nothing else."""
    p = np.asarray(uv, np.float64) * 2 - 1
    x, y = p[..., 0], p[..., 1]
    z = 1 - np.abs(x) - np.abs(y)
    low = z < 0
    fx = (1 - np.abs(y)) * np.where(x >= 0, 1.0, -1.0)
    fy = (1 - np.abs(x)) * np.where(y >= 0, 1.0, -1.0)
    x, y = np.where(low, fx, x), np.where(low, fy, y)
    v = np.stack([x, z, y], -1)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def texel_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, n, 3) unit direction at each texel centre (row j = v, column i = u) and (n, n) solid
    angle per texel: the texel's area dx dy on the octahedron |x| + |y| + |z| = 1 seen from its
    centre, dw = dx dy / |q|^3 with q = d / |d|_1 the octahedron's point along d (the folded half
    is a mirror image: the same form), normalised to sum 4 pi."""
    c = (np.arange(n) + 0.5) / n
    u, v = np.meshgrid(c, c)
    d = oct_decode(np.stack([u, v], -1))
    dw = (2.0 / n) ** 2 * np.sum(np.abs(d), -1) ** 3  # 1 / |q|^3 = |d|_1^3 for unit d
    return d, dw * (4 * np.pi / dw.sum())


def level_sizes(resolution: int) -> list[int]:
    """Texels a side of each prefiltered level: resolution, resolution / 2, ..., MIN_LEVEL."""
    out = [int(resolution)]
    while out[-1] > MIN_LEVEL:
        out.append(out[-1] // 2)
    return out


def level_roughness(levels: int) -> np.ndarray:
    """(K,) perceptual roughness of each level: m / (K - 1) (the viewer's lod = roughness (K - 1))."""
    return np.linspace(0.0, 1.0, levels) if levels > 1 else np.zeros(1)


def downsample(img: np.ndarray, size: int) -> np.ndarray:
    """(n, n, C) -> (size, size, C) box mean; n a multiple of size."""
    n = img.shape[0]
    k = n // size
    if k * size != n:
        raise ValueError(f"cannot box-downsample {n} to {size}")
    return img.reshape(size, k, size, k, -1).mean((1, 3))


def bilinear(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(n, n, C) at uv (..., 2) in [0, 1]^2, clamp to edge: the twin of texture() at one level."""
    n = img.shape[0]
    x = np.clip(np.asarray(uv[..., 0], np.float64) * n - 0.5, 0, n - 1)
    y = np.clip(np.asarray(uv[..., 1], np.float64) * n - 0.5, 0, n - 1)
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    x1, y1 = np.minimum(x0 + 1, n - 1), np.minimum(y0 + 1, n - 1)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    return ((img[y0, x0] * (1 - fx) + img[y0, x1] * fx) * (1 - fy) + (img[y1, x0] * (1 - fx) + img[y1, x1] * fx) * fy)


def sample_levels(levels: list[np.ndarray], d: np.ndarray, roughness) -> np.ndarray:
    """The twin of textureLod(map, oct_encode(d), roughness (K - 1)) with trilinear filtering:
    levels [(N_m, N_m, 3)], d (n, 3) unit, roughness (n,) -> (n, 3)."""
    uv = oct_encode(d)
    lod = np.clip(np.asarray(roughness, np.float64), 0, 1) * (len(levels) - 1)
    lo = np.floor(lod).astype(int)
    hi = np.minimum(lo + 1, len(levels) - 1)
    f = (lod - lo)[:, None]
    out = np.zeros((len(uv), 3))
    for m, img in enumerate(levels):
        for sel, w in ((lo == m, 1 - f), (hi == m, f)):
            if sel.any():
                out[sel] += w[sel] * bilinear(img, uv[sel])
    return out


# ---------------------------------------------------------------- prefilter
def ggx_d(nh: np.ndarray, roughness: float) -> np.ndarray:
    """GGX D at n.h for perceptual roughness (alpha = roughness^2, baker/brdf.py)."""
    from baker.brdf import alpha
    from baker.brdf import ggx_d as d

    return d(nh, float(alpha(roughness)))


def prefilter(src: np.ndarray, size: int, roughness: float) -> np.ndarray:
    """Octahedral radiance src (n, n, 3) -> (size, size, 3) prefiltered for the GGX lobe at
    `roughness` with n = v = R (module doc): sum_j L_j D(h_j) (R.l_j)+ dw_j / sum_j D (R.l_j)+ dw_j."""
    src = np.asarray(src, np.float64)
    n = src.shape[0]
    sdirs, sdw = texel_grid(n)
    sdirs = sdirs.reshape(-1, 3).astype(np.float32)
    sdw = sdw.reshape(-1).astype(np.float32)
    s_rad = src.reshape(-1, 3).astype(np.float32)
    odirs = texel_grid(size)[0].reshape(-1, 3).astype(np.float32)
    out = np.zeros((len(odirs), 3))
    for s in range(0, len(odirs), CHUNK):
        c = odirs[s : s + CHUNK] @ sdirs.T  # R.l
        nh = np.sqrt(np.clip((1 + c) * 0.5, 0, 1))  # n.h with n = R, h = normalize(R + l)
        w = (ggx_d(nh, roughness) * np.maximum(c, 0)).astype(np.float32) * sdw
        total = w.sum(1, keepdims=True)
        out[s : s + CHUNK] = (w @ s_rad) / np.maximum(total, 1e-30)
    return out.reshape(size, size, 3).astype(np.float32)


def prefilter_levels(capture: np.ndarray) -> list[np.ndarray]:
    """The capture (N, N, 3) -> its K prefiltered levels [(N >> m, N >> m, 3)], level 0 the
    capture itself (roughness 0: a mirror)."""
    sizes = level_sizes(capture.shape[0])
    rough = level_roughness(len(sizes))
    out = [np.asarray(capture, np.float32)]
    for m in range(1, len(sizes)):
        src_size = min(2 * sizes[m], PREFILTER_SOURCE, capture.shape[0])
        out.append(prefilter(downsample(capture, src_size), sizes[m], float(rough[m])))
    return out


def project_sh(img: np.ndarray) -> np.ndarray:
    """Octahedral radiance (n, n, 3) -> (9, 3) SH radiance coefficients (baker/sh.py basis)."""
    dirs, dw = texel_grid(img.shape[0])
    y = sh.basis(dirs.reshape(-1, 3))
    return np.einsum("nk,nc->kc", y * dw.reshape(-1, 1), img.reshape(-1, 3).astype(np.float64))


def irradiance_luminance(coeffs: np.ndarray) -> np.ndarray:
    """(9, 3) SH radiance -> (9,) luminance coefficients of the irradiance E(n) = sum_k e_k Y_k(n)."""
    return luminance(np.asarray(coeffs, np.float64)) * sh.A_HAT


# ---------------------------------------------------------------- runtime twins (shaders/include/reflections.glsl)
def box_weight(p: np.ndarray, box_min, box_max, blend: float) -> np.ndarray:
    """(n, 3) points -> (n,) influence: 1 inside the box, falling smoothly (smoothstep) to 0 at
    `blend` metres outside it; 0 beyond."""
    p = np.asarray(p, np.float64)
    out = np.maximum(np.maximum(np.asarray(box_min) - p, p - np.asarray(box_max)), 0)
    dist = np.linalg.norm(out, axis=-1)
    t = np.clip(1 - dist / max(blend, 1e-6), 0, 1)
    return t * t * (3 - 2 * t)


def parallax_lookup(p: np.ndarray, r: np.ndarray, box_min, box_max, position) -> tuple[np.ndarray, np.ndarray]:
    """Lagarde & Zanuttini 2012, the twin of reflections.glsl probe_parallax_ratio: the ray p + t r
    (k, 3) leaves the box at t = min over axes of the far slab distance; returns the lookup
    direction normalize(hit - probe position) (k, 3) and the distance ratio t / l (k,), l = |hit -
    probe position| (r and 1 where l is 0). A point outside the box whose ray misses it looks up
    along p - position + r (t clamped to 0). t / l is the ratio of the angle the pixel's lobe
    covers, seen from the probe, to the lobe's own (the distance-based roughness)."""
    p, r = np.asarray(p, np.float64), np.asarray(r, np.float64)
    rs = np.where(r >= 0, 1.0, -1.0) * np.maximum(np.abs(r), 1e-8)
    tf = np.maximum((np.asarray(box_min) - p) / rs, (np.asarray(box_max) - p) / rs)
    t = np.maximum(tf.min(-1), 0.0)
    d = p + t[..., None] * r - np.asarray(position, np.float64)
    length = np.linalg.norm(d, axis=-1)
    far = length > 1e-6
    safe = np.maximum(length, 1e-12)
    return np.where(far[..., None], d / safe[..., None], r), np.where(far, t / safe, 1.0)


# ---------------------------------------------------------------- baked probes
@dataclass
class BakedProbe:
    """One captured probe: position (3,) where it was captured (moved from the scene's point if
    that was inside geometry), box_min, box_max (3,) its parallax box, blend metres of fade outside
    the box, levels [(N >> m, N >> m, 3) float32] prefiltered radiance (octahedral), roughness (K,)
    of each level, sh (9, 3) SH radiance of the capture, sun_sh (9, 3) the sun's direct share seen
    from the point (not in the capture), backface fraction of the inside test."""

    position: np.ndarray
    box_min: np.ndarray
    box_max: np.ndarray
    blend: float
    levels: list[np.ndarray]
    roughness: np.ndarray
    sh: np.ndarray
    sun_sh: np.ndarray
    backface: float = 0.0
    moved: float = 0.0  # metres moved out of geometry
    influence_min: np.ndarray | None = None  # (3,) where its weight is 1; None: the parallax box
    influence_max: np.ndarray | None = None

    def influence(self) -> tuple[np.ndarray, np.ndarray]:
        """The influence box (min, max) (3,) each: the parallax box unless the scene named one."""
        if self.influence_min is None:
            return np.asarray(self.box_min, np.float64), np.asarray(self.box_max, np.float64)
        return np.asarray(self.influence_min, np.float64), np.asarray(self.influence_max, np.float64)

    @property
    def resolution(self) -> int:
        return int(self.levels[0].shape[0])

    def irradiance(self, normals: np.ndarray, with_sun: bool = False) -> np.ndarray:
        """(n, 3) unit normals -> (n,) luminance of the probe's irradiance E(n) (+ the sun's)."""
        c = irradiance_luminance(self.sh + (self.sun_sh if with_sun else 0))
        return sh.basis(np.asarray(normals, np.float64)) @ c


@dataclass
class ReflectionSet:
    probes: list[BakedProbe] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.probes)


def glossy_materials(scene: Scene) -> list[str]:
    """Names of the materials whose roughness (factor x the texture's minimum) is at most GLOSSY_ROUGHNESS."""
    return [m.name for m in scene.materials if m.least_roughness() <= GLOSSY_ROUGHNESS]


def backface_fraction(w: ProbeWork, point: np.ndarray, rays: int = INSIDE_RAYS) -> float:
    """The share of `rays` Fibonacci-sphere rays from point (3,) that hit a closed mesh's back face."""
    d = probes.fibonacci_sphere(rays)
    return float(probes.shade_rays(w, np.repeat(np.asarray(point, np.float64)[None], rays, 0), d)[1].mean())


def free_spot(w: ProbeWork, point, box_min, box_max, reject: float) -> tuple[np.ndarray | None, float]:
    """point itself when fewer than `reject` of its rays see back faces, else the nearest of the
    26 axis and diagonal neighbours at MOVE_STEPS metres inside the box that is free; (None, its
    fraction) when none is."""
    p = np.asarray(point, np.float64)
    frac = backface_fraction(w, p)
    if frac < reject:
        return p, frac
    offs = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) != (0, 0, 0)],
                    np.float64)
    offs /= np.linalg.norm(offs, axis=1, keepdims=True)
    for step in MOVE_STEPS:
        for o in offs:
            q = p + step * o
            if np.all(q > box_min) and np.all(q < box_max) and backface_fraction(w, q) < reject:
                return q, frac
    return None, frac


def capture(w: ProbeWork, point: np.ndarray, resolution: int, seed: int = 0) -> tuple[np.ndarray, int]:
    """The octahedral radiance map (N, N, 3) float32 seen from point (3,), SUPERSAMPLE^2 jittered
    rays per texel (box-filtered), and the rays cast."""
    n, k = int(resolution), SUPERSAMPLE
    rng = np.random.default_rng([seed, 19])
    fine = n * k
    c = (np.arange(fine) + 0.5) / fine
    u, v = np.meshgrid(c, c)
    uv = np.stack([u, v], -1) + (rng.random((fine, fine, 2)) - 0.5) / fine
    d = oct_decode(np.clip(uv, 0, 1)).reshape(-1, 3)
    rad, _ = probes.shade_rays(w, np.repeat(np.asarray(point, np.float64)[None], len(d), 0), d)
    return downsample(rad.reshape(fine, fine, 3).astype(np.float64), n).astype(np.float32), len(d)


def sun_share(w: ProbeWork, point: np.ndarray, samples: int, seed: int = 0) -> np.ndarray:
    """(9, 3) SH of the sun's direct radiance at point: visibility (shadow rays in the sun's cone)
    x E_sun as a delta along its direction; zeros without a sun."""
    from baker.sampling import stratified, to_world, uniform_cone

    if w.sun is None or float(np.max(w.sun.irradiance)) <= 0:
        return np.zeros((sh.N_COEFFS, 3))
    cos_max = math.cos(math.radians(w.sun.angular_diameter_deg) / 2)
    rng = np.random.default_rng([seed, 19, 1])
    sd = to_world(uniform_cone(stratified(rng, 1, samples), cos_max), np.asarray(w.sun.direction)[None].copy())
    vis = ~w.get_tracer().occluded(np.repeat(np.asarray(point, np.float64)[None], samples, 0), sd.reshape(-1, 3))
    return sh.project_delta(np.asarray(w.sun.direction, np.float64), float(vis.mean()) * np.asarray(w.sun.irradiance))


def bake_reflections(scene: Scene, tris: Triangles, sh_map: np.ndarray, albedo: np.ndarray, seed: int = 0,
                     light_samples: int = 32, tracer=None, log=print,
                     resolution: int | None = None) -> tuple[ReflectionSet | None, dict]:
    """The scene's [[reflection_probe]] entries captured from the finished SH lightmap ->
    (ReflectionSet, or None when the scene names none; stats). tris, sh_map (H, W, 9, 3), albedo
    (T, 3) bounce albedo and tracer as baker/probes.py bake_probes takes them; `resolution`
    (a power of two in [8, 256]) replaces every entry's own (BakeConfig.reflection_resolution)."""
    from baker.integrate import BACKFACE_REJECT

    entries = list(getattr(scene, "reflection_probes", []) or [])
    if resolution:  # checked by baker.bake.resolve_config (scene.check_probe_resolution)
        entries = [dataclasses.replace(e, resolution=int(resolution)) for e in entries]
    if not entries:
        glossy = glossy_materials(scene)
        if glossy:
            log(f"reflection probes: none named; glossy materials {', '.join(glossy)} keep the pair's specular "
                "(add [[reflection_probe]] entries: docs/reflections.md)")
        return None, {"count": 0}
    t0 = time.perf_counter()
    work = probes.make_work(scene, tris, sh_map, albedo, 1, light_samples, seed, tracer)
    out, per = ReflectionSet(), []
    for i, e in enumerate(entries):
        t = time.perf_counter()
        bmin, bmax = np.asarray(e.box_min, np.float64), np.asarray(e.box_max, np.float64)
        p, frac = free_spot(work, e.position, bmin, bmax, BACKFACE_REJECT)
        if p is None:
            log(f"reflection probe {i} at {np.round(e.position, 3).tolist()} is inside geometry ({frac:.0%} of its rays "
                f"see back faces) and no spot within {MOVE_STEPS[-1]} m is free: refused")
            per.append({"index": i, "refused": True, "backface": round(frac, 4)})
            continue
        moved = float(np.linalg.norm(p - np.asarray(e.position, np.float64)))
        if moved > 0:
            log(f"reflection probe {i} at {np.round(e.position, 3).tolist()} is inside geometry ({frac:.0%} of its rays "
                f"see back faces): moved {moved:.2f} m to {np.round(p, 3).tolist()}")
        img, rays = capture(work, p, e.resolution, seed + i)
        t_capture = time.perf_counter() - t
        levels = prefilter_levels(img)
        ilo, ihi = e.influence()
        probe = BakedProbe(position=p, box_min=bmin, box_max=bmax, blend=float(e.blend), levels=levels,
                           roughness=level_roughness(len(levels)), sh=project_sh(img),
                           sun_sh=sun_share(work, p, max(1, light_samples), seed + i), backface=frac, moved=moved,
                           influence_min=np.asarray(ilo, np.float64), influence_max=np.asarray(ihi, np.float64))
        out.probes.append(probe)
        per.append({"index": i, "resolution": int(e.resolution), "levels": len(levels), "rays": int(rays),
                    "capture_seconds": round(t_capture, 3), "seconds": round(time.perf_counter() - t, 3),
                    "bytes": stored_bytes(probe), "moved_m": round(moved, 4)})
    stats = {"count": len(out), "refused": sum(1 for p in per if p.get("refused")), "probes": per,
             "seconds": round(time.perf_counter() - t0, 3)}
    return (out if len(out) else None), stats


def summary(stats: dict) -> str:
    """The bake log's one line for the reflection probes."""
    if not stats.get("count"):
        return "reflection probes: none"
    res = sorted({p["resolution"] for p in stats["probes"] if "resolution" in p})
    kib = sum(p.get("bytes", 0) for p in stats["probes"]) / 1024
    return (f"reflection probes: {stats['count']} ({'/'.join(map(str, res))} texels a side), {stats['refused']} refused, "
            f"{kib:.0f} KiB as half floats, {stats['seconds']:.1f} s")


# ---------------------------------------------------------------- bake folder
def bytes_at(resolution: int) -> int:
    """Half-float RGB bytes of a probe's levels at `resolution` (what the viewer uploads, less RGBA padding)."""
    return sum(k * k * 3 * 2 for k in level_sizes(resolution))


def stored_bytes(probe: BakedProbe) -> int:
    """bytes_at the probe's resolution."""
    return bytes_at(probe.levels[0].shape[0])


def pack_levels(levels: list[np.ndarray]) -> np.ndarray:
    """[(N_m, N_m, 3)] -> one (sum N_m, N, 3) image, level m in rows sum_{k<m} N_k.., columns :N_m."""
    n = levels[0].shape[0]
    out = np.zeros((sum(lv.shape[0] for lv in levels), n, 3), np.float32)
    row = 0
    for lv in levels:
        out[row : row + lv.shape[0], : lv.shape[1]] = lv
        row += lv.shape[0]
    return out


def unpack_levels(img: np.ndarray) -> list[np.ndarray]:
    sizes = level_sizes(img.shape[1])
    if sum(sizes) != img.shape[0]:
        raise ValueError(f"a packed probe of width {img.shape[1]} has {sum(sizes)} rows, not {img.shape[0]}")
    out, row = [], 0
    for s in sizes:
        out.append(np.ascontiguousarray(img[row : row + s, :s], np.float32))
        row += s
    return out


def write(folder: Path, refl: ReflectionSet) -> None:
    """reflections.json (per probe: position, box, influence box, blend, roughness per level, sh, sun_sh, file) and
    reflection_<i>.exr (the packed levels, half float, flipped upright: baker/exr.py's rows are top first) into folder."""
    meta = []
    for i, p in enumerate(refl.probes):
        name = f"reflection_{i}.exr"
        img = np.flipud(pack_levels(p.levels))
        exr.write(Path(folder) / name, {c: img[:, :, j] for j, c in enumerate("RGB")}, np.float16)
        ilo, ihi = p.influence()
        meta.append({"file": name, "position": p.position.tolist(), "box_min": p.box_min.tolist(),
                     "box_max": p.box_max.tolist(), "blend": p.blend, "roughness": p.roughness.tolist(),
                     "sh": np.asarray(p.sh).tolist(), "sun_sh": np.asarray(p.sun_sh).tolist(),
                     "backface": p.backface, "moved": p.moved,
                     "influence_min": ilo.tolist(), "influence_max": ihi.tolist()})
    (Path(folder) / FILE).write_text(json.dumps({"probes": meta}, indent=1))


def read(folder: Path) -> ReflectionSet:
    """The bake folder's reflections.json and its EXRs -> ReflectionSet; ValueError/KeyError when bad."""
    doc = json.loads((Path(folder) / FILE).read_text())
    out = ReflectionSet()
    for m in doc["probes"]:
        ch, _ = exr.read(Path(folder) / m["file"])
        levels = unpack_levels(np.flipud(np.stack([ch[c] for c in "RGB"], -1)))
        if len(levels) != len(m["roughness"]):
            raise ValueError(f"{m['file']}: {len(levels)} levels, {len(m['roughness'])} roughness values")
        out.probes.append(BakedProbe(position=np.asarray(m["position"]), box_min=np.asarray(m["box_min"]),
                                     box_max=np.asarray(m["box_max"]), blend=float(m["blend"]), levels=levels,
                                     roughness=np.asarray(m["roughness"]), sh=np.asarray(m["sh"]),
                                     sun_sh=np.asarray(m["sun_sh"]), backface=float(m["backface"]),
                                     moved=float(m["moved"]),
                                     influence_min=np.asarray(m.get("influence_min", m["box_min"]), np.float64),
                                     influence_max=np.asarray(m.get("influence_max", m["box_max"]), np.float64)))
    return out


def blend_order(probes: list[BakedProbe]) -> list[int]:
    """The order the probes are blended in: the smallest influence box first (ties by index), as
    Unreal composites its reflection captures, so a small probe inside a large one takes over."""
    vol = [float(np.prod(np.subtract(*p.influence()[::-1]))) for p in probes]
    return sorted(range(len(probes)), key=lambda i: (vol[i], i))


def probe_radiance(refl: ReflectionSet, p: np.ndarray, q: np.ndarray, r: np.ndarray, roughness, e_pixel,
                   with_sun: bool = False, norm: tuple[float, float] = (0.25, 1.0),
                   fade: tuple[float, float] = (0.5, 0.7), distance_roughness: bool = True,
                   nested: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The twin of shaders/include/reflections.glsl probe_radiance: points p, the directions q both
    irradiances of the normalisation are taken at (the reflection vector, or the normal), reflection
    directions r (k, 3), roughness, e_pixel (k,) the pixel's irradiance luminance at q -> the probes'
    blended normalised radiance (k, 3) and their weight (k,), both times the roughness fade
    1 - smoothstep(fade[0], fade[1], roughness) (viewer.shading.PROBE_ROUGHNESS_FADE); with
    distance_roughness each lookup's roughness is roughness x min(1, t / l) (parallax_lookup).
    Blending, in blend_order: nested (the default), each probe takes its weight w_i of what the
    smaller ones left, s_i = w_i (1 - sum_{j<i} s_j), and the radiance is sum s_i L_i; otherwise
    the average sum w_i L_i / max(1, sum w_i). Either way the weight is at most 1 and the rest is
    the pair's own specular."""
    p = np.asarray(p, np.float64)
    acc, wsum = np.zeros((len(p), 3)), np.zeros(len(p))
    for i in blend_order(refl.probes):
        probe = refl.probes[i]
        w = box_weight(p, *probe.influence(), probe.blend)
        d, ratio_d = parallax_lookup(p, r, probe.box_min, probe.box_max, probe.position)
        scale = np.minimum(ratio_d, 1) if distance_roughness else 1.0
        L = sample_levels(probe.levels, d, np.asarray(roughness, np.float64) * scale)
        ratio = np.clip(np.asarray(e_pixel) / np.maximum(probe.irradiance(q, with_sun), 1e-6), *norm)
        share = w * (1 - wsum) if nested else w
        acc += (share * ratio)[:, None] * L
        wsum += share
    t = np.clip((np.asarray(roughness, np.float64) - fade[0]) / max(fade[1] - fade[0], 1e-9), 0.0, 1.0)
    keep = 1.0 - t * t * (3.0 - 2.0 * t)
    return keep[..., None] * acc / np.maximum(wsum, 1)[:, None], keep * np.minimum(wsum, 1)
