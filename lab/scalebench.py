"""Scale benchmarks on a scene's own atlas (no rays): the post passes and the seams.

    dirlight study scalebench post SCENE [--quality draft] [--repeats 3]
    dirlight study scalebench seams SCENE [--quality draft] [--repeats 3]

post: one bounce pass's post work (the order-2 chart filter of the gathered SH + irradiance,
30 channels, and the dilation of the exitant map, 3 channels) on the scene's own charts, numpy
(post.chart_filter_reference, dilate_reference) against the compiled kernels, alternating, the
median of `repeats`; the values are random (the time does not depend on them). The filter's
regression weights are cached across passes in a bake: the first pass pays for them, and both
columns are timed without the cache ("first pass") and with it ("later passes").

seams: find + build + solve of the scene's seams (baker/seams.py) with two vertex weldings,
np.unique over rows ("unique") and the column lexsort the bake uses ("lexsort"), the solve of one RGB map and
of the 30 channels the bake's first stitch solves, and µs per seam texel.

Both print markdown tables; timings are wall clock on this machine (noisy when shared: the two
versions alternate, so their ratio is the robust number).
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from baker.errors import DirlightError
from dirlight import args as args_


def _atlas(scene_path: str, quality: str):
    from baker import bake
    from baker.scene import load_scene
    from baker.texels import filter_labels

    scene = load_scene(scene_path)
    cfg = bake.resolve_config(scene, quality=quality)
    _, size, work = bake.prepare(scene, cfg)
    return scene, cfg, size, work, filter_labels


def post_bench(scene_path: str, quality: str = "draft", repeats: int = 3) -> dict:
    from baker import post
    from baker.post import to_map

    scene, cfg, size, work, filter_labels = _atlas(scene_path, quality)
    texels = work.texels
    n = len(texels)
    labels = filter_labels(texels, size)
    normal_map = to_map(texels.normal, texels.index, size)
    rng = np.random.default_rng(0)
    valid = to_map(rng.random(n) > 0.02, texels.index, size).astype(bool)  # ~2% rejected, as a bake has
    gathered = to_map(rng.random((n, 30)).astype(np.float32), texels.index, size)
    exitant = to_map(rng.random((n, 3)).astype(np.float32), texels.index, size)
    sigma = cfg.filter_sigma
    impl = {"numpy": (post.chart_filter_reference, post.dilate_reference), "compiled": (post.chart_filter, post.dilate)}
    post.chart_filter(gathered[:8, :8], valid[:8, :8], labels[:8, :8], normal_map[:8, :8], sigma, order=2)  # compile
    post.dilate(exitant[:8, :8], valid[:8, :8])
    times: dict = {(k, s): [] for k in impl for s in ("filter_first", "filter_cached", "dilate")}
    cpu: dict = {k: [] for k in times}
    results = {}

    def timed(key, fn, *args, **kw):
        t, c = time.perf_counter(), time.process_time()
        value = fn(*args, **kw)
        times[key].append(time.perf_counter() - t)
        cpu[key].append(time.process_time() - c)
        return value

    for _ in range(repeats):
        for name, (filt, dil) in impl.items():
            post._QUADRATIC_CACHE.clear()
            results[name] = timed((name, "filter_first"), filt, gathered, valid, labels, normal_map, sigma, order=2)
            timed((name, "filter_cached"), filt, gathered, valid, labels, normal_map, sigma, order=2)
            timed((name, "dilate"), dil, exitant, valid)
    med = {k: float(np.median(v)) for k, v in times.items()}
    med_cpu = {k: float(np.median(v)) for k, v in cpu.items()}
    diff = float(np.abs(results["numpy"].astype(np.float64) - results["compiled"]).max())
    return {"scene": scene.name, "quality": quality, "map": f"{size[0]}x{size[1]}", "texels": n,
            "repeats": repeats, "median": {f"{a}/{b}": v for (a, b), v in med.items()},
            "median_cpu": {f"{a}/{b}": v for (a, b), v in med_cpu.items()}, "max_abs_diff": diff,
            "load": os.getloadavg()[0]}


def post_markdown(r: dict) -> str:
    m, c = r["median"], r["median_cpu"]
    lines = [f"{r['scene']} ({r['quality']}: map {r['map']}, {r['texels']} texels), median of {r['repeats']} "
             f"(load average {r['load']:.1f} at the end):", "",
             "| per bounce pass | numpy s (CPU s) | compiled s (CPU s, 2 threads) | speed-up wall (CPU) |",
             "|---|---|---|---|"]
    for key, label in (("filter_first", "chart filter, order 2, 30 ch. (first pass: + regression weights)"),
                       ("filter_cached", "chart filter, order 2, 30 ch. (later passes: cached weights)"),
                       ("dilate", "dilate, 3 ch.")):
        a, b, ca, cb = m[f"numpy/{key}"], m[f"compiled/{key}"], c[f"numpy/{key}"], c[f"compiled/{key}"]
        lines.append(f"| {label} | {a:.3f} ({ca:.3f}) | {b:.3f} ({cb:.3f}) | {a / b:.1f}x ({ca / cb:.1f}x) |")
    a = m["numpy/filter_cached"] + m["numpy/dilate"]
    b = m["compiled/filter_cached"] + m["compiled/dilate"]
    ca = c["numpy/filter_cached"] + c["numpy/dilate"]
    cb = c["compiled/filter_cached"] + c["compiled/dilate"]
    lines.append(f"| **a later pass's filter + dilate** | **{a:.3f} ({ca:.3f})** | **{b:.3f} ({cb:.3f})** | "
                 f"**{a / b:.1f}x ({ca / cb:.1f}x)** |")
    lines.append("")
    lines.append(f"largest difference of the filtered maps: {r['max_abs_diff']:.3g}")
    return "\n".join(lines)


def _row_ids_unique(key: np.ndarray) -> np.ndarray:
    """The vertex welding by np.unique over rows (the lexsort's alternative)."""
    return np.unique(key, axis=0, return_inverse=True)[1].reshape(-1)


def seam_bench(scene_path: str, quality: str = "draft", repeats: int = 3) -> dict:
    from baker import seams

    scene, cfg, size, work, _ = _atlas(scene_path, quality)
    tris = work.tris
    rng = np.random.default_rng(0)
    new_ids = seams.row_ids
    rows = {}
    systems = {}
    for version in ("unique", "lexsort"):
        rows[version] = {"find": [], "build": [], "rgb": [], "ch30": []}
    seams.bilinear_footprint(np.zeros((1, 2)), (4, 4))  # compile / load the kernels first
    for _ in range(repeats):
        for version, ids in (("unique", _row_ids_unique), ("lexsort", new_ids)):
            seams.row_ids = ids
            try:
                t0 = time.perf_counter()
                found = seams.find_seams(tris, size)
                t1 = time.perf_counter()
                pa, pb = seams.stitch_points(found, cfg.stitch_density)
                system = seams.build_system(pa, pb, size, cfg.stitch_lambda)
                t2 = time.perf_counter()
            finally:
                seams.row_ids = new_ids
            k = len(system.texels)
            system.solve(rng.random((k, 3)))
            t3 = time.perf_counter()
            system.solve(rng.random((k, 30)))
            t4 = time.perf_counter()
            for name, v in (("find", t1 - t0), ("build", t2 - t1), ("rgb", t3 - t2), ("ch30", t4 - t3)):
                rows[version][name].append(v)
            systems[version] = (found, system)
    (_, sa), (fb, sb) = systems["unique"], systems["lexsort"]
    same = (np.array_equal(sa.idx, sb.idx) and np.array_equal(sa.w, sb.w) and np.array_equal(sa.texels, sb.texels))
    return {"scene": scene.name, "quality": quality, "map": f"{size[0]}x{size[1]}", "triangles": len(tris),
            "seam_edges": len(fb), "creases": int(fb.crease.sum()), "points": sb.points,
            "seam_texels": len(sb.texels), "iterations": sb.iterations, "repeats": repeats, "same_system": bool(same),
            "median": {v: {k: float(np.median(x)) for k, x in d.items()} for v, d in rows.items()}}


def seam_markdown(r: dict) -> str:
    k = r["seam_texels"]
    lines = [f"{r['scene']} ({r['quality']}: map {r['map']}, {r['triangles']} triangles, {r['seam_edges']} seam "
             f"edges of which {r['creases']} creases, {r['points']} stitch points, {k} seam texels, "
             f"{r['iterations']} CG iterations; the same system with either welding: {r['same_system']}), "
             f"median of {r['repeats']}:", "",
             "| welding | find seams s | points + build s | solve RGB s | find + build + RGB s | µs per seam texel "
             "| solve 30 ch. s |", "|---|---|---|---|---|---|---|"]
    for v in ("unique", "lexsort"):
        m = r["median"][v]
        tot = m["find"] + m["build"] + m["rgb"]
        lines.append(f"| {v} | {m['find']:.3f} | {m['build']:.3f} | {m['rgb']:.3f} | {tot:.3f} | "
                     f"{tot / max(k, 1) * 1e6:.1f} | {m['ch30']:.3f} |")
    b, a = r["median"]["unique"], r["median"]["lexsort"]
    lines.append("")
    lines.append(f"the lexsort against np.unique: find seams {b['find'] / a['find']:.1f}x faster; find + build + RGB solve "
                 f"{(b['find'] + b['build'] + b['rgb']) / (a['find'] + a['build'] + a['rgb']):.1f}x")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight study scalebench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("what", choices=("post", "seams"))
    ap.add_argument("scene", type=Path)
    ap.add_argument("--quality", default="draft", choices=("draft", "default", "high"))
    ap.add_argument("--repeats", type=int, default=3)
    return ap


def command(args) -> int:
    if args.repeats < 1:
        raise DirlightError(f"--repeats must be >= 1, got {args.repeats}")
    if args.what == "post":
        print(post_markdown(post_bench(args.scene, args.quality, args.repeats)))
    else:
        print(seam_markdown(seam_bench(args.scene, args.quality, args.repeats)))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
