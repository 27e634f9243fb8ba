"""The bake: scene -> atlas -> texels -> direct + gather passes on worker processes -> bake folder.

Follows the lightmapper shape: settings, a context, passes with a progress bar, small post
functions. Interrupted bakes resume from the last finished pass (a checkpoint beside the bake
folder); the bake folder itself is only ever replaced whole.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import multiprocessing as mp
import os
import shutil
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from baker import atomic, directional, forking, integrate, probes, props, reflections, seams, sh, sunmask
from baker.atlas import build_atlas, uv_sources
from baker.bakefolder import default_folder, read_manifest, write_bake
from baker.errors import DirlightError
from baker.geometry import flatten
from baker.post import chart_filter, dilate, to_map
from baker.scene import TEXEL_SCALE_RANGE, Scene, check_denoise, check_probe_resolution, mesh_matches
from baker.sides import split_double_sided
from baker.texels import filter_labels, push_out_of_walls, rasterize

BAKER_VERSION = 15  # part of the bake key: bump when the algorithm changes what a bake holds
EDGE_INSET = 4.0  # x the ray offset: how far edge samples move into their triangle
CHUNK_TEXELS = 1024  # texels per worker task; ~260k rays at 256 samples
QUALITY = {  # multipliers on the scene's [bake] settings
    "draft": {"samples": 0.25, "light_samples": 0.5, "texel_density": 0.5},  # (sun_samples follow light_samples)
    "default": {"samples": 1.0, "light_samples": 1.0, "texel_density": 1.0},
    "high": {"samples": 4.0, "light_samples": 2.0, "texel_density": 1.0},
}


@dataclass
class BakeConfig:
    """The settings a bake actually used; stored in its manifest, so any bake can be redone."""

    quality: str = "default"
    texel_density: float = 8.0  # texels per metre
    samples: int = 256  # gather rays per texel per pass
    bounces: int = 3  # diffuse bounces
    light_samples: int = 32  # shadow rays per texel per emitter type, per probe to the sun
    sun_samples: int = 128  # sun rays per texel (the sun layer's mask: baker/sunmask.py)
    seed: int = 0
    exact_normal: bool = True  # constrain each texel's SH to its exact irradiance at the normal
    filter_sigma: float = 1.5  # texels; cross-bilateral blur of the gathered (indirect) light, 0 = off
    # the gathered light's filter: "chart" (chart_filter at filter_sigma), "oidn" (baker/denoise.py), "none"
    denoise: str = "chart"
    direction_sigma: float = 1.5  # texels; within-chart Gaussian on the band-1 vectors before the fit, 0 = off (docs/directional.md)
    fit: str = "irradiance"  # ambient + directional measure: baker.directional.FITS
    stitch: bool = True  # least-squares seam stitching of the maps the viewer samples (baker/seams.py)
    stitch_lambda: float = 0.1  # its data weight (scene [bake] stitch_lambda); smaller = closer seams, more change
    stitch_density: float = 4.0  # stitch points per texel of seam length
    probe_spacing: float = 1.0  # metres between SH probes (scene [bake] probe_spacing; baker/probes.py)
    probe_samples: int = 1024  # sphere rays per probe: 4 x samples by default (a sphere is two hemispheres; probes are few)
    prop_resolution: int = props.DEFAULT_RESOLUTION  # cells along the longest axis of each prop's occlusion grid
    prop_rays: int = props.DEFAULT_RAYS  # sphere rays per prop-grid cell
    lightmap_uv: str = "auto"  # scene [bake] lightmap_uv: "auto" | "generate" | "TEXCOORD_1" (baker/atlas.py)
    # per-mesh multipliers of texel_density, sorted (mesh name, scale) pairs (scene [[mesh]] texel_scale)
    texel_scale: tuple = ()
    # texels a side of every [[reflection_probe]], overriding the scene's (dirlight tune's knob); 0 = as named
    reflection_resolution: int = 0
    workers: int = 2  # processes; embreex traces on one core each

    def key(self, scene_hash: str) -> str:
        d = asdict(self)
        d.pop("workers")  # results do not depend on the process count
        if not d["texel_scale"]:  # no per-mesh scales: the key of the bakes made before they existed
            d.pop("texel_scale")
        if not d["reflection_resolution"]:  # the scene's own probe resolutions: the key as before the override
            d.pop("reflection_resolution")
        if d["denoise"] == "chart":  # the chart filter: the key of the bakes made before the choice existed
            d.pop("denoise")
        return hashlib.sha256(json.dumps([BAKER_VERSION, scene_hash, d], sort_keys=True).encode()).hexdigest()


def resolve_config(scene: Scene, quality: str = "default", samples: int | None = None,
                   bounces: int | None = None, texel_density: float | None = None,
                   seed: int = 0, workers: int | None = None, exact_normal: bool = True,
                   filter_sigma: float | None = None, direction_sigma: float | None = None,
                   fit: str | None = None, stitch: bool = True, stitch_lambda: float | None = None,
                   stitch_density: float | None = None, probe_spacing: float | None = None,
                   probe_samples: int | None = None, prop_resolution: int | None = None,
                   prop_rays: int | None = None, lightmap_uv: str | None = None,
                   texel_scale: dict[str, float] | None = None,
                   reflection_resolution: int | None = None, denoise: str | None = None) -> BakeConfig:
    if quality not in QUALITY:
        raise DirlightError(f"unknown quality '{quality}' (draft, default, high)")
    q, b = QUALITY[quality], scene.bake
    cfg = BakeConfig(
        quality=quality,
        texel_density=float(b.texel_density * q["texel_density"] if texel_density is None else texel_density),
        samples=int(max(4, round(b.samples * q["samples"])) if samples is None else samples),
        bounces=int(b.bounces if bounces is None else bounces),
        light_samples=max(1, round(b.light_samples * q["light_samples"])),
        sun_samples=max(1, round(b.sun_samples * q["light_samples"])),
        seed=int(seed),
        exact_normal=bool(exact_normal),
        filter_sigma=BakeConfig.filter_sigma if filter_sigma is None else float(filter_sigma),
        denoise=b.denoise if denoise is None else check_denoise(denoise, "bake denoise"),
        direction_sigma=BakeConfig.direction_sigma if direction_sigma is None else float(direction_sigma),
        fit=BakeConfig.fit if fit is None else str(fit),
        stitch=bool(stitch),
        stitch_lambda=float(b.stitch_lambda if stitch_lambda is None else stitch_lambda),
        stitch_density=BakeConfig.stitch_density if stitch_density is None else float(stitch_density),
        probe_spacing=float(b.probe_spacing if probe_spacing is None else probe_spacing),
        prop_resolution=int((b.prop_resolution or props.DEFAULT_RESOLUTION) if prop_resolution is None
                            else prop_resolution),
        prop_rays=int(props.DEFAULT_RAYS if prop_rays is None else prop_rays),
        lightmap_uv=str(lightmap_uv or b.lightmap_uv),
        texel_scale=_texel_scale(b.texel_scale if texel_scale is None else texel_scale),
        reflection_resolution=int(reflection_resolution or 0),
        workers=int(min(2, os.cpu_count() or 1) if workers is None else workers),
    )
    for name, value, ok, want in (("samples", cfg.samples, 1 <= cfg.samples <= 1 << 16, "an integer in [1, 65536]"),
                                   ("bounces", cfg.bounces, 0 <= cfg.bounces <= 64, "an integer in [0, 64]"),
                                   ("texel density", cfg.texel_density, 0.01 <= cfg.texel_density <= 1000,
                                    "in [0.01, 1000] texels/m"),
                                   ("workers", cfg.workers, 1 <= cfg.workers <= 256, "an integer in [1, 256]")):
        if not ok:  # 0 is not "the default" (docs/commands.md): a zero asked for is refused, not replaced
            raise DirlightError(f"bake {name} must be {want}, got {value}")
    if cfg.reflection_resolution:  # before any work: the probes bake last
        check_probe_resolution(cfg.reflection_resolution, "bake reflection probe resolution")
    # follows the resolved samples, within its own range
    cfg.probe_samples = int(min(max(64, 4 * cfg.samples), 1 << 16) if probe_samples is None else probe_samples)
    if cfg.fit not in directional.FITS:
        raise DirlightError(f"unknown fit '{cfg.fit}' ({', '.join(directional.FITS)})")
    if not (0 <= cfg.direction_sigma <= 16) or not (0 <= cfg.filter_sigma <= 16):
        raise DirlightError(f"filter sigmas must be in [0, 16] texels, got {cfg.filter_sigma}, {cfg.direction_sigma}")
    if not (1e-6 <= cfg.stitch_lambda <= 1e6) or not (0.1 <= cfg.stitch_density <= 64):
        raise DirlightError(f"stitch lambda must be in [1e-6, 1e6] and density in [0.1, 64], "
                            f"got {cfg.stitch_lambda}, {cfg.stitch_density}")
    if not (0.05 <= cfg.probe_spacing <= 100) or not (1 <= cfg.probe_samples <= 1 << 16):
        raise DirlightError(f"probe spacing must be in [0.05, 100] m and probe samples in [1, 65536], "
                            f"got {cfg.probe_spacing}, {cfg.probe_samples}")
    if not (2 <= cfg.prop_resolution <= 256) or not (16 <= cfg.prop_rays <= 1 << 16):
        raise DirlightError(f"prop resolution must be in [2, 256] cells and prop rays in [16, 65536], "
                            f"got {cfg.prop_resolution}, {cfg.prop_rays}")
    return cfg


def _texel_scale(scales) -> tuple:
    """(name, scale) pairs or a dict -> sorted pairs without the 1.0 entries (so a scale of 1 and
    no entry give the same bake key)."""
    items = scales.items() if isinstance(scales, dict) else scales
    out = []
    for name, s in items:
        lo, hi = TEXEL_SCALE_RANGE
        if not (lo <= float(s) <= hi):
            raise DirlightError(f"texel scale of mesh '{name}' must be in [{lo:g}, {hi:g}], got {s}")
        if float(s) != 1.0:
            out.append((str(name), float(s)))
    return tuple(sorted(out))


def mesh_scales(meshes: list, texel_scale: tuple) -> list[float]:
    """Per mesh of `meshes`, its texel_density multiplier: the [[mesh]] entry that names it (its
    primitives and back copy too: baker.scene.mesh_matches), else 1."""
    out = []
    for m in meshes:
        hit = [s for name, s in texel_scale if mesh_matches(name, m.name)]
        out.append(float(hit[-1]) if hit else 1.0)
    return out


_WORK: integrate.Work | None = None  # set in the parent before fork; inherited by the workers
_SHARED: np.ndarray | None = None  # (H, W, 3) exitant radiance in shared memory, written by the parent
_OUT: dict[str, np.ndarray] | None = None  # per-texel Result fields (integrate.Result), shared


def _task(args: tuple) -> int:
    """One chunk of a pass -> the rays it cast; its results go straight into the shared arrays."""
    kind, pass_index, chunk, start, stop, lit = args
    assert _WORK is not None and _OUT is not None
    tr = _WORK.get_tracer()
    if kind == "warm":  # builds this process's BVH before any pass is timed
        return 0
    before = tr.rays_cast
    sl = slice(start, stop)
    if kind == "direct":
        res = integrate.direct(_WORK, sl, chunk)
    else:
        res = integrate.gather(_WORK, sl, chunk, pass_index, _SHARED if lit else None)
    for name, out in _OUT.items():
        value = getattr(res, name)
        if value is not None:
            out[sl] = value.reshape(out[sl].shape)
    return tr.rays_cast - before


def _ignore_sigint() -> None:
    """Workers leave Ctrl-C to the parent, which stops the pool and reports once."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _shared_array(shape: tuple[int, ...]) -> np.ndarray:
    """A float32 array in shared memory: made before the fork, seen by every worker."""
    return np.frombuffer(mp.RawArray("f", int(np.prod(shape))), np.float32).reshape(shape)


class Workers:
    """Processes forked once per bake that share the Work (copy-on-write) and one exitant-radiance
    map in shared memory, so each pass costs only its rays (no re-fork, no BVH rebuild)."""

    def __init__(self, work: integrate.Work, size: tuple[int, int], count: int):
        global _WORK, _SHARED, _OUT
        w, h = size
        n = len(work.texels)
        _WORK = work
        _SHARED = _shared_array((h, w, 3))
        _OUT = {"sh": _shared_array((n, 9, 3)), "irradiance": _shared_array((n, 3)), "backface": _shared_array((n,)),
                "sun_sh": _shared_array((n, 9, 3)), "sun_e": _shared_array((n, 3)),
                "sun_sub": _shared_array((n, sunmask.SUBDIV ** 2)), "sun_t": _shared_array((n,))}
        self.n = n
        self.pool = forking.fork_pool(count, initializer=_ignore_sigint) if count > 1 else None
        warm = [("warm", 0, i, i, i, False) for i in range(count)]
        if self.pool is not None:
            self.pool.map(_task, warm, chunksize=1)
        else:
            _task(warm[0])

    def run_pass(self, kind: str, pass_index: int, exitant: np.ndarray | None, progress) -> tuple[integrate.Result, int]:
        """One pass over all texels; returns the stitched result and the rays it cast."""
        if exitant is not None:
            _SHARED[:] = exitant
        n = self.n
        chunks = [(kind, pass_index, c, s, min(s + CHUNK_TEXELS, n), exitant is not None)
                  for c, s in enumerate(range(0, n, CHUNK_TEXELS))]
        assert _OUT is not None
        for a in _OUT.values():
            a[:] = 0
        rays = 0
        results = self.pool.imap_unordered(_task, chunks) if self.pool else map(_task, chunks)
        for r in results:
            rays += r
            progress.update(1)
        return integrate.Result(**{k: a.copy() for k, a in _OUT.items()}), rays

    def close(self) -> None:
        global _WORK, _SHARED, _OUT
        if self.pool is not None:
            self.pool.terminate()
            self.pool.join()
        _WORK = _SHARED = _OUT = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _filter_gather(g: integrate.Result, texels, size, valid_map, labels, normal_map, sigma: float) -> integrate.Result:
    """Blur the gathered light (sky + bounces: smooth, but the noisiest part) within charts; the
    direct light (sun, lights, emitters) stays unfiltered, so its shadows keep their edges."""
    if sigma <= 0:
        return g
    n = len(texels)
    packed = np.concatenate([g.sh.reshape(n, 27), g.irradiance], 1)
    blurred = chart_filter(to_map(packed, texels.index, size), valid_map, labels, normal_map, sigma,
                           order=2)
    flat = blurred.reshape(-1, 30)[texels.index]
    return integrate.Result(flat[:, :27].reshape(n, 9, 3).copy(), flat[:, 27:].copy(), g.backface)


def _denoise_gather(g: integrate.Result, cfg: BakeConfig, texels, size, valid_map, labels, normal_map,
                    last: bool) -> tuple[integrate.Result, float, float]:
    """The gathered light of a pass through cfg.denoise's filter -> (filtered, its wall seconds,
    this process's CPU seconds meanwhile: all its threads, OIDN's included): the
    chart filter (_filter_gather) on every pass, OIDN chart by chart (baker/denoise.py) on the
    `last` pass only (the light the maps hold; an earlier pass only lights the next bounce, and
    denoising it changed no map measurably: docs/bake.md), or none."""
    t, cpu = time.perf_counter(), time.process_time()
    if cfg.denoise == "oidn" and last:
        from baker.denoise import denoise_gather

        coeffs, e, _ = denoise_gather(g.sh, g.irradiance, texels.index, size, valid_map, labels)
        g = integrate.Result(coeffs, e, g.backface)
    elif cfg.denoise == "chart":
        g = _filter_gather(g, texels, size, valid_map, labels, normal_map, cfg.filter_sigma)
    return g, time.perf_counter() - t, time.process_time() - cpu


def scene_eps(scene: Scene) -> float:
    lo, hi = scene.bounds()
    return float(max(1e-4, 2e-4 * np.linalg.norm(hi - lo)))


def prepare(scene: Scene, cfg: BakeConfig, log=None) -> tuple[list, tuple[int, int], integrate.Work]:
    """Atlas, its size (W, H) and the integration context: everything before the first ray.
    Double-sided meshes are split into their two sides first (baker.sides; idempotent)."""
    scene = split_double_sided(scene)
    atlas, size = build_atlas(scene.meshes, cfg.texel_density, cfg.lightmap_uv, log=log,
                              scales=mesh_scales(scene.meshes, tuple(map(tuple, cfg.texel_scale))))
    tris = flatten(scene, atlas)
    texels = rasterize(tris, size, inset=EDGE_INSET * scene_eps(scene))
    # open geometry: no leaks (texels.py); its rays on the cores the workers will use
    texels = push_out_of_walls(tris, texels, scene_eps(scene), cfg.seed, threads=cfg.workers)
    if len(texels) == 0:
        raise DirlightError("the atlas has no texels (scene too small for the texel density?)")
    work = integrate.Work(
        tris=tris, texels=texels, materials=scene.materials, sun=scene.sun, sky=scene.sky,
        lights=scene.lights, samples=cfg.samples, light_samples=cfg.light_samples, sun_samples=cfg.sun_samples,
        eps=scene_eps(scene), seed=cfg.seed,
    )
    return atlas, size, work


def bake(scene: Scene, cfg: BakeConfig, out: Path | None = None, force: bool = False, log=print,
         dask: str | None = None) -> Path:
    """Bake `scene` into its bake folder (reused when its key matches) and return the folder.
    dask: a Dask scheduler address, a scheduler file or "local[:N]" (baker/cluster.py) to run the
    passes, the probes and the prop volumes on instead of cfg.workers local processes; the bake is
    the same bit for bit."""

    folder = Path(out) if out else default_folder(scene.path)
    key = cfg.key(scene.content_hash)
    old = read_manifest(folder)
    ckpt = folder.with_name(folder.name + ".partial")
    if not force and old and old.get("bake_key") == key:
        shutil.rmtree(ckpt, ignore_errors=True)  # a checkpoint of an interrupted rebake of the same bake
        log(f"bake is current: {folder}")
        return folder
    t0 = time.perf_counter()
    if dask:
        from baker.cluster import Connecting
    # a Dask cluster, if any, starts while the atlas is built, then serves the passes, the probes and the props
    with Connecting(dask, log) if dask else contextlib.nullcontext() as connecting:
        scene = split_double_sided(scene)  # both sides of double-sided meshes get texels (baker/sides.py)
        atlas, size, work = prepare(scene, cfg, log)
        tris, texels = work.tris, work.texels
        t_setup = time.perf_counter() - t0
        labels = filter_labels(texels, size)  # the charts, cut along pushed texels (texels.py)
        normal_map = to_map(texels.normal, texels.index, size)
        log(f"{scene.name}: {len(tris)} triangles, lightmap {size[0]}x{size[1]}, {len(texels)} texels, "
            f"{cfg.samples} samples, {cfg.bounces} bounces, " + ("on Dask" if dask else f"{cfg.workers} workers"))
        has_sun = scene.sun is not None and float(np.max(scene.sun.irradiance)) > 0
        state = _load_checkpoint(ckpt, key)
        cluster = connecting.pool(work, size, key, CHUNK_TEXELS) if connecting else None
        return _bake_passes(scene, cfg, folder, key, ckpt, state, work, atlas, size, labels, normal_map,
                            has_sun, t0, t_setup, cluster, log)


def _bake_passes(scene, cfg, folder, key, ckpt, state, work, atlas, size, labels, normal_map, has_sun,
                 t0, t_setup, cluster, log) -> Path:
    """bake() from the first pass to the written folder, on local processes or on `cluster`:
    the traced passes (_trace_passes), the lit maps per variant (_lit_maps), their directional
    fit (_fitted_maps), the probes, props and reflection probes (_volumes), then the folder."""
    tris, texels = work.tris, work.texels
    state, albedo, rays, t_trace, t_denoise = _trace_passes(scene, cfg, key, ckpt, state, work, size, labels,
                                                            normal_map, has_sun, cluster, log)
    valid_map = to_map(state["valid"], texels.index, size).astype(bool)
    lit = _lit_maps(state, cfg, tris, texels, size, valid_map, labels, has_sun, scene.sun)
    seam_stats: dict = {"enabled": False}
    system = None
    if cfg.stitch:  # the SH and the irradiance first, so the fit reads seamless lighting
        system, seam_stats = seams.prepare(tris, size, cfg.stitch_lambda, cfg.stitch_density)
        seam_stats["enabled"] = True
        lit = seams.stitch_named(system, lit, seam_stats)
    maps, dir_stats = _fitted_maps(lit, has_sun, cfg, texels, size, valid_map, labels, normal_map, system, seam_stats)
    sh_map = lit["sh"]
    volumes = _volumes(scene, cfg, tris, sh_map, albedo, work, cluster, log)
    (probe_grid, probe_stats), (prop_volumes, prop_stats), (refl, refl_stats) = volumes
    elapsed = time.perf_counter() - t0
    stats = {
        "texels": len(texels), "texels_rejected": int((~state["valid"]).sum()), "triangles": len(tris),
        "rays": int(rays), "trace_seconds": round(t_trace, 3), "setup_seconds": round(t_setup, 3),
        "rays_per_second": round(rays / t_trace, 1) if t_trace > 0 else None,
        "seconds": round(elapsed, 3), "denoise": {"method": cfg.denoise, "seconds": round(float(t_denoise[0]), 3),
                                                   "cpu_seconds": round(float(t_denoise[1]), 3)},
        "directional": dir_stats, "seams": seam_stats, "probes": probe_stats,
        "props": prop_stats, "reflections": refl_stats, "lightmap_uv": uv_sources(scene.meshes, atlas),
    }
    if cluster is not None:
        stats["dask"] = cluster.stats()
    # the scene relative to the bake folder: a moved or cloned project's bakes name no one's home
    manifest = {"scene": os.path.relpath(Path(scene.path).resolve(), folder.resolve()), "scene_hash": scene.content_hash,
                "bake_key": key,
                "settings": asdict(cfg), "stats": stats}
    write_bake(folder, sh_map, atlas, manifest, maps=maps, valid=valid_map, probe_grid=probe_grid,
               prop_volumes=prop_volumes, sh_nosun=lit.get("sh_nosun"), reflection_set=refl)
    shutil.rmtree(ckpt, ignore_errors=True)
    if rays:
        _log_bake(log, folder, cfg, elapsed, rays, t_trace, stats)
    return folder


def _trace_passes(scene, cfg, key, ckpt, state, work, size, labels, normal_map, has_sun, cluster,
                  log) -> tuple[dict, np.ndarray, int, float, np.ndarray]:
    """The direct pass (unless `state`, a checkpoint, has it) and the gather passes after the
    checkpoint's, each checkpointed -> (state, bounce albedo (T, 3), rays traced, trace seconds,
    (2,) wall and CPU seconds of the gathered light's filter: _denoise_gather).

    While the workers trace, the main process mostly waits, so one thread beside them computes the
    bounce albedo (first read after the direct pass) and writes each pass's checkpoint while the
    next pass traces. The thread starts after the workers' fork and is joined before the probes'
    and the props' forks; a checkpoint that cannot be written stops the bake after the pass it
    overlapped, and Ctrl-C waits for the write under way."""
    from tqdm import tqdm

    tris, texels = work.tris, work.texels
    n_chunks = -(-len(texels) // CHUNK_TEXELS)
    rays = 0
    t_trace = 0.0
    t_denoise = np.zeros(2)  # the gathered light's filter: wall and CPU seconds
    writing = None  # the checkpoint being written (a Future)
    with tqdm(total=n_chunks * (cfg.bounces + 2), desc="bake", unit="chunk", leave=False,
              disable=None) as bar, (contextlib.nullcontext(cluster) if cluster else Workers(work, size, cfg.workers)) as pool, \
            ThreadPoolExecutor(1, thread_name_prefix="dirlight-bake") as beside:
        # diffuse + specular energy per triangle
        albedo_job = beside.submit(integrate.bounce_albedo, tris, scene.materials, seed=cfg.seed)
        if state is None:
            t = time.perf_counter()
            d, r = pool.run_pass("direct", 0, None, bar)
            t_trace += time.perf_counter() - t
            rays += r
            state = {"pass": -1, "direct_sh": d.sh, "direct_e": d.irradiance, "valid": None,
                     "sh": None, "e": None, "exitant": None}
            if has_sun:
                state.update({"sun_sh": d.sun_sh, "sun_e": d.sun_e, "sun_sub": d.sun_sub, "sun_t": d.sun_t})
        else:
            bar.update(n_chunks * (state["pass"] + 2))
            log(f"resuming after pass {state['pass']} from {ckpt}")
        for p in range(state["pass"] + 1, cfg.bounces + 1):
            t = time.perf_counter()
            g, r = pool.run_pass("gather", p, state["exitant"], bar)
            t_trace += time.perf_counter() - t
            rays += r
            if writing is not None:
                writing.result()  # the previous pass's checkpoint is on disk (or its error raised)
            if state["valid"] is None:  # decided once, from the first gather pass
                state["valid"] = g.backface <= integrate.BACKFACE_REJECT
            valid_map = to_map(state["valid"], texels.index, size).astype(bool)
            g, seconds, cpu = _denoise_gather(g, cfg, texels, size, valid_map, labels, normal_map, p == cfg.bounces)
            t_denoise += np.array([seconds, cpu])
            albedo = albedo_job.result()
            exitant = albedo[texels.triangle] / np.pi * (state["direct_e"] + g.irradiance)
            exitant_map, _ = dilate(to_map(exitant, texels.index, size), valid_map)
            state.update({"pass": p, "sh": state["direct_sh"] + g.sh, "e": state["direct_e"] + g.irradiance,
                          "exitant": exitant_map})
            writing = beside.submit(_save_checkpoint, ckpt, key, dict(state))  # a snapshot: state's arrays are replaced, not changed
        if writing is not None:
            writing.result()
        albedo = albedo_job.result()
    return state, albedo, rays, t_trace, t_denoise


def _variants(state: dict, has_sun: bool) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Suffix -> (SH (n, 9, 3), irradiance (n, 3)) of each variant of the finished passes: the
    talk's maps ("") hold all the light; the sun layer's ("_nosun") all but the sun's direct light."""
    variants = {"": (state["sh"], state["e"])}
    if has_sun:
        variants["_nosun"] = (state["sh"] - state["sun_sh"], state["e"] - state["sun_e"])
    return variants


def _lit_maps(state: dict, cfg: BakeConfig, tris, texels, size: tuple[int, int], valid_map: np.ndarray,
              labels: np.ndarray, has_sun: bool, sun) -> dict[str, np.ndarray]:
    """The finished passes as dilated maps: "sh" + suffix (H, W, 9, 3) (constrained to the exact
    irradiance at the normal with cfg.exact_normal) and "irradiance" + suffix (H, W, 3) of every
    variant (_variants), and with a sun "sun_mask" (H, W, 3)."""
    lit = {}
    for suffix, (coeffs, e) in _variants(state, has_sun).items():
        if cfg.exact_normal:
            coeffs = constrain_normal_irradiance(coeffs, texels.normal, e)
        lit["sh" + suffix], _ = dilate(to_map(coeffs, texels.index, size), valid_map)
        lit["irradiance" + suffix], _ = dilate(to_map(e, texels.index, size), valid_map)
    if has_sun:
        lit["sun_mask"] = sun_mask_map(state, tris, texels, size, valid_map, labels, sun)
    return lit


def _fitted_maps(lit: dict[str, np.ndarray], has_sun: bool, cfg: BakeConfig, texels, size: tuple[int, int],
                 valid_map: np.ndarray, labels: np.ndarray, normal_map: np.ndarray, system,
                 seam_stats: dict) -> tuple[dict[str, np.ndarray], dict]:
    """The bake folder's maps (bakefolder.MAPS, (H, W, 3) each) from the (stitched) lit maps: per
    variant the directional fit (directional_maps), stitched again by `system` when there is one
    (the fit is not linear: it reopens the seams a little), and the irradiance; the sun mask ->
    (maps, the fit's stats)."""
    t = time.perf_counter()
    maps: dict[str, np.ndarray] = {}
    dir_stats: dict = {}
    for suffix in ("", "_nosun") if has_sun else ("",):
        coeffs = lit["sh" + suffix].reshape(-1, 9, 3)[texels.index]
        fitted, st = directional_maps(coeffs, lit["irradiance" + suffix].reshape(-1, 3)[texels.index], texels, size,
                                      valid_map, labels, normal_map, cfg)
        if system is not None:
            fitted.update(seams.stitch_named(system, fitted, seam_stats))
        maps.update({name + suffix: img for name, img in fitted.items()})
        maps["irradiance" + suffix] = lit["irradiance" + suffix]
        if suffix:
            dir_stats["nosun"] = st
        else:
            dir_stats.update(st)
    dir_stats["seconds"] = round(time.perf_counter() - t, 3)
    if has_sun:
        maps["sun_mask"] = lit["sun_mask"]
    return maps, dir_stats


def _volumes(scene, cfg: BakeConfig, tris, sh_map: np.ndarray, albedo: np.ndarray, work, cluster, log) -> tuple:
    """The probe grid, the props' occlusion volumes and the reflection probes, each with its stats
    -> ((grid, stats), (volumes, stats), (reflection set, stats)). The probes see the surfaces
    through the finished (stitched) SH map, so they come after it."""
    from tqdm import tqdm

    n_probes = int(np.prod(probes.grid_layout(*scene.bounds(), cfg.probe_spacing)[2]))
    with tqdm(total=n_probes, desc="probes", unit="probe", leave=False, disable=None) as bar:
        grid = probes.bake_probes(
            scene, tris, sh_map, albedo, cfg.probe_spacing, cfg.probe_samples, cfg.light_samples, seed=cfg.seed,
            workers=cfg.workers, tracer=work.tracer, progress=bar.update, cluster=cluster)
    volumes = props.bake_props(scene, cfg.prop_resolution, cfg.prop_rays, cfg.seed, cfg.workers, cluster=cluster)
    refl = reflections.bake_reflections(scene, tris, sh_map, albedo, seed=cfg.seed, light_samples=cfg.light_samples,
                                        tracer=work.tracer, log=log, resolution=cfg.reflection_resolution or None)
    return grid, volumes, refl


def _log_bake(log, folder: Path, cfg: BakeConfig, elapsed: float, rays: int, t_trace: float, stats: dict) -> None:
    """The finished bake's summary lines: rays, the fit, seams, probes, reflections, props."""
    dir_stats = stats["directional"]
    log(f"baked {folder} in {elapsed:.1f} s: {rays / 1e6:.1f} M rays, "
        f"{rays / max(t_trace, 1e-9) / 1e6:.2f} M rays/s, {stats['texels_rejected']} texels rejected; "
        f"ambient+directional ({cfg.fit} fit) hemisphere RMS error {dir_stats['hemisphere_rms']:.1%} "
        f"(unfiltered direction {dir_stats['hemisphere_rms_unfiltered']:.1%})")
    if stats["denoise"]["method"] != "chart":
        log(f"gathered light filter: {stats['denoise']['method']}, {stats['denoise']['seconds']:.2f} s")
    log(seams.summary(stats["seams"]))
    log(probes.summary(stats["probes"]))
    if stats["reflections"]["count"]:
        log(reflections.summary(stats["reflections"]))
    for st in stats["props"]["props"]:
        log(f"prop {st['mesh']}: {'x'.join(map(str, st['shape']))} cells ({cfg.prop_resolution} along the longest "
            f"axis), {st['rays'] / 1e6:.1f} M rays in {st['seconds']:.2f} s, {st['bytes'] / 1024:.0f} KiB of 3D texture")


def directional_maps(coeffs: np.ndarray, irradiance: np.ndarray, texels, size: tuple[int, int],
                     valid_map: np.ndarray, labels: np.ndarray, normal_map: np.ndarray,
                     cfg: BakeConfig) -> tuple[dict[str, np.ndarray], dict]:
    """Per-texel SH (n, 9, 3) and irradiance at the normal (n, 3, what the fit preserves) -> the
    fitted (H, W, 3) maps of bakefolder.MAPS (all but "irradiance", which the caller has), dilated
    past chart borders like the SH, and the stage's stats."""
    per_texel, stats = directional.directional_texels(coeffs, texels.normal, texels.index, size, valid_map,
                                                      labels, normal_map, cfg.direction_sigma, cfg.fit, irradiance)
    maps = {}
    for name, values in per_texel.items():
        maps[name], _ = dilate(to_map(np.asarray(values, np.float32), texels.index, size), valid_map)
    normals, _ = dilate(normal_map, valid_map)
    for name in ("direction", "direction_unfiltered"):  # dilation averages: renormalise
        flat = maps[name].reshape(-1, 3)
        maps[name] = directional.normalize_or(flat, normals.reshape(-1, 3)).reshape(maps[name].shape).astype(np.float32)
    return maps, stats


def sun_mask_map(state: dict, tris, texels, size: tuple[int, int], valid_map: np.ndarray, labels: np.ndarray,
                 sun) -> np.ndarray:
    """The sun layer's (H, W, 3) mask from the direct pass: V visibility, D signed distance to the
    shadow boundary (texels), W penumbra width (texels), dilated (baker/sunmask.py)."""
    from baker.texels import texel_world_size

    sub = state["sun_sub"].astype(np.float64)
    vis = np.nan_to_num(np.nanmean(sub, 1), nan=0.0)
    sub = np.where(np.isfinite(sub), sub, vis[:, None])  # sub-cells without a ray (sun_samples < SUBDIV^2)
    dist = sunmask.signed_distance(sub, texels.index, size, labels)
    n_dot_l = texels.face_normal.astype(np.float64) @ np.asarray(sun.direction, np.float64)
    width = sunmask.penumbra_texels(state["sun_t"].astype(np.float64), n_dot_l,
                                    texel_world_size(tris, size)[texels.triangle], sun.angular_diameter_deg)
    has = np.isfinite(width)
    w_map, _ = dilate(to_map(np.where(has, width, 0.0)[:, None].astype(np.float32), texels.index, size),
                      to_map(has, texels.index, size).astype(bool) & valid_map)
    width = np.nan_to_num(w_map.reshape(-1)[texels.index], nan=0.0)  # filled from neighbours; none near: 0
    width = np.clip(width, 0, sunmask.PENUMBRA_RANGE)
    dist = sunmask.blend_penumbra_distance(dist, vis, width)
    mask = np.stack([vis, dist, width], 1).astype(np.float32)
    out, _ = dilate(to_map(mask, texels.index, size), valid_map)
    return out


def constrain_normal_irradiance(coeffs: np.ndarray, normals: np.ndarray, e_exact: np.ndarray) -> np.ndarray:
    """Smallest change of each texel's SH (n, 9, 3) that makes its irradiance at the normal (n, 3)
    equal the cosine-weighted Monte Carlo estimate e_exact (n, 3).

    L2 SH truncates the clamped cosine: a distant sun at normal incidence reads 1.0625 x its true
    irradiance. Constraining E(n) along the surface normal (the idea of Roughton et al. 2024,
    "exact irradiance along the normal") removes that bias where flat shading looks; the minimal-norm
    correction in coefficient space is c + alpha y with y = A_hat Y(n), alpha = (E - y.c) / |y|^2.
    """
    y = (sh.basis(normals) * sh.A_HAT).astype(np.float64)  # (n, 9)
    e_sh = np.einsum("nk,nkc->nc", y, coeffs)
    alpha = (e_exact - e_sh) / np.einsum("nk,nk->n", y, y)[:, None]
    return (coeffs + y[:, :, None] * alpha[:, None, :]).astype(np.float32)


def _save_checkpoint(ckpt: Path, key: str, state: dict) -> None:
    """state -> ckpt/state.npz through a temporary file; a failed write (a full disk) leaves the
    last good checkpoint, or none, and is one DirlightError (the bake stops; nothing else is lost)."""
    try:
        ckpt.mkdir(parents=True, exist_ok=True)
        atomic.write_file(ckpt / "state.npz", lambda tmp: np.savez(tmp, key=key, **{k: v for k, v in state.items() if v is not None}))
    except OSError as e:
        try:
            if ckpt.is_dir() and not any(ckpt.iterdir()):
                ckpt.rmdir()
        except OSError:
            pass
        raise DirlightError(f"cannot write the bake's checkpoint {ckpt} ({e.strerror or e}); "
                            "the previous bake, if any, is intact") from None


def _load_checkpoint(ckpt: Path, key: str) -> dict | None:
    try:
        with np.load(ckpt / "state.npz") as z:
            if str(z["key"]) != key:
                return None
            state = {"pass": int(z["pass"]), "direct_sh": z["direct_sh"], "direct_e": z["direct_e"],
                     "valid": z["valid"], "sh": z["sh"], "e": z["e"], "exitant": z["exitant"]}
            for name in ("sun_sh", "sun_e", "sun_sub", "sun_t"):
                if name in z.files:
                    state[name] = z[name]
            return state
    except (OSError, KeyError, ValueError):
        return None
