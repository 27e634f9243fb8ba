"""`dirlight study sunstudy SCENE`: the sun layer's mask encodings against lightmap texel density.

For each texel density the scene is baked into a temporary folder; then, per encoding (the talk's
pair with the sun inside, the sun layer with the "visibility" mask, with the "distance" mask):
  - the mask's own error: at the surface points the scene's cameras see (one primary ray per pixel
    of a 160 x 120 grid, embree), facing the sun, the decoded mask at the point's lightmap UV
    (bilinear, magnified: a pixel footprint of 1/16 texel) against the sun's visibility traced
    there with MASK_RAYS rays over the disk (Monte Carlo, independent of the bake's rays): mean
    |error| over all points and over the penumbra points (traced visibility strictly between 0.02 and
    0.98: the same points at every density, as the truth does not depend on the bake);
  - the image error of every camera against the Mitsuba reference (viewer/compare.py): FLIP and
    relative MAE, the worst camera and the mean.
Bytes per texel are the lightmaps the mode reads as stored (viewer.shading.storage_bytes).
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import numpy as np

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.errors import DirlightError
from baker.scene import Scene
from baker.variant import Base, Variant
from dirlight import args as args_

MASK_RAYS = 256  # sun rays per point of the mask's Monte Carlo truth
GRID = (160, 120)  # primary rays per camera for the mask's sample points
PENUMBRA = (0.02, 0.98)  # traced visibility between these: a point in a penumbra
ENCODINGS = ((Variant(Base.AD), None), (Variant(Base.AD, sun=True), "visibility"), (Variant(Base.AD, sun=True), "distance"))


def mask_points(scene: Scene, b, tracer, tris) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Surface points the cameras see that face the sun -> positions (n, 3), lightmap UVs (n, 2),
    face normals (n, 3)."""
    from viewer.camera import View, pixel_rays

    fn = tris.face_normal.astype(np.float64)
    sun = np.asarray(scene.sun.direction, np.float64)
    out_p, out_uv, out_n = [], [], []
    for cam in scene.cameras:
        view = View.from_camera(cam)
        d = pixel_rays(view, GRID).reshape(-1, 3)
        o = np.broadcast_to(np.asarray(view.position, np.float64), d.shape)
        hits = tracer.intersect(o, d)
        ok = hits["geomID"] >= 0
        prim = hits["primID"][ok]
        bary = np.stack([1 - hits["u"][ok] - hits["v"][ok], hits["u"][ok], hits["v"][ok]], 1).astype(np.float64)
        keep = (np.einsum("nc,nc->n", fn[prim], d[ok]) < 0) & (fn[prim] @ sun > 0.02)
        out_p.append(np.einsum("nk,nkc->nc", bary, tris.positions[prim].astype(np.float64))[keep])
        out_uv.append(np.einsum("nk,nkc->nc", bary, tris.uv1[prim].astype(np.float64))[keep])
        out_n.append(fn[prim][keep])
    return np.concatenate(out_p), np.concatenate(out_uv), np.concatenate(out_n)


def traced_visibility(scene: Scene, tracer, points: np.ndarray, normals: np.ndarray, eps: float,
                      seed: int = 7) -> np.ndarray:
    """(n,) the fraction of MASK_RAYS rays, uniform over the sun's disk, that leave points (n, 3)
    above their face normal and reach the sky."""
    from baker.sampling import stratified, to_world, uniform_cone

    rng = np.random.default_rng(seed)
    n = len(points)
    cos_max = math.cos(math.radians(scene.sun.angular_diameter_deg) / 2)
    sun = np.broadcast_to(np.asarray(scene.sun.direction, np.float64), (n, 3)).copy()
    dirs = to_world(uniform_cone(stratified(rng, n, MASK_RAYS), cos_max), sun)
    o = np.repeat(points + normals * eps, MASK_RAYS, 0)
    vis = ~tracer.occluded(o, dirs.reshape(-1, 3)).reshape(n, MASK_RAYS)
    above = np.einsum("nkc,nc->nk", dirs, normals) > 0
    return (vis & above).mean(1)


def mask_errors(scene: Scene, b) -> dict:
    """Both encodings' decoded mask against the traced truth at the cameras' sunward points."""
    from baker import sunmask
    from baker.bake import scene_eps
    from baker.geometry import flatten
    from baker.integrate import bilinear
    from baker.sides import split_double_sided

    sc = split_double_sided(scene)
    tris = flatten(sc, b.atlas)
    tracer = tris.tracer()
    p, uv, nrm = mask_points(sc, b, tracer, tris)
    truth = traced_visibility(sc, tracer, p, nrm, scene_eps(sc))  # the offset the bake's rays start at
    m = bilinear(b.maps["sun_mask"], uv)
    enc = sunmask.encode(m[None])[0] / 255.0
    near = (truth > PENUMBRA[0]) & (truth < PENUMBRA[1])
    out = {"points": int(len(p)), "edge_points": int(near.sum())}
    for name, val in (("visibility", sunmask.decode_visibility(enc[:, 0])),
                      ("distance", sunmask.decode_distance(enc[:, 1], enc[:, 2], 1 / 16))):
        err = np.abs(val - truth)
        out[name] = {"mae": float(err.mean()), "mae_edges": float(err[near].mean()) if near.any() else None}
    return out


def study(scene: Scene, densities, spp: int = 1024, ssaa: int = 8, log=print) -> dict:
    """Bake at each density (texels per metre), measure each encoding -> {"rows": [...], ...}."""
    from viewer.compare import compare

    if scene.sun is None:
        from baker.errors import DirlightError

        raise DirlightError(f"{scene.path} has no [sun]: no sun layer to study")
    rows = []
    with tempfile.TemporaryDirectory(prefix="dirlight-sunstudy-") as tmp:
        for density in densities:
            cfg = resolve_config(scene, texel_density=float(density))
            t = time.perf_counter()
            b = read_bake(bake(scene, cfg, out=Path(tmp) / f"{density}.bake", log=log))
            seconds = time.perf_counter() - t
            masks = mask_errors(scene, b)
            for mode, encoding in ENCODINGS:
                per = [compare(scene, b, cam.name, spp=spp, ssaa=ssaa, outdir=None, log=log, variant=mode,
                               sun_mask=encoding) for cam in scene.cameras]
                flips, maes = [r["flip_mean"] for r in per], [r["rel_mae"] for r in per]
                rows.append({
                    "texel_density": float(density), "texels": b.manifest["stats"]["texels"], "bake_seconds": seconds,
                    "mode": str(mode), "encoding": encoding or "pair", "bytes_per_texel": per[0]["bytes_per_texel"],
                    "flip_worst": float(max(flips)), "flip_mean": float(np.mean(flips)),
                    "rel_mae_worst": float(max(maes)), "rel_mae_mean": float(np.mean(maes)),
                    "per_camera": {r["camera"]: {"flip": r["flip_mean"], "rel_mae": r["rel_mae"]} for r in per},
                    "mask_mae": None if encoding is None else masks[encoding]["mae"],
                    "mask_mae_edges": None if encoding is None else masks[encoding]["mae_edges"],
                    "mask_points": masks["points"], "mask_edge_points": masks["edge_points"]})
                log(f"sunstudy: {density} texels/m, {rows[-1]['encoding']}: FLIP worst {rows[-1]['flip_worst']:.4f}")
    return {"scene": scene.name, "spp": spp, "ssaa": ssaa, "cameras": [c.name for c in scene.cameras],
            "sun_deg": scene.sun.angular_diameter_deg, "default_density": scene.bake.texel_density, "rows": rows}


def markdown(result: dict) -> str:
    head = ("| texels/m | texels | encoding | bytes/texel | mask MAE (all / penumbra) | FLIP worst / mean "
            "| rel. MAE worst / mean |\n|---|---|---|---|---|---|---|\n")
    lines = []
    for r in result["rows"]:
        mask = "-" if r["mask_mae"] is None else f"{r['mask_mae']:.4f} / {r['mask_mae_edges']:.4f}"
        lines.append(f"| {r['texel_density']:g} | {r['texels']} | {r['encoding']} | {r['bytes_per_texel']} | {mask} | "
                     f"{r['flip_worst']:.4f} / {r['flip_mean']:.4f} | {r['rel_mae_worst']:.4f} / {r['rel_mae_mean']:.4f} |")
    return (f"{result['scene']}, cameras {', '.join(result['cameras'])}, Mitsuba {result['spp']} spp, sun "
            f"{result['sun_deg']}° across; mask error at {result['rows'][0]['mask_points']} visible sunward points "
            f"({result['rows'][0]['mask_edge_points']} in a penumbra; 16x magnified), traced with {MASK_RAYS} rays "
            "each\n\n" + head + "\n".join(lines))


def chart(result: dict, path) -> Path:
    """Worst-camera FLIP and the mask's error near edges against texel density, per encoding."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    colours = {"pair": "tab:blue", "visibility": "tab:orange", "distance": "tab:green"}
    for enc, style in (("pair", "o-"), ("visibility", "s-"), ("distance", "^-")):
        rows = [r for r in result["rows"] if r["encoding"] == enc]
        x = [r["texel_density"] for r in rows]
        label = {"pair": "the talk's pair (sun inside)", "visibility": "sun layer, visibility (1 B)",
                 "distance": "sun layer, distance + penumbra (2 B)"}[enc]
        axes[0].plot(x, [r["flip_worst"] for r in rows], style, label=label, color=colours[enc])
        if enc != "pair":
            axes[1].plot(x, [r["mask_mae_edges"] for r in rows], style, label=label + ", penumbra points",
                         color=colours[enc])
            axes[1].plot(x, [r["mask_mae"] for r in rows], style.replace("-", ":"), label=label + ", all points",
                         color=colours[enc], alpha=0.6)
    axes[0].axvline(result["default_density"], color="0.7", lw=0.8)
    axes[1].axvline(result["default_density"], color="0.7", lw=0.8)
    axes[0].set(xlabel="lightmap texels per metre", ylabel="FLIP, worst camera", title="image error against Mitsuba")
    axes[1].set(xlabel="lightmap texels per metre", ylabel="mean |mask - traced visibility|",
                title="the mask at the points the cameras see, magnified 16x")
    for ax in axes:
        ax.set_xscale("log", base=2)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(f"{result['scene']}: sun-layer mask encodings against texel density")
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study sunstudy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--densities", default="3,4.5,6,9,12", help="texels per metre (comma-separated)")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--chart", type=Path, help="write the chart (PNG)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write every number of the table as one JSON object")

    return p


def command(args) -> int:
    densities = args_.number_list(args.densities, "--densities", 0.5, 256, "in [0.5, 256] texels/m")
    scene = args_.load(args.scene)
    if scene.sun is None:
        raise DirlightError(f"{scene.path} has no [sun]: no sun layer to study")
    if not scene.cameras:
        raise DirlightError(f"{scene.path} has no [[camera]] to compare")
    result = study(scene, densities, args.spp, args.ssaa, log=args_.log)
    print(markdown(result))
    if args.chart:
        print(f"chart: {chart(result, args.chart)}")
    if args.json:
        from dirlight.jsonout import write_json

        default = [r for r in result["rows"] if r["encoding"] == "distance"
                   and r["texel_density"] == scene.bake.texel_density]
        top = {"rel_mae": default[0]["rel_mae_worst"], "flip": default[0]["flip_worst"]} if default else \
            {"rel_mae": None, "flip": None}
        write_json(args.json, {"command": "sunstudy", **top, **result})
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
