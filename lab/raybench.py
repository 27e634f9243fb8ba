"""Ray-rate benchmark: the bake's gather pass against raw embreex casting the same rays.

Both run on the same worker count in the same process tree, so the ratio is what the bake's
own numpy work (sampling, SH accumulation, bounce lookups) costs on top of the ray tracer.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time
from pathlib import Path

import numpy as np

from baker import bake as bake_mod
from baker import integrate
from baker.scene import Scene
from dirlight import args as args_

_BARRIER = None  # made before the fork: both raw workers start tracing together


def _raw_worker(chunks: list[tuple[int, int, int]]) -> tuple[int, float]:
    """Make all of this worker's rays first, then cast them back to back (timed) with raw embreex."""
    w = bake_mod._WORK
    assert w is not None and _BARRIER is not None
    tr = w.get_tracer()
    rays = []
    for chunk, start, stop in chunks:
        o, dirs, _ = integrate.gather_rays(w, slice(start, stop), chunk, 1)
        rays.append((o, np.ascontiguousarray(dirs.reshape(-1, 3), np.float32)))
    _BARRIER.wait()
    t = time.perf_counter()
    for o, d in rays:
        tr._scene.run(o, d, output=1)  # raw embreex: the exact call the tracer wrapper makes
    return sum(len(o) for o, _ in rays), time.perf_counter() - t


def run(scene: Scene, cfg, repeats: int = 3) -> dict:
    """Time one gather pass (bounce 1, with an exitant map) of the bake and the same rays raw.

    Both run on the same worker processes with their BVHs built, and both are wall time of the
    workers tracing at once: the raw side casts pregenerated rays back to back, split evenly.
    """
    global _BARRIER
    from tqdm import tqdm

    _, size, work = bake_mod.prepare(scene, cfg)
    texels = work.texels
    n = len(texels)
    chunks = [(c, s, min(s + bake_mod.CHUNK_TEXELS, n)) for c, s in enumerate(range(0, n, bake_mod.CHUNK_TEXELS))]
    exitant = np.ones((size[1], size[0], 3), np.float32)
    _BARRIER = mp.get_context("fork").Barrier(cfg.workers)
    with bake_mod.Workers(work, size, cfg.workers) as pool, tqdm(total=len(chunks), disable=True) as bar:
        pool.run_pass("gather", 1, exitant, bar)  # warm-up: numba kernels compiled or loaded
        shares = [chunks[i :: cfg.workers] for i in range(cfg.workers)]
        raw_rates, bake_rates = [], []
        for _ in range(repeats):  # alternate the two, so drifting machine load hits both alike
            raw = pool.pool.map(_raw_worker, shares, chunksize=1) if pool.pool else [_raw_worker(shares[0])]
            raw_rates.append(sum(r for r, _ in raw) / max(t for _, t in raw))
            t = time.perf_counter()
            _, rays_bake = pool.run_pass("gather", 1, exitant, bar)
            bake_rates.append(rays_bake / (time.perf_counter() - t))
    result = {
        "scene": scene.name, "workers": cfg.workers, "texels": n, "samples": cfg.samples,
        "rays": rays_bake, "repeats": repeats, "raw_rays_per_second": float(np.median(raw_rates)),
        "bake_rays_per_second": float(np.median(bake_rates)),
    }
    result["ratio"] = result["bake_rays_per_second"] / result["raw_rays_per_second"]
    return result


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study raybench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    p.add_argument("--json", action="store_true")
    args_.add_bake_args(p, where=False)

    return p


def command(args) -> int:
    import json

    scene = args_.load(args.scene)
    cfg = args_.bake_config(scene, args)
    r = run(scene, cfg)
    if args.json:
        print(json.dumps(r, sort_keys=True))
    else:
        print(f"{r['scene']}: {r['rays'] / 1e6:.1f} M gather rays on {r['workers']} processes, "
              f"median of {r['repeats']} runs each")
        print(f"  raw embreex : {r['raw_rays_per_second'] / 1e6:7.2f} M rays/s")
        print(f"  bake        : {r['bake_rays_per_second'] / 1e6:7.2f} M rays/s")
        print(f"  ratio       : {r['ratio']:.2f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
