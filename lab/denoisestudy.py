"""The gathered light's filters against a high-sample bake: none, the chart filter, OIDN.

    dirlight study denoise SCENE [--samples 32[,256...]] [--reference-samples 2048] [--noise-floor]
                           [--ablation] [--workdir DIR] [--json F]

Bakes SCENE at each of --samples with `denoise` = none, chart and oidn, and once at
--reference-samples with none (seed + 1: its noise independent of theirs) as the reference, all
on the same atlas; then, over the reference's valid texels, prints each bake's rel. MAE against
the reference (docs/design.md §4.2: Σ|Y - Y_ref| / Σ Y_ref on luminance) of the sun-free
irradiance (the irradiance_nosun map in a scene with a sun, else irradiance: the sun's direct
light is never filtered) and of the sun-free SH (all nine coefficients, Σ|Y(c) - Y(c_ref)| /
Σ|Y(c_ref)|), the filter's wall and CPU seconds in the bake (the manifest's stats.denoise, all
passes; CPU: the bake's process, OIDN's threads included) and the bake's seconds. The
reference's own noise is in every number; --noise-floor bakes a second reference (seed + 2) and
prints their rel. MAE over sqrt(2), about one reference's own error (docs/design.md §4.2, the
noise floor). The probes and props bake at their cheapest (the study reads the lightmap only).
--ablation adds what chose baker/denoise.py's layout (`ablation`). The bakes go into --workdir
(reused when current there) or a temporary folder removed after.
"""

from __future__ import annotations

import argparse
import math
import tempfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from baker.color import LUMINANCE

FILTERS = ("none", "chart", "oidn")


def config(scene, samples: int, denoise: str, seed: int, workers: int | None):
    """The study's BakeConfig: the scene's own settings but samples, the filter and the seed; the
    probes and the props at their cheapest (they do not enter the lightmap)."""
    from baker.bake import resolve_config

    return resolve_config(scene, samples=samples, denoise=denoise, seed=seed, workers=workers, probe_spacing=100.0,
                          probe_samples=64, prop_resolution=2, prop_rays=16)


def measures(bake, ref) -> dict:
    """rel. MAE of the sun-free irradiance and SH of `bake` against `ref` over ref's valid texels,
    and the bake's filter and total seconds."""
    name = "irradiance_nosun" if "irradiance_nosun" in ref.maps else "irradiance"
    valid = ref.valid
    y, y_ref = bake.maps[name][valid] @ LUMINANCE, ref.maps[name][valid] @ LUMINANCE
    sh = bake.sh_nosun if bake.sh_nosun is not None else bake.sh
    sh_ref = ref.sh_nosun if ref.sh_nosun is not None else ref.sh
    c, c_ref = sh[valid] @ LUMINANCE, sh_ref[valid] @ LUMINANCE
    stats = bake.manifest["stats"]
    return {"irradiance_rel_mae": float(np.abs(y - y_ref).sum() / y_ref.sum()),
            "sh_rel_mae": float(np.abs(c - c_ref).sum() / np.abs(c_ref).sum()),
            "denoise_seconds": stats["denoise"]["seconds"], "denoise_cpu_seconds": stats["denoise"]["cpu_seconds"],
            "bake_seconds": stats["seconds"], "map": name, "texels": int(valid.sum())}


def run(scene_path: Path, samples: tuple[int, ...], ref_samples: int, seed: int, workers: int | None, workdir: Path,
        log, noise_floor: bool = False, ablate: bool = False) -> dict:
    from baker.bake import bake
    from baker.bakefolder import read_bake
    from baker.scene import load_scene

    scene = load_scene(scene_path)
    ref_cfg = config(scene, ref_samples, "none", seed + 1, workers)
    cfgs = {(n, d): config(scene, n, d, seed, workers) for n in samples for d in FILTERS}  # every check first
    ref = read_bake(bake(scene, ref_cfg, out=workdir / f"{scene.name}_{ref_samples}_reference.bake", log=log))
    rows = []
    for (n, d), cfg in cfgs.items():
        b = read_bake(bake(scene, cfg, out=workdir / f"{scene.name}_{n}_{d}.bake", log=log))
        rows.append({"samples": n, "filter": d, **measures(b, ref)})
    result = {"scene": str(scene_path), "reference_samples": ref_samples, "rows": rows, "size": ref.size}
    if ablate:
        result["ablation"] = ablation(scene, samples[0], seed, workers, ref, workdir, log)
    if noise_floor:
        other = read_bake(bake(scene, config(scene, ref_samples, "none", seed + 2, workers),
                               out=workdir / f"{scene.name}_{ref_samples}_reference_2.bake", log=log))
        m = measures(other, ref)
        result["noise_floor"] = {k: m[k] / math.sqrt(2) for k in ("irradiance_rel_mae", "sh_rel_mae")}
    return result


def _capture_last_pass(scene, cfg, out: Path, log) -> dict:
    """Bake `cfg` (forced) with baker.bake._denoise_gather wrapped (by name, as lab/stages.py
    wraps its stages) to keep the last pass's gathered light before its filter -> that pass's
    sh (n, 9, 3), E (n, 3), texel index (n,), size, valid map, labels and normal map."""
    from baker import bake as bake_mod

    kept, inner = {}, bake_mod._denoise_gather

    def keep(g, cfg_, texels, size, valid_map, labels, normal_map, last):
        if last:
            kept.update(sh=g.sh, e=g.irradiance, index=texels.index, size=size, valid=valid_map, labels=labels,
                        normal=normal_map, texels=texels)
        return inner(g, cfg_, texels, size, valid_map, labels, normal_map, last)

    bake_mod._denoise_gather = keep
    try:
        bake_mod.bake(scene, cfg, out=out, force=True, log=log)
    finally:
        bake_mod._denoise_gather = inner
    return kept


def _where_oidn_runs(scene, n: int, seed: int, workers, ref, workdir: Path, log) -> list[dict]:
    """The oidn bake with OIDN on every pass (SH and E), and with the chart filter on the passes
    before the last: the baker's _denoise_gather wrapped by name for the one bake."""
    from baker import bake as bake_mod
    from baker.bakefolder import read_bake

    inner = bake_mod._denoise_gather

    def every(g, cfg_, texels, size, valid_map, labels, normal_map, last):
        return inner(g, cfg_, texels, size, valid_map, labels, normal_map, True)

    def chart_before(g, cfg_, texels, size, valid_map, labels, normal_map, last):
        if last:
            return inner(g, cfg_, texels, size, valid_map, labels, normal_map, True)
        return inner(g, replace(cfg_, denoise="chart"), texels, size, valid_map, labels, normal_map, False)

    rows = []
    for name, fn in (("OIDN on every pass", every), ("the chart filter before the last pass", chart_before)):
        bake_mod._denoise_gather = fn
        try:
            out = workdir / f"{scene.name}_{n}_oidn_{fn.__name__}.bake"
            b = read_bake(bake_mod.bake(scene, config(scene, n, "oidn", seed, workers), out=out, force=True, log=log))
        finally:
            bake_mod._denoise_gather = inner
        rows.append({"variant": name, **measures(b, ref)})
    return rows


def _images(values: np.ndarray, parts: list, dilated: bool = False) -> tuple[list[np.ndarray], list[float]]:
    """Each Chart's (h, w, 3) image of values (H W, 3) (the product's mirrored fill, or a fill by
    dilation from the chart's texels) scaled to its mean luminance KEY -> (images, scales)."""
    from baker.denoise import KEY, fill
    from baker.post import dilate

    images, scales = [], []
    for c in parts:
        if dilated:
            img, known = np.zeros((c.shape[0] * c.shape[1], 3), np.float32), np.zeros(c.shape[0] * c.shape[1], bool)
            img[c.dst], known[c.dst] = values[c.src], True
            img, _ = dilate(img.reshape(*c.shape, 3), known.reshape(c.shape), rings=max(c.shape))
        else:
            img = fill(values, c)
        mean = float(np.mean(values[c.src] @ LUMINANCE))
        scales.append(mean / KEY if mean > 0 else 1.0)
        images.append(img / scales[-1])
    return images, scales


def _shelves(shapes: list[tuple[int, int]]) -> tuple[tuple[int, int], list[tuple[int, int]]]:
    """Image shapes -> (canvas shape, each image's corner): rows of images by height, about square."""
    width = max(max(w for _, w in shapes), int(math.ceil(math.sqrt(sum(h * w for h, w in shapes)))))
    corners, x, y, shelf = [None] * len(shapes), 0, 0, 0
    for k in sorted(range(len(shapes)), key=lambda k: -shapes[k][0]):
        h, w = shapes[k]
        if x + w > width:
            x, y, shelf = 0, y + shelf, 0
        corners[k], x, shelf = (y, x), x + w, max(shelf, h)
    return (y + shelf, width), corners


def _layouts(kept: dict, ref) -> dict:
    """The last pass's gathered E through OIDN four ways -> rel. MAE against the reference's
    sun-free irradiance: each chart alone (the product), alone with a dilated fill, the same
    images side by side in one image, the whole dilated atlas as one image; and how far the
    side-by-side result is from the alone one, relative to each chart's mean luminance."""
    from scipy import ndimage

    from baker.denoise import KEY, _filter_images, charts
    from baker.post import dilate, to_map

    valid, size = kept["valid"], kept["size"]
    e = to_map(kept["e"], kept["index"], size).reshape(-1, 3)
    parts = charts(valid, kept["labels"])
    r = ref.maps["irradiance_nosun" if "irradiance_nosun" in ref.maps else "irradiance"] @ LUMINANCE
    lab = np.where(valid, kept["labels"], 0)
    border = valid & (ndimage.maximum_filter(lab, 5) != ndimage.minimum_filter(lab, 5))  # 2 texels from an edge

    def err(x: np.ndarray) -> tuple[float, float]:
        y = x.reshape(*valid.shape, 3) @ LUMINANCE
        return tuple(float(np.abs(y[m] - r[m]).sum() / r[m].sum()) for m in (valid, border))

    def back(outs, scales) -> np.ndarray:
        out = e.copy()
        for c, o, sc in zip(parts, outs, scales, strict=True):
            out[c.src] = np.maximum(o.reshape(-1, 3)[c.dst] * sc, 0)
        return out

    images, scales = _images(e, parts)
    alone = back(_filter_images([(img, False, 1.0) for img in images]), scales)
    dilated = back(_filter_images([(img, False, 1.0) for img in _images(e, parts, dilated=True)[0]]), scales)
    shape, corners = _shelves([c.shape for c in parts])
    canvas = np.zeros((*shape, 3), np.float32)
    for img, (y, x) in zip(images, corners, strict=True):
        canvas[y : y + img.shape[0], x : x + img.shape[1]] = img
    (big,) = _filter_images([(canvas, False, 1.0)])
    packed = back([big[y : y + c.shape[0], x : x + c.shape[1]] for c, (y, x) in zip(parts, corners, strict=True)],
                  scales)
    whole_in, _ = dilate(e.reshape(*valid.shape, 3), valid)
    mean = float(np.mean(whole_in[valid] @ LUMINANCE))
    (whole,) = _filter_images([(whole_in * (KEY / mean), False, 1.0)])
    done = np.concatenate([c.src for c in parts])
    own = np.concatenate([np.full(len(c.src), np.mean(alone[c.src] @ LUMINANCE)) for c in parts])
    moved = np.abs(packed[done] @ LUMINANCE - alone[done] @ LUMINANCE) / np.maximum(own, 1e-30)
    return {"alone": err(alone), "alone, dilated fill": err(dilated), "side by side in one image": err(packed),
            "whole atlas as one image": err(whole * (mean / KEY)),
            "side by side against alone": {"mean": float(moved.mean()), "p99": float(np.percentile(moved, 99)),
                                           "max": float(moved.max())}}


SIZE_BINS = ((1, 24), (25, 100), (101, 1000), (1001, 1 << 30))  # valid texels of a chart


def _by_size(kept: dict, ref) -> list[dict]:
    """The last pass's gathered E unfiltered, chart-filtered (the bake's _filter_gather) and
    through OIDN chart by chart, every chart this time (min_texels 1) -> rel. MAE against the
    reference's sun-free irradiance per bin of chart size (SIZE_BINS)."""
    from baker import integrate
    from baker.bake import BakeConfig, _filter_gather
    from baker.denoise import _filter_images, charts
    from baker.post import to_map

    valid, size, index = kept["valid"], kept["size"], kept["index"]
    e = to_map(kept["e"], index, size).reshape(-1, 3)
    g = integrate.Result(kept["sh"], kept["e"], np.zeros(len(index), np.float32))
    filtered = _filter_gather(g, kept["texels"], size, valid, kept["labels"], kept["normal"], BakeConfig.filter_sigma)
    chart = to_map(filtered.irradiance, index, size).reshape(-1, 3)
    parts = charts(valid, kept["labels"], min_texels=1)
    images, scales = _images(e, parts)
    oidn = e.copy()
    for c, o, sc in zip(parts, _filter_images([(img, False, 1.0) for img in images]), scales, strict=True):
        oidn[c.src] = np.maximum(o.reshape(-1, 3)[c.dst] * sc, 0)
    name = "irradiance_nosun" if "irradiance_nosun" in ref.maps else "irradiance"
    r_all = ref.maps[name].reshape(-1, 3) @ LUMINANCE
    rows = []
    for lo, hi in SIZE_BINS:
        sel = [c for c in parts if lo <= len(c.src) <= hi]
        if not sel:
            continue
        src = np.concatenate([c.src for c in sel])
        r = r_all[src]
        rows.append({"texels": f"{lo}-{hi}" if hi < 1 << 30 else f">{lo - 1}", "charts": len(sel), "valid texels": len(src),
                     **{k: float(np.abs(x[src] @ LUMINANCE - r).sum() / r.sum())
                        for k, x in (("none", e), ("chart", chart), ("oidn", oidn))}})
    return rows


def ablation(scene, n: int, seed: int, workers, ref, workdir: Path, log) -> dict:
    """What chose baker/denoise.py's layout (docs/bake.md): where OIDN runs (two more bakes),
    and on the last pass of an unfiltered bake, how the charts meet the network and which charts
    any filter improves. The last two read the gathered light alone against the sun-free
    irradiance: a scene lit by the sun and the sky (the courtyard), no other lights."""
    kept = _capture_last_pass(scene, config(scene, n, "none", seed, workers),
                              workdir / f"{scene.name}_{n}_none_captured.bake", log)
    return {"samples": n, "where": _where_oidn_runs(scene, n, seed, workers, ref, workdir, log),
            "layouts": _layouts(kept, ref), "by_size": _by_size(kept, ref)}


def table(result: dict) -> str:
    w, h = result["size"]
    first = result["rows"][0]
    lines = [f"{result['scene']}: against {result['reference_samples']} samples (unfiltered), lightmap {w}x{h}, "
             f"{first['texels']} valid texels ({first['map']})", "",
             "| samples | filter | irradiance rel. MAE | SH rel. MAE | filter s (wall / CPU) | bake s |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['samples']} | {r['filter']} | {r['irradiance_rel_mae']:.4f} | {r['sh_rel_mae']:.4f} | "
                     f"{r['denoise_seconds']:.2f} / {r['denoise_cpu_seconds']:.2f} | {r['bake_seconds']:.1f} |")
    if "noise_floor" in result:
        nf = result["noise_floor"]
        lines.append(f"| {result['reference_samples']} | the reference's own (two seeds' rel. MAE / sqrt 2) | "
                     f"{nf['irradiance_rel_mae']:.4f} | {nf['sh_rel_mae']:.4f} | | |")
    if "ablation" in result:
        lines += ["", ablation_table(result["ablation"])]
    return "\n".join(lines)


def ablation_table(a: dict) -> str:
    lines = [f"Where OIDN runs ({a['samples']} samples; the product: the last pass alone, the row oidn above):", "",
             "| variant | irradiance rel. MAE | SH rel. MAE | filter s (wall / CPU) |", "|---|---|---|---|"]
    for r in a["where"]:
        lines.append(f"| {r['variant']} | {r['irradiance_rel_mae']:.4f} | {r['sh_rel_mae']:.4f} | "
                     f"{r['denoise_seconds']:.2f} / {r['denoise_cpu_seconds']:.2f} |")
    lay = a["layouts"]
    lines += ["", "The last pass's gathered irradiance through OIDN (rel. MAE against the reference, all valid "
                  "texels and those within 2 texels of their chart's edge):", "",
              "| layout | rel. MAE | at chart edges |", "|---|---|---|"]
    lines += [f"| {k} | {v[0]:.4f} | {v[1]:.4f} |" for k, v in lay.items() if not isinstance(v, dict)]
    m = lay["side by side against alone"]
    lines += ["", f"side by side against alone, relative to each chart's mean: mean {m['mean']:.4f}, "
                  f"99th percentile {m['p99']:.4f}, max {m['max']:.4f}", "",
              "By chart size (the last pass's gathered irradiance, rel. MAE; OIDN on every chart):", "",
              "| chart texels | charts | valid texels | none | chart | oidn |", "|---|---|---|---|---|---|"]
    lines += [f"| {r['texels']} | {r['charts']} | {r['valid texels']} | {r['none']:.4f} | {r['chart']:.4f} | "
              f"{r['oidn']:.4f} |" for r in a["by_size"]]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from baker.errors import DirlightError
    from dirlight import args as args_
    from dirlight.jsonout import write_json

    ap = argparse.ArgumentParser(prog="dirlight study denoise", description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", type=Path)
    ap.add_argument("--samples", default="32", help="gather rays per texel of the filtered bakes, comma-separated")
    ap.add_argument("--reference-samples", type=int, default=2048, help="of the unfiltered reference bake")
    ap.add_argument("--noise-floor", action="store_true", help="also bake a second reference: the reference's own error")
    ap.add_argument("--ablation", action="store_true",
                    help="also what chose the denoiser's layout, at the first --samples: OIDN on every pass, charts "
                         "side by side or alone, the fill, the charts by size (three more bakes)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, help="bake processes (default: 2)")
    ap.add_argument("--workdir", type=Path, help="keep the bakes here (reused when current); default: a temporary folder")
    ap.add_argument("--json", type=Path, metavar="FILE", help="also write the numbers as one JSON object")
    args = ap.parse_args(argv)

    def body(a) -> int:
        samples = args_.int_list(a.samples, "--samples", 1, 1 << 16)
        if not 1 <= a.reference_samples <= 1 << 16:
            raise DirlightError(f"--reference-samples must be in [1, 65536], got {a.reference_samples}")
        if a.workdir is not None:
            if a.workdir.exists() and not a.workdir.is_dir():
                raise DirlightError(f"--workdir {a.workdir}: is a file, not a folder")
            a.workdir.mkdir(parents=True, exist_ok=True)
            result = run(a.scene, samples, a.reference_samples, a.seed, a.workers, a.workdir, args_.log, a.noise_floor,
                         a.ablation)
        else:
            with tempfile.TemporaryDirectory(prefix="dirlight_denoise_") as tmp:
                result = run(a.scene, samples, a.reference_samples, a.seed, a.workers, Path(tmp), args_.log,
                             a.noise_floor, a.ablation)
        print(table(result))
        if a.json is not None:
            write_json(a.json, result)
        return 0

    return args_.run(args, body)


if __name__ == "__main__":
    raise SystemExit(main())
