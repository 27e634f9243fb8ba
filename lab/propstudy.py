"""`dirlight study propstudy SCENE`: rigid-prop shadows (baker/props.py occlusion volumes) against
Mitsuba renders that contain the actual prop mesh, per grid resolution, beside sphere sets fitted
to the same mesh (baker/spherefit.py), with the passes' cost.

For each placement (a time on the prop's path; the scene's characters are left out) the reference
is rendered with the prop mesh and compared with the plain reference of the same seed; the region
"in and around the shadow" is dirlight/shadowstudy.py's shadow_region with the prop's own pixels
(embree ray casts of the placed mesh) and COVER_MARGIN pixels around them left out. Ours is
rendered with the prop drawn and its occlusion from a volume of each resolution, or from K fitted
spheres through the sphere occluder pass (the spheres not drawn), or with no shadow at all.

Cost (`timing`): every configuration's occluder pass (the prop pass, or the sphere pass) timed at
`TIME_SIZE`, full resolution, at the same view and placement, medians of `TIME_FRAMES` frames, plus
one sphere whose influence box is the prop grid's (the same coverage).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from baker.errors import DirlightError
from baker.props import DEFAULT_RESOLUTION
from baker.scene import Camera, Scene
from baker.variant import default_variant
from dirlight import args as args_
from viewer.camera import View
from viewer.shadowregion import VolumeConfigs, default_times, prop_region_rows

RESOLUTIONS = (4, 8, 16, 32, 48)
SPHERE_COUNTS = (1, 2, 4, 8, 16)
TIME_SIZE = (1280, 720)
TIME_FRAMES = 9
SUN_IMAGE_RESOLUTION = 32  # the volume whose light = "sun" images --outdir writes


def sphere_rows(spheres: np.ndarray, matrix: np.ndarray, margin: float, cone_rad: float) -> np.ndarray:
    """Spheres (k, 4) in the prop frame, placed by the rigid matrix, as occluder rows of one group;
    each acts out to `margin` beyond its surface (the prop volume's reach)."""
    from viewer.passes.occluders import occluder_rows

    m = np.asarray(matrix, np.float64)
    c = spheres[:, :3] @ m[:3, :3].T + m[:3, 3]
    return occluder_rows(spheres=np.c_[c, spheres[:, 3]], influence=spheres[:, 3] + margin, cone_rad=cone_rad, group=0)


def coverage_sphere(vol, matrix: np.ndarray, cone_rad: float) -> np.ndarray:
    """One sphere at the centre of the prop's grid box whose influence box is about that box
    (the same screen coverage): radius a quarter of the mesh's largest extent."""
    from viewer.passes.occluders import occluder_rows

    m = np.asarray(matrix, np.float64)
    centre = m[:3, :3] @ (0.5 * (vol.box[0] + vol.box[1])) + m[:3, 3]
    half = 0.5 * float(np.max(vol.box[1] - vol.box[0])) + vol.margin
    r = 0.25 * float(np.max(vol.box[1] - vol.box[0]))
    return occluder_rows(spheres=np.array([[*centre, r]]), influence=half, cone_rad=cone_rad)


def time_passes(renderer, view: View, size, frames: int = TIME_FRAMES, warmup: int = 2) -> dict[str, float]:
    """Median ms of every pass (viewer/bench.py pass_timer), at time 0 of whatever the renderer
    has been set to."""
    from viewer.bench import pass_medians, pass_timer

    return pass_medians(renderer, pass_timer(renderer.ctx), view, size, frames, warmup)


def _scene_meshes(scene: Scene) -> dict:
    """owner -> PropMesh of the scene's props; an error line when it has none."""
    from baker.props import prop_meshes

    meshes = prop_meshes(scene)
    if not meshes:
        from baker.errors import DirlightError

        raise DirlightError(f"{scene.path}: the scene has no [[occluder]] kind = \"prop\"")
    return meshes


class _Configs(VolumeConfigs):
    """The volume configurations and a fitted sphere set per count, ("spheres", k): the spheres
    through the sphere occluder pass (not drawn)."""

    def __init__(self, scene: Scene, meshes: dict, resolutions, counts, rays: int, log) -> None:
        from lab.spherefit import fit_spheres

        super().__init__(scene, meshes, resolutions, rays, log)
        self.spheres = {k: {o: fit_spheres(m.positions, m.indices, k) for o, m in meshes.items()} for k in counts}
        self.mesh_count = len(meshes)

    def nbytes(self, kind: str, key) -> int:
        return 48 * key * self.mesh_count if kind == "spheres" else super().nbytes(kind, key)  # 3 vec4 per sphere

    def apply(self, renderer, kind: str, key, placements) -> None:
        super().apply(renderer, "none" if kind == "spheres" else kind, key, placements)
        if kind == "spheres":
            renderer.set_shadows(True)
            rows = [sphere_rows(self.spheres[key][p.owner], p.matrix, self.margins[p.owner], p.cone_rad)
                    for p in placements]
            renderer.set_occluders(np.concatenate(rows) if rows else np.zeros((0, 12), np.float32))


def _timing_options(scene: Scene):
    """The frame the passes are timed in: deferred, full-resolution occluder passes, no characters drawn."""
    from viewer.options import FrameOptions

    return FrameOptions.for_scene(scene, deferred=True, characters=False).with_shadows(scale=1)


def study(scene: Scene, bake, camera=None, times=None, resolutions=RESOLUTIONS, counts=SPHERE_COUNTS,
          spp: int = 1024, ssaa: int = 4, rays: int = 256, timing: bool = True, log=print, outdir=None,
          cone_deg: float | None = None, mode=None) -> dict:
    """Every placement x configuration against the reference with the prop -> {"rows": [...], ...};
    a row: placement, kind ("none" | "volume" | "spheres" | "sun"), key (resolution or count), rel_mae,
    flip, bytes (texture memory) and, with timing, ms of its occluder pass. cone_deg overrides the
    light cone's half-angle of every configuration (default: the scene's)."""
    from viewer.context import headless_context
    from viewer.passes.props import scene_placements
    from viewer.renderer import Renderer

    cam = camera if isinstance(camera, Camera) else (scene.camera(camera) if camera else scene.cameras[0])
    meshes = _scene_meshes(scene)
    times = list(times) if times else default_times(scene)
    configs = _Configs(scene, meshes, resolutions, counts, rays, log)
    mode = mode or default_variant(scene)
    keys = [("none", None)] + [("volume", r) for r in resolutions] + [("spheres", k) for k in counts]
    if scene.sun is not None:  # every volume again with [shadows] light = "sun"
        keys += [("sun", r) for r in resolutions]
    shown = {("volume", SUN_IMAGE_RESOLUTION), ("spheres", max(counts, default=0)), ("none", None),
             ("sun", SUN_IMAGE_RESOLUTION)}

    def write(i, kind, key, ours, ref, region):
        if outdir is not None and (kind, key) in shown:
            _write(outdir, f"{scene.name}_{cam.name}_{i}_{kind}{key or ''}", ours, ref, region, scene.exposure)

    rows, pixels = prop_region_rows(scene, bake, cam, times, configs, keys, spp, ssaa, mode, cone_deg, log, write)
    timings = []
    if timing:
        renderer = Renderer(headless_context(), scene, bake, _timing_options(scene))
        try:
            timed = [k for k in keys[1:] if k[0] != "sun"]
            timings = _timings(renderer, configs, timed, View.from_camera(cam),
                               scene_placements(scene, times[len(times) // 2], cone_deg))
        finally:
            renderer.release()
    return {"scene": scene.name, "camera": cam.name, "times": times, "pixels": pixels, "rows": rows, "cone_deg": cone_deg,
            "mode": str(mode), "timing": timings, "bake_seconds": configs.bake_seconds, "spp": spp, "ssaa": ssaa, "rays": rays,
            "cells": {r: list(configs.volumes[r][0].shape) for r in resolutions}}


def _timings(renderer, configs: _Configs, keys, view: View, placements) -> list[dict]:
    """Each configuration's pass ms at TIME_SIZE (full resolution), and one sphere of the prop
    grid's coverage."""
    out = []
    renderer.set_props(placements)
    for kind, key in keys:
        configs.apply(renderer, kind, key, placements)
        ms = time_passes(renderer, view, TIME_SIZE)
        out.append({"kind": kind, "key": key, "props_ms": ms.get("props", 0.0),
                    "occluders_ms": ms.get("occluders", 0.0), "gbuffer_ms": ms.get("gbuffer", 0.0)})
    renderer.set_prop_volumes([])
    vols = [v for v in configs.volumes[max(configs.volumes)] if v.owner == placements[0].owner]
    renderer.set_occluders(coverage_sphere(vols[0], placements[0].matrix, placements[0].cone_rad))
    ms = time_passes(renderer, view, TIME_SIZE)
    out.append({"kind": "coverage sphere", "key": 1, "props_ms": 0.0,
                "occluders_ms": ms.get("occluders", 0.0), "gbuffer_ms": ms.get("gbuffer", 0.0)})
    return out


def prop_bench(scene: Scene, bake, camera=None, t: float | None = None, resolutions=RESOLUTIONS,
               counts=SPHERE_COUNTS, rays: int = 256, log=print) -> dict:
    """`dirlight study occluderbench SCENE --props`: the timing half of the study, no reference renders."""
    from viewer.context import headless_context
    from viewer.passes.props import scene_placements
    from viewer.renderer import Renderer

    cam = camera if isinstance(camera, Camera) else (scene.camera(camera) if camera else scene.cameras[0])
    meshes = _scene_meshes(scene)
    times = default_times(scene)
    t = times[len(times) // 2] if t is None else t
    configs = _Configs(scene, meshes, resolutions, counts, rays, log)
    renderer = Renderer(headless_context(), scene, bake, _timing_options(scene))
    try:
        keys = [("volume", r) for r in resolutions] + [("spheres", k) for k in counts]
        timing = _timings(renderer, configs, keys, View.from_camera(cam), scene_placements(scene, t))
    finally:
        renderer.release()
    return {"scene": scene.name, "camera": cam.name, "time": t, "timing": timing, "bake_seconds": configs.bake_seconds,
            "cells": {r: list(configs.volumes[r][0].shape) for r in resolutions},
            "bytes": {r: sum(v.nbytes for v in configs.volumes[r]) for r in resolutions}}


def bench_markdown(report: dict) -> str:
    head = ("| occluder | prop pass ms | sphere pass ms | G-buffer ms | memory | bake s |\n|---|---|---|---|---|---|\n")
    lines = []
    for r in report["timing"]:
        if r["kind"] == "volume":
            label = f"prop volume {r['key']} ({'x'.join(map(str, report['cells'][r['key']]))})"
            mem, bake = f"{report['bytes'][r['key']] / 1024:.1f} KiB", f"{report['bake_seconds'][r['key']]:.2f}"
        elif r["kind"] == "spheres":
            label, mem, bake = f"{r['key']} fitted spheres", f"{48 * r['key']} B", ""
        else:
            label, mem, bake = "1 sphere, the prop grid's coverage", "48 B", ""
        lines.append(f"| {label} | {r['props_ms']:.1f} | {r['occluders_ms']:.1f} | {r['gbuffer_ms']:.1f} | {mem} | {bake} |")
    return (f"{report['scene']} / {report['camera']} at t = {report['time']:.2f} s, {TIME_SIZE[0]}x{TIME_SIZE[1]}, "
            f"full-resolution occluder passes, medians of {TIME_FRAMES} frames\n\n" + head + "\n".join(lines))


def _write(outdir, stem: str, ours, ref, region, exposure: float) -> None:
    from lab.shadowstudy import _write_pose

    _write_pose(outdir, stem, ours, ref, region, exposure)


def summary(result: dict) -> list[dict]:
    """Per configuration: mean rel. MAE and FLIP over the placements, bytes, and its pass ms."""
    out = []
    ms = {(r["kind"], r["key"]): r for r in result.get("timing", [])}
    for kind, key in dict.fromkeys((r["kind"], r["key"]) for r in result["rows"]):
        sel = [r for r in result["rows"] if r["kind"] == kind and r["key"] == key]
        t = ms.get((kind, key))
        out.append({"kind": kind, "key": key, "rel_mae": float(np.mean([r["rel_mae"] for r in sel])),
                    "flip": float(np.mean([r["flip"] for r in sel])), "bytes": sel[0]["bytes"],
                    "per_placement": [r["rel_mae"] for r in sel], "per_placement_flip": [r["flip"] for r in sel],
                    "pass_ms": None if t is None else t["props_ms"] + t["occluders_ms"]})
    return out


PICK_TOLERANCE = 0.02  # relative: a resolution "meets" the finest one's error within this


def pick_resolution(result: dict, kind: str = "volume", tol: float = PICK_TOLERANCE) -> int | None:
    """The smallest grid resolution whose mean rel. MAE is within `tol` (relative) of the finest
    resolution's: the setting a scene needs (docs/design.md §4.5; the mission's "model no more than a scene needs")."""
    vols = sorted((s["key"], s["rel_mae"]) for s in summary(result) if s["kind"] == kind)
    if not vols:
        return None
    finest = vols[-1][1]
    return next(k for k, e in vols if e <= finest * (1 + tol))


def markdown(result: dict) -> str:
    """One row per configuration; a volume's row also holds its run with light = "sun"."""
    cells = result["cells"]
    head = ("| occlusion | texture memory | bake s | rel. MAE (mean) | FLIP (mean) | per placement rel. MAE "
            "| pass ms | rel. MAE / FLIP with light = sun |\n|---|---|---|---|---|---|---|---|\n")
    lines = []
    rows = summary(result)
    sun = {s["key"]: s for s in rows if s["kind"] == "sun"}
    for s in rows:
        if s["kind"] == "sun":
            continue
        diag = ""
        if s["kind"] == "none":
            label, mem, bake = "no shadow", "", ""
        elif s["kind"] == "volume":
            label = f"volume {s['key']} ({'x'.join(map(str, cells[s['key']]))})" + (
                ", the default" if s["key"] == DEFAULT_RESOLUTION else "")
            mem, bake = f"{s['bytes'] / 1024:.1f} KiB", f"{result['bake_seconds'][s['key']]:.2f}"
            if s["key"] in sun:
                diag = f"{sun[s['key']]['rel_mae']:.4f} / {sun[s['key']]['flip']:.4f}"
        else:
            label, mem, bake = f"{s['key']} fitted spheres", f"{s['bytes']} B", ""
        ms = "" if s["pass_ms"] is None else f"{s['pass_ms']:.1f}"
        lines.append(f"| {label} | {mem} | {bake} | {s['rel_mae']:.4f} | {s['flip']:.4f} | "
                     + " / ".join(f"{v:.4f}" for v in s["per_placement"]) + f" | {ms} | {diag} |")
    cov = [t for t in result.get("timing", []) if t["kind"] == "coverage sphere"]
    places = ", ".join(f"{t:.2f} s ({p} px)" for t, p in zip(result["times"], result["pixels"], strict=True))
    cone = "the scene's light cone" if result.get("cone_deg") is None else f"a {result['cone_deg']:g}° light cone"
    out = (f"{result['scene']} / {result['camera']}, placements at {places}; {cone}; Mitsuba {result['spp']} spp; "
           f"{result['rays']} rays per cell; pass ms at {TIME_SIZE[0]}x{TIME_SIZE[1]}, full resolution\n\n" + head
           + "\n".join(lines))
    picks = [(k, pick_resolution(result, k)) for k in ("volume", "sun")]
    out += f"\n\nsmallest resolution within {PICK_TOLERANCE:.0%} of the finest's error: " + ", ".join(
        f"{'light = dominant' if k == 'volume' else 'light = sun'} {r}" for k, r in picks if r)
    if cov:
        out += (f"\n\none sphere of the prop grid's coverage: sphere pass {cov[0]['occluders_ms']:.1f} ms "
                f"(G-buffer {cov[0]['gbuffer_ms']:.1f} ms)")
    return out


def json_report(result: dict) -> dict:
    """`propstudy --json`: the markdown's numbers, one "table" entry per configuration (a volume's
    with its light = "sun" run); top-level rel_mae and flip of the volume at the default grid
    resolution (baker.props.DEFAULT_RESOLUTION; None if not studied). "rows" and "timing" are the
    per-placement measurements and pass timings as study() returns them (what --chart-with reads)."""
    summ = summary(result)
    sun = {s["key"]: s for s in summ if s["kind"] == "sun"}
    table = []
    for s in summ:
        if s["kind"] == "sun":
            continue
        vol = s["kind"] == "volume"
        table.append({"kind": s["kind"], "resolution": s["key"] if vol else None,
                      "spheres": s["key"] if s["kind"] == "spheres" else None,
                      "cells": result["cells"][s["key"]] if vol else None, "bytes": s["bytes"],
                      "bake_seconds": result["bake_seconds"][s["key"]] if vol else None,
                      "rel_mae": s["rel_mae"], "flip": s["flip"], "per_placement_rel_mae": s["per_placement"],
                      "per_placement_flip": s["per_placement_flip"], "pass_ms": s["pass_ms"],
                      "sun_rel_mae": sun[s["key"]]["rel_mae"] if vol and s["key"] in sun else None,
                      "sun_flip": sun[s["key"]]["flip"] if vol and s["key"] in sun else None,
                      "default": vol and s["key"] == DEFAULT_RESOLUTION})
    default = next((t for t in table if t["default"]), None)
    cov = next((t for t in result.get("timing", []) if t["kind"] == "coverage sphere"), None)
    return {"command": "propstudy", "scene": result["scene"], "camera": result["camera"], "spp": result["spp"],
            "ssaa": result.get("ssaa"), "rays": result["rays"], "cone_deg": result.get("cone_deg"),
            "pass_size": list(TIME_SIZE), "pass_frames": TIME_FRAMES,
            "placements": [{"placement": i, "time": t, "pixels": p}
                           for i, (t, p) in enumerate(zip(result["times"], result["pixels"], strict=True))],
            "default": {"kind": "volume", "resolution": DEFAULT_RESOLUTION},
            "rel_mae": None if default is None else default["rel_mae"],
            "flip": None if default is None else default["flip"],
            "table": table,
            "pick_tolerance": PICK_TOLERANCE,
            "picks": {"dominant": pick_resolution(result, "volume"), "sun": pick_resolution(result, "sun")},
            "coverage_sphere": None if cov is None else {"occluders_ms": cov["occluders_ms"], "gbuffer_ms": cov["gbuffer_ms"]},
            "rows": result["rows"], "timing": result.get("timing", [])}


def chart(results: list[dict], path) -> None:
    """Error against texture memory (volumes) and error against pass time (volumes and sphere sets)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4.2))
    for res in results:
        s = summary(res)
        vol = [x for x in s if x["kind"] == "volume"]
        sph = [x for x in s if x["kind"] == "spheres"]
        none = [x for x in s if x["kind"] == "none"][0]
        line = a.plot([x["bytes"] / 1024 for x in vol], [x["rel_mae"] for x in vol], "o-", label=f"{res['scene']} volume")[0]
        for x in vol:
            a.annotate(str(x["key"]), (x["bytes"] / 1024, x["rel_mae"]), textcoords="offset points", xytext=(3, 3), fontsize=8)
        a.axhline(none["rel_mae"], color=line.get_color(), ls=":", lw=1, label=f"{res['scene']} no shadow")
        sun = [x for x in s if x["kind"] == "sun"]
        if sun:
            a.plot([x["bytes"] / 1024 for x in sun], [x["rel_mae"] for x in sun], "*--", ms=9, color=line.get_color(),
                   label=f"{res['scene']} volume, light = sun")
        if all(x["pass_ms"] is not None for x in vol + sph):
            b.plot([x["pass_ms"] for x in vol], [x["rel_mae"] for x in vol], "o-", color=line.get_color(),
                   label=f"{res['scene']} volume (resolution)")
            b.plot([x["pass_ms"] for x in sph], [x["rel_mae"] for x in sph], "s--", color=line.get_color(),
                   label=f"{res['scene']} fitted spheres (count)")
            for x in vol + sph:
                b.annotate(str(x["key"]), (x["pass_ms"], x["rel_mae"]), textcoords="offset points", xytext=(3, 3), fontsize=8)
    a.set_xscale("log")
    a.set_yscale("log")
    b.set_yscale("log")
    a.set_xlabel("texture memory per prop (KiB, log)")
    a.set_ylabel("rel. MAE around the shadow (mean of placements, log)")
    a.set_title("prop occlusion volume: error against memory")
    b.set_xlabel(f"occluder pass ms ({TIME_SIZE[0]}x{TIME_SIZE[1]}, llvmpipe)")
    b.set_title("volume against a fitted sphere set: error against cost")
    for ax in (a, b):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study propstudy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--view", help="px,py,pz,tx,ty,tz[,fov_deg]: a view of its own instead of a scene camera")
    p.add_argument("--times", help="placements: times on the props' paths, seconds (comma-separated; "
                                   "default: 3 from one end of the path to the other)")
    p.add_argument("--resolutions", default=",".join(map(str, (4, 8, 16, 32, 48))),
                   help="prop grid resolutions, cells along the longest axis (comma-separated)")
    p.add_argument("--spheres", default=",".join(map(str, (1, 2, 4, 8, 16))),
                   help="fitted sphere-set sizes to compare (comma-separated)")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=4)
    p.add_argument("--rays", type=int, default=256, help="rays per grid cell")
    p.add_argument("--cone", type=float, help="light-cone half-angle for every configuration, degrees (default: the scene's)")
    p.add_argument("--no-timing", action="store_true", help="skip the pass timings")
    p.add_argument("--outdir", type=Path, help="write ours | reference | region images per placement")
    p.add_argument("--chart", type=Path, help="write the error-against-memory and error-against-cost chart (PNG)")
    p.add_argument("--chart-with", type=Path, nargs="*", default=[],
                   help="other scenes' --json results to draw in the same chart")
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write every number of the table as one JSON object, with rel_mae and flip of the "
                        "default grid resolution's volume at the top (what --chart-with reads)")
    args_.add_mode_arg(p)
    args_.add_bake_args(p, out=False)
    return p


def command(args) -> int:
    import json

    from lab.shadowstudy import parse_view


    resolutions = args_.int_list(args.resolutions, "--resolutions", 2, 256)
    counts = args_.int_list(args.spheres, "--spheres", 1, 256)
    if not (16 <= args.rays <= 1 << 16):
        raise DirlightError("--rays must be in [16, 65536]")
    if args.cone is not None and not (0 <= args.cone <= 90):
        raise DirlightError(f"--cone must be a half-angle in [0, 90] degrees, got {args.cone}")
    try:
        times = None if not args.times else [float(v) for v in args.times.split(",")]
    except ValueError:
        raise DirlightError(f"--times must be comma-separated seconds, got {args.times!r}") from None
    camera = parse_view(args.view) if args.view else args.camera
    if args.json and DEFAULT_RESOLUTION not in resolutions:
        print(f"dirlight: note: --resolutions lacks the default {DEFAULT_RESOLUTION}: the JSON's rel_mae "
              "and flip will be null", file=sys.stderr)
    if args.chart:
        args.chart.parent.mkdir(parents=True, exist_ok=True)
    others = []
    for path in args.chart_with:
        try:
            others.append(json.loads(Path(path).read_text()))
        except (OSError, ValueError) as e:
            raise DirlightError(f"--chart-with {path}: cannot read a propstudy JSON ({e})") from None
    scene, bake = args_.scene_and_bake(args, None if args.view else args.camera, props=True)
    result = study(scene, bake, camera, times, resolutions, counts, args.spp, args.ssaa, args.rays,
                             timing=not args.no_timing, log=args_.log, outdir=args.outdir,
                             cone_deg=args.cone, mode=args.mode)
    print(markdown(result))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, json_report(result))
    if args.chart:
        chart([result, *others], args.chart)
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
