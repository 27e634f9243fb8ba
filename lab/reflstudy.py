"""The reflection probes' study (docs/reflections.md).

    dirlight study reflstudy accuracy SCENE [--cameras a,b] [--spp 4096] [--ssaa 8]
        per camera against the cached Mitsuba reference: FLIP, rel. MAE and 4x4 MAE of ad and
        ad+probes (with the sun as its own layer where the scene has one, as the default), the
        error in the region (REGION: floor pixels in front of the room's barrel), and the
        alternatives of the highlight blend and of the normalisation;
    dirlight study reflstudy bake SCENE [--resolutions 16,32,64,128] [--repeats 3]
        the probes captured again from the scene's bake at each resolution: bake seconds (median
        of the repeats) and stored bytes per probe.

    dirlight study reflstudy specular SCENE [--camera inside] [--rays 200000]
        where the region's error comes from: at points of the region's floor, the specular of the
        glTF lobe over the baked radiance by Monte Carlo from the point, the split sum evaluated at
        the point, and the baked probe (specular_split);

    dirlight study reflstudy frames SCENE OUT.npz [--ssaa 2]   then   ... diff A.npz B.npz
        every camera's frame in the scene's default mode, saved; the largest difference per
        camera between two such files (the same bake drawn by two checkouts: PYTHONPATH picks).

Not a `dirlight` subcommand: dirlight/cli.py is being reworked elsewhere (the Dask backend).
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from pathlib import Path

import numpy as np

from baker.color import LUMINANCE
from baker.errors import DirlightError
from dirlight import args as args_

# the floor in front of the room's barrel (world x, z ranges on y = 0): where the window's glossy
# reflection lands for the inside camera (the issue's FLIP map); its pixels' bounding box is the region
REGION = {"room": {"inside": ((-1.3, 0.0), (0.3, 1.6))}}
# the alternatives compared, each as ReflectionProbes attributes on top of the defaults (viewer.shading):
# the share of the pair's directional highlight kept under a probe at roughness 0 and 1; the
# normalisation's clamp, and the direction its irradiances are taken at; the roughness fade; whether
# overlapping probes nest or average; and "only": the bake's probes drawn (indices; None: all)
ALTERNATIVES = {
    "highlight: replace (default)": {"highlight": (0.0, 0.0)},
    "highlight: by roughness": {"highlight": (0.0, 1.0)},
    "highlight: add": {"highlight": (1.0, 1.0)},
    "normalisation: at the normal, darkening only, 1/4..1 (default)": {"norm": (0.25, 1.0)},
    "normalisation: at the normal, 1/4..4": {"norm": (0.25, 4.0)},
    "normalisation: at the normal, unclamped": {"norm": (1e-6, 1e6)},
    "normalisation: along r, 1/4..1": {"norm_at_r": True},
    "normalisation: along r, 1/4..4": {"norm_at_r": True, "norm": (0.25, 4.0)},
    "normalisation: off": {"norm": (1.0, 1.0)},
    "roughness fade 0.5-0.7 (default)": {"fade": (0.5, 0.7)},
    "no roughness fade": {"fade": (2.0, 3.0)},
    "distance-based roughness (default)": {"distance_roughness": True},
    "no distance-based roughness": {"distance_roughness": False},
    "probes: all, nested (default)": {"nested": True},
    "probes: all, averaged": {"nested": False},
    "probes: the first only (the room's centre)": {"only": (0,)},
    "as first built: at the normal, 1/4..4, by roughness, no fade or distance": {
        "fade": (2.0, 3.0), "norm_at_r": False, "norm": (0.25, 4.0), "highlight": (0.0, 1.0), "distance_roughness": False},
}


def region_box(scene, camera, size) -> tuple[int, int, int, int] | None:
    """(row0, row1, col0, col1) bounding the pixels whose rays meet y = 0 inside the REGION rectangle."""
    from viewer.camera import View, pixel_rays

    spec = REGION.get(scene.name, {}).get(camera.name)
    if spec is None:
        return None
    (x0, x1), (z0, z1) = spec
    view = View.from_camera(camera)
    d = pixel_rays(view, size)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -view.position[1] / d[..., 1]
    hit = view.position + t[..., None] * d
    m = (t > 0) & (hit[..., 0] >= x0) & (hit[..., 0] <= x1) & (hit[..., 2] >= z0) & (hit[..., 2] <= z1)
    rows, cols = np.nonzero(m)
    return int(rows.min()), int(rows.max()) + 1, int(cols.min()), int(cols.max()) + 1


def _render(scene, bake, camera, size, ssaa, variant, **probe_attrs):
    from viewer.camera import View
    from viewer.context import headless_context
    from viewer.renderer import Renderer
    from viewer.shot import render_view, shot_options

    only = probe_attrs.pop("only", None)
    if only is not None:
        from baker.reflections import ReflectionSet

        bake = copy.copy(bake)
        bake.reflections = ReflectionSet([p for i, p in enumerate(bake.reflections.probes) if i in only])
    r = Renderer(headless_context(), scene, bake, shot_options(scene, variant=variant))
    try:
        for k, v in probe_attrs.items():
            setattr(r.probes, k, v)
        return render_view(r, View.from_camera(camera), size, ssaa)
    finally:
        r.release()


def metrics_row(ours, ref, exposure, box) -> dict:
    from viewer import metrics
    from viewer.compare import image_metrics

    res = image_metrics(ours, ref, exposure)
    row = {"flip": res["flip_mean"], "rel_mae": res["rel_mae"], "mae4": res["rel_mae_block4"]}
    if box is not None:
        r0, r1, c0, c1 = box
        row["region_flip"] = float(res["flip_map"][r0:r1, c0:c1].mean())
        row["region_mae"] = metrics.relative_mae(ours[r0:r1, c0:c1], ref[r0:r1, c0:c1])
    return row


def accuracy(scene, bake, cameras, spp: int, ssaa: int, log=print) -> dict:
    """Per camera: the metrics of ad and ad+probes (their +sun forms where the scene's default has
    the sun layer), and of ad+probes with each of the ALTERNATIVES."""
    from baker.variant import Base, Variant, default_variant
    from viewer import shading
    from viewer.reference import render_reference_timed

    # the ReflectionProbes attributes the ALTERNATIVES set, at their defaults (viewer/passes/reflections.py)
    defaults = {"highlight": shading.PROBE_HIGHLIGHT, "norm": shading.PROBE_NORM_RANGE, "norm_at_r": shading.PROBE_NORM_AT_R,
                "fade": shading.PROBE_ROUGHNESS_FADE, "distance_roughness": shading.PROBE_DISTANCE_ROUGHNESS,
                "nested": True, "only": None}
    pair = Variant(Base.AD, sun=default_variant(scene).sun)
    probed = pair.with_probes(True)
    size = tuple(scene.render_size)
    out = {"scene": scene.name, "spp": spp, "ssaa": ssaa, "size": list(size), "cameras": {}}
    for name in cameras:
        cam = scene.camera(name)
        ref = render_reference_timed(scene, cam, size=size, spp=spp, seed=0)
        log(f"{name}: reference {'cached' if ref.cached else 'rendered'} ({ref.path})")
        box = region_box(scene, cam, size)
        rows = {}
        for v in (pair, probed):
            rows[str(v)] = metrics_row(_render(scene, bake, cam, size, ssaa, v), ref.image, scene.exposure, box)
        for label, attrs in ALTERNATIVES.items():
            if all(defaults[k] == v for k, v in attrs.items()):  # the default's own row: that render again
                rows[label] = rows[str(probed)]
                continue
            img = _render(scene, bake, cam, size, ssaa, probed, **attrs)
            rows[label] = metrics_row(img, ref.image, scene.exposure, box)
        out["cameras"][name] = {"region_box": box, "rows": rows}
    return out


def format_accuracy(res: dict) -> str:
    lines = [f"{res['scene']} against Mitsuba {res['spp']} spp, ours at ssaa {res['ssaa']}, {res['size'][0]}x{res['size'][1]}"]
    for name, c in res["cameras"].items():
        box = c["region_box"]
        reg = f"  region rows {box[0]}:{box[1]}, cols {box[2]}:{box[3]}" if box else ""
        lines += ["", f"camera {name}{reg}",
                  f"| {'shading':<72} | FLIP | rel. MAE | 4x4 MAE |" + (" region FLIP | region rel. MAE |" if box else ""),
                  "|---|---|---|---|" + ("---|---|" if box else "")]
        for label, r in c["rows"].items():
            line = f"| {label:<72} | {r['flip']:.4f} | {r['rel_mae']:.2%} | {r['mae4']:.2%} |"
            if box:
                line += f" {r['region_flip']:.4f} | {r['region_mae']:.2%} |"
            lines.append(line)
    return "\n".join(lines)


def bake_table(scene, bake, resolutions, repeats: int, log=print) -> list[dict]:
    """The scene's probes captured again from its bake's SH lightmap at each resolution."""
    from baker import integrate, reflections
    from baker.geometry import flatten
    from baker.sides import split_double_sided

    sc = split_double_sided(scene)
    tris = flatten(sc, bake.atlas)
    albedo = integrate.bounce_albedo(tris, sc.materials)
    tracer = tris.tracer()
    tracer.intersect(np.zeros((1, 3), np.float32), np.array([[0, 1, 0]], np.float32))  # the BVH, built once
    rows = []
    for res in resolutions:
        for e in sc.reflection_probes:
            e.resolution = int(res)
        secs, stats, made = [], None, None
        for _ in range(repeats):
            t = time.perf_counter()
            made, stats = reflections.bake_reflections(sc, tris, bake.sh, albedo, tracer=tracer, log=lambda m: None)
            secs.append(time.perf_counter() - t)
        per = [p for p in stats["probes"] if "resolution" in p]
        with tempfile.TemporaryDirectory() as tmp:  # the files as the bake folder holds them
            reflections.write(Path(tmp), made)
            exr = sum(f.stat().st_size for f in Path(tmp).glob("reflection_*.exr")) / max(len(per), 1)
        rows.append({"resolution": int(res), "probes": len(per), "levels": per[0]["levels"],
                     "seconds_per_probe": float(np.median(secs)) / max(len(per), 1),
                     "capture_seconds": float(np.median([p["capture_seconds"] for p in per])),
                     "bytes_per_probe": per[0]["bytes"], "exr_bytes_per_probe": exr,
                     "rays_per_probe": per[0]["rays"]})
        log(f"resolution {res}: {rows[-1]['seconds_per_probe']:.2f} s per probe")
    return rows


def format_bake(rows, scene_name: str, repeats: int) -> str:
    lines = [f"{scene_name}: reflection probes captured from the bake's SH lightmap (median of {repeats})",
             "| resolution | levels | rays | bake s / probe | of it capture s | KiB / probe as uploaded (RGB16F) "
             "| KiB / probe in the bake folder (EXR, zip) |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['resolution']} | {r['levels']} | {r['rays_per_probe']} | {r['seconds_per_probe']:.2f} | "
                     f"{r['capture_seconds']:.2f} | {r['bytes_per_probe'] / 1024:.1f} | {r['exr_bytes_per_probe'] / 1024:.1f} |")
    return "\n".join(lines)


def specular_split(scene, bake, camera, roughness=(0.3, 0.45), grid: int = 3, rays: int = 200_000,
                   seed: int = 1) -> list[dict]:
    """Where the region's probe error comes from, at grid x grid points of the REGION floor (normal
    +y, no normal map) seen from `camera`: the specular luminance of the glTF lobe (F Vis D, n.l)
    over the scene's baked radiance (probes.shade_rays: what the probe itself captures) by Monte
    Carlo from the point itself ("exact", with its standard error), the split sum evaluated at the
    point (the environment BRDF S(v) times the radiance prefiltered around R from the point: Karis's
    n = v = R weights D(h) (R.l), the same directions), and the baked probe (S(v) times
    probe_radiance, normalisation off). exact vs split sum: the split sum's own error; split sum vs
    probe: one capture point for the whole box (parallax to a box, no local occluders)."""
    from baker import brdf, integrate, probes
    from baker import reflections as rf
    from baker.geometry import flatten
    from baker.sides import split_double_sided

    spec = REGION.get(scene.name, {}).get(camera.name)
    if spec is None or bake.reflections is None:
        raise DirlightError(f"no region for {scene.name}/{camera.name}, or the bake holds no reflection probe")
    sc = split_double_sided(scene)
    tris = flatten(sc, bake.atlas)
    work = probes.make_work(sc, tris, bake.sh, integrate.bounce_albedo(tris, sc.materials), 1, 32, seed, None)
    rng = np.random.default_rng(seed)
    n = np.array([0.0, 1.0, 0.0])
    (x0, x1), (z0, z1) = spec
    rows = []
    for x in np.linspace(x0, x1, grid + 2)[1:-1]:
        for z in np.linspace(z0, z1, grid + 2)[1:-1]:
            p = np.array([x, 0.0, z])
            v = np.asarray(camera.position, np.float64) - p
            v /= np.linalg.norm(v)
            r = 2 * n * (n @ v) - v
            d = rng.normal(size=(rays, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)  # uniform on the sphere: pdf 1 / (4 pi)
            rad, _ = probes.shade_rays(work, np.repeat((p + 1e-3 * n)[None], rays, 0), d)
            lum = rad.astype(np.float64) @ LUMINANCE
            for rough in roughness:
                exact, se, prefiltered = specular_terms(d, lum, n, v, rough)
                s_v = float(np.mean(brdf.specular_albedo(np.array([n @ v]), np.array([rough]))))
                probe, _ = rf.probe_radiance(bake.reflections, p[None], n[None], r[None], np.array([rough]),
                                             np.array([1.0]), norm=(1.0, 1.0))
                rows.append({"point": p.tolist(), "roughness": rough, "exact": exact, "exact_se": se,
                             "split_sum": s_v * prefiltered, "probe": s_v * float(probe[0] @ LUMINANCE)})
    return rows


def specular_terms(d: np.ndarray, lum: np.ndarray, n: np.ndarray, v: np.ndarray, roughness: float) -> tuple[float, float, float]:
    """Directions d (m, 3) uniform on the sphere and the radiance luminance lum (m,) along them, at a
    point of normal n seen along v (3,) -> the glTF specular layer's reflected luminance
    (F Vis D (n.l) over the sphere, Monte Carlo with pdf 1 / 4 pi), its standard error, and the
    radiance prefiltered around R = reflect(-v, n) with Karis's n = v = R weights D(h) (R.l)."""
    from baker import brdf
    from baker import reflections as rf

    r = 2 * n * (n @ v) - v
    f = brdf.specular(np.broadcast_to(n, d.shape), d, np.broadcast_to(v, d.shape), roughness)
    g = 4 * np.pi * f * np.maximum(d @ n, 0) * lum
    h = d + r
    h /= np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-12)
    wt = rf.ggx_d(h @ r, roughness) * np.maximum(d @ r, 0)
    return float(g.mean()), float(g.std() / np.sqrt(len(d))), float(np.sum(wt * lum) / np.sum(wt))


def format_specular(rows, scene_name: str, camera: str) -> str:
    lines = [f"{scene_name} {camera}: specular luminance on the region's floor (the baked radiance; x 1000)",
             "| point (x, z) | roughness | exact (MC, ± 1 s.e.) | split sum at the point | probe | split sum / exact | probe / exact |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['point'][0]:.2f}, {r['point'][2]:.2f} | {r['roughness']:.2f} | {1e3 * r['exact']:.3f} ± "
                     f"{1e3 * r['exact_se']:.3f} | {1e3 * r['split_sum']:.3f} | {1e3 * r['probe']:.3f} | "
                     f"{r['split_sum'] / r['exact']:.2f} | {r['probe'] / r['exact']:.2f} |")
    tot = {k: sum(r[k] for r in rows) for k in ("exact", "split_sum", "probe")}
    lines.append(f"| all | | {1e3 * tot['exact']:.3f} | {1e3 * tot['split_sum']:.3f} | {1e3 * tot['probe']:.3f} | "
                 f"**{tot['split_sum'] / tot['exact']:.2f}** | **{tot['probe'] / tot['exact']:.2f}** |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight study reflstudy", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("accuracy", help="per camera against Mitsuba: FLIP, rel. MAE, 4x4 MAE, with and without probes")
    a.add_argument("scene", type=Path)
    a.add_argument("--cameras", help="comma-separated (default: every camera)")
    a.add_argument("--spp", type=int, default=4096)
    a.add_argument("--ssaa", type=int, default=8)
    b = sub.add_parser("bake", help="the probes' capture and prefilter cost per resolution")
    b.add_argument("scene", type=Path)
    b.add_argument("--resolutions", default="16,32,64,128")
    b.add_argument("--repeats", type=int, default=3)
    f = sub.add_parser("frames", help="every camera's linear frame into one .npz (for `diff`)")
    f.add_argument("scene", type=Path)
    f.add_argument("out", type=Path)
    f.add_argument("--ssaa", type=int, default=2)
    sp = sub.add_parser("specular", help="the region's specular by Monte Carlo, the split sum and the probe")
    sp.add_argument("scene", type=Path)
    sp.add_argument("--camera", default="inside")
    sp.add_argument("--rays", type=int, default=200_000)
    d = sub.add_parser("diff", help="the largest difference between two `frames` files")
    d.add_argument("a", type=Path)
    d.add_argument("b", type=Path)
    for p in (a, b, f, sp):
        p.add_argument("--bake-dir", type=Path, help="default: the scene's NAME.bake")
    return ap


def command(args) -> int:
    from baker.bakefolder import default_folder, read_bake

    if args.what == "diff":
        fa, fb = np.load(args.a), np.load(args.b)
        for k in fa.files:
            print(f"{k}: largest difference {float(np.abs(fa[k] - fb[k]).max()):.3g} (mean radiance {float(fa[k].mean()):.4f})")
        return 0
    scene = args_.load(args.scene)
    bake = read_bake(args.bake_dir or default_folder(scene.path))
    if args.what == "frames":
        from baker.variant import default_variant
        from viewer.shot import render_linear

        frames = {c.name: render_linear(scene, bake, c, ssaa=args.ssaa) for c in scene.cameras}
        np.savez(args.out, **frames)
        print(f"{args.out}: {', '.join(frames)} in {default_variant(scene)}")
    elif args.what == "specular":
        cam = scene.camera(args.camera)
        print(format_specular(specular_split(scene, bake, cam, rays=args.rays), scene.name, cam.name))
    elif args.what == "accuracy":
        cams = args.cameras.split(",") if args.cameras else [c.name for c in scene.cameras]
        print(format_accuracy(accuracy(scene, bake, cams, args.spp, args.ssaa, args_.log)))
    else:
        if not scene.reflection_probes:
            raise DirlightError(f"{scene.path} names no [[reflection_probe]]")
        res = args_.int_list(args.resolutions, "--resolutions", 4, 1024)
        print(format_bake(bake_table(scene, bake, res, args.repeats, args_.log), scene.name, args.repeats))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
