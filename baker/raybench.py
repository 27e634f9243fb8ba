"""Ray-rate benchmark: the bake's gather pass against raw embreex casting the same rays.

Both run on the same worker count in the same process tree, so the ratio is what the bake's
own numpy work (sampling, SH accumulation, bounce lookups) costs on top of the ray tracer.
"""

from __future__ import annotations

import time

import numpy as np

from baker import bake as bake_mod
from baker import integrate
from baker.atlas import build_atlas
from baker.geometry import flatten
from baker.scene import Scene
from baker.texels import rasterize


def _raw_task(args: tuple) -> tuple[int, float]:
    chunk, start, stop = args
    w = bake_mod._WORK
    assert w is not None
    tr = w.get_tracer()
    o, dirs, _, _ = integrate.gather_rays(w, slice(start, stop), chunk, 1)
    d = np.ascontiguousarray(dirs.reshape(-1, 3), np.float32)
    t = time.perf_counter()
    tr._scene.run(o, d, output=1)  # raw embreex: the exact call the tracer wrapper makes
    return len(o), time.perf_counter() - t


def run(scene: Scene, cfg, log=print) -> dict:
    """Time one gather pass (bounce 1, with an exitant map) of the bake and the same rays raw.

    Both use the same warmed worker processes (BVHs built): the raw side sums each call's time
    and divides by the worker count (a perfectly balanced ideal); the bake side is wall time.
    """
    from tqdm import tqdm

    atlas, size = build_atlas(scene.meshes, cfg.texel_density)
    tris = flatten(scene, atlas)
    texels = rasterize(tris, size)
    work = integrate.Work(
        tris=tris, texels=texels, materials=scene.materials, sun=scene.sun, sky=scene.sky,
        lights=scene.lights, samples=cfg.samples, light_samples=cfg.light_samples,
        eps=bake_mod.scene_eps(scene), seed=cfg.seed,
    )
    n = len(texels)
    chunks = [(c, s, min(s + bake_mod.CHUNK_TEXELS, n)) for c, s in enumerate(range(0, n, bake_mod.CHUNK_TEXELS))]
    exitant = np.ones((size[1], size[0], 3), np.float32)
    with bake_mod.Workers(work, size, cfg.workers) as pool, tqdm(total=len(chunks), disable=True) as bar:
        pool.run_pass("gather", 1, exitant, bar)  # warm-up: numba kernels compiled or loaded
        raw = pool.pool.map(_raw_task, chunks, chunksize=1) if pool.pool else list(map(_raw_task, chunks))
        t = time.perf_counter()
        _, rays_bake = pool.run_pass("gather", 1, exitant, bar)
        bake_seconds = time.perf_counter() - t
    rays_raw = sum(r for r, _ in raw)
    raw_seconds = sum(t for _, t in raw) / cfg.workers
    result = {
        "scene": scene.name, "workers": cfg.workers, "texels": n, "samples": cfg.samples,
        "rays": rays_bake, "raw_rays_per_second": rays_raw / raw_seconds,
        "bake_rays_per_second": rays_bake / bake_seconds,
    }
    result["ratio"] = result["bake_rays_per_second"] / result["raw_rays_per_second"]
    return result
