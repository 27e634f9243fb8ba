"""The reflection probes' study (issue #19, docs/reflections.md): run as a module.

    python3 -m dirlight.reflstudy accuracy SCENE [--cameras a,b] [--spp 4096] [--ssaa 8]
        per camera against the cached Mitsuba reference: FLIP, rel. MAE and 4x4 MAE of ad and
        ad+probes (with the sun as its own layer where the scene has one, as the default), the
        error in the region (REGION: floor pixels in front of the room's barrel), and the
        alternatives of the highlight blend and of the normalisation;
    python3 -m dirlight.reflstudy bake SCENE [--resolutions 16,32,64,128] [--repeats 3]
        the probes captured again from the scene's bake at each resolution: bake seconds (median
        of the repeats) and stored bytes per probe.

    python3 -m dirlight.reflstudy frames SCENE OUT.npz [--ssaa 2]   then   ... diff A.npz B.npz
        every camera's frame in the scene's default mode, saved; the largest difference per
        camera between two such files (the same bake drawn by two checkouts: PYTHONPATH picks).

Not a `dirlight` subcommand: dirlight/cli.py is being reworked elsewhere (the Dask backend).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

# the floor in front of the room's barrel (world x, z ranges on y = 0): where the window's glossy
# reflection lands for the inside camera (the issue's FLIP map); its pixels' bounding box is the region
REGION = {"room": {"inside": ((-1.3, 0.0), (0.3, 1.6))}}
# the alternatives compared, each as ReflectionProbes attributes on top of the defaults (viewer.shading):
# the share of the pair's directional highlight kept under a probe at roughness 0 and 1; the
# normalisation's clamp, and the direction its irradiances are taken at; the roughness fade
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


def _render(scene, bake, camera, size, ssaa, mode, **probe_attrs):
    from viewer.camera import View
    from viewer.context import headless_context
    from viewer.renderer import Renderer
    from viewer.shading import split_variant
    from viewer.shot import render_view

    base, layer = split_variant(mode)
    r = Renderer(headless_context(), scene, bake, mode=base, shadows=False, sun_layer=layer)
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
    from viewer import shading
    from viewer.reference import render_reference_timed
    from viewer.shading import default_variant, split_variant

    # the ReflectionProbes attributes the ALTERNATIVES set, at their defaults (viewer/passes/reflections.py)
    defaults = {"highlight": shading.PROBE_HIGHLIGHT, "norm": shading.PROBE_NORM_RANGE, "norm_at_r": shading.PROBE_NORM_AT_R,
                "fade": shading.PROBE_ROUGHNESS_FADE, "distance_roughness": shading.PROBE_DISTANCE_ROUGHNESS}
    layer = split_variant(default_variant(scene, bake))[1]
    sfx = "+sun" if layer else ""
    size = tuple(scene.render_size)
    out = {"scene": scene.name, "spp": spp, "ssaa": ssaa, "size": list(size), "cameras": {}}
    for name in cameras:
        cam = scene.camera(name)
        ref = render_reference_timed(scene, cam, size=size, spp=spp, seed=0)
        log(f"{name}: reference {'cached' if ref.cached else 'rendered'} ({ref.path})")
        box = region_box(scene, cam, size)
        rows = {}
        for mode in ("ad" + sfx, "ad+probes" + sfx):
            rows[mode] = metrics_row(_render(scene, bake, cam, size, ssaa, mode), ref.image, scene.exposure, box)
        for label, attrs in ALTERNATIVES.items():
            if all(defaults[k] == v for k, v in attrs.items()):  # the default's own row: that render again
                rows[label] = rows["ad+probes" + sfx]
                continue
            img = _render(scene, bake, cam, size, ssaa, "ad+probes" + sfx, **attrs)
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


def main(argv=None) -> int:
    from baker.bakefolder import read_bake
    from baker.errors import DirlightError
    from baker.scene import load_scene

    ap = argparse.ArgumentParser(prog="python3 -m dirlight.reflstudy")
    sub = ap.add_subparsers(dest="what", required=True)
    a = sub.add_parser("accuracy")
    a.add_argument("scene")
    a.add_argument("--cameras")
    a.add_argument("--spp", type=int, default=4096)
    a.add_argument("--ssaa", type=int, default=8)
    b = sub.add_parser("bake")
    b.add_argument("scene")
    b.add_argument("--resolutions", default="16,32,64,128")
    b.add_argument("--repeats", type=int, default=3)
    f = sub.add_parser("frames")
    f.add_argument("scene")
    f.add_argument("out")
    f.add_argument("--ssaa", type=int, default=2)
    d = sub.add_parser("diff")
    d.add_argument("a")
    d.add_argument("b")
    for p in (a, b, f):
        p.add_argument("--bake-dir", help="default: the scene's NAME.bake")
    args = ap.parse_args(argv)
    if args.what == "diff":
        fa, fb = np.load(args.a), np.load(args.b)
        for k in fa.files:
            print(f"{k}: largest difference {float(np.abs(fa[k] - fb[k]).max()):.3g} (mean radiance {float(fa[k].mean()):.4f})")
        return 0
    try:
        from baker.bakefolder import default_folder

        scene = load_scene(args.scene)
        bake = read_bake(args.bake_dir or default_folder(scene.path))
        log = lambda m: print(m, file=sys.stderr)  # noqa: E731
        if args.what == "frames":
            import baker
            from viewer.shading import default_variant
            from viewer.shot import render_linear

            frames = {c.name: render_linear(scene, bake, c, ssaa=args.ssaa) for c in scene.cameras}
            np.savez(args.out, **frames)
            print(f"{args.out}: {', '.join(frames)} in {default_variant(scene, bake)} (code: {Path(baker.__file__).parent.parent})")
        elif args.what == "accuracy":
            cams = args.cameras.split(",") if args.cameras else [c.name for c in scene.cameras]
            print(format_accuracy(accuracy(scene, bake, cams, args.spp, args.ssaa, log)))
        else:
            if not scene.reflection_probes:
                raise DirlightError(f"{scene.path} names no [[reflection_probe]]")
            res = [int(x) for x in args.resolutions.split(",")]
            print(format_bake(bake_table(scene, bake, res, args.repeats, log), scene.name, args.repeats))
    except DirlightError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
