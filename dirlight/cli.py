"""The `dirlight` console script: the user's commands, and `dirlight study NAME` for the studies
and benchmarks that live beside the product (lab/, found through the `dirlight.studies` entry
point: docs/design.md "Layout").
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from baker.errors import DirlightError
from baker.extras import require
from dirlight.args import add_bake_args, add_gl_args, add_mode_arg, ensure_bake, frame_options, load, log, modes, run, scene_and_bake, size

STUDY_GROUP = "dirlight.studies"  # entry points: each a {name: (module, one-line help, extras needed)} mapping


def _bake_parsers(sub) -> None:
    p = sub.add_parser("bake", help="bake SCENE's SH lightmap into its bake folder")
    p.add_argument("scene", type=Path)
    add_bake_args(p)
    p.add_argument("--force", action="store_true", help="rebake even if the bake is current")
    p.add_argument("--no-exact-normal", action="store_true",
                   help="store the raw SH projection (no constraint of the irradiance at the normal)")
    p = sub.add_parser("init", help="write a commented scene.toml for a bare .glb / .gltf (FILE.toml beside it)")
    p.add_argument("gltf", type=Path, help="FILE.glb or FILE.gltf")
    p.add_argument("--out", dest="toml", type=Path, help="the scene.toml to write (default: FILE.toml beside the file)")
    p.add_argument("--force", action="store_true", help="overwrite an existing one")


def _view_parsers(sub) -> None:
    p = sub.add_parser("shot", help="headless screenshot: tonemapped PNG + linear EXR")
    p.add_argument("scene", type=Path)
    add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--out", dest="image", type=Path, required=True, help="FILE.png (FILE.exr beside it)")
    p.add_argument("--size", type=size, help="WxH (default: the scene's render size)")
    p.add_argument("--ssaa", type=int, default=3, help="supersampling per axis (box filter)")
    p.add_argument("--time", type=float, default=0.0, help="animation time of dynamic occluders, s")
    add_mode_arg(p, seams=True)
    add_bake_args(p, out=False)
    p = sub.add_parser("walk", help="interactive walkthrough (glfw window)")
    p.add_argument("scene", type=Path)
    p.add_argument("--size", type=size, default=(1280, 720))
    p.add_argument("--frames", type=int, help="quit after N frames (for tests)")
    p.add_argument("--screenshot", type=Path, help="save the last frame to this PNG")
    p.add_argument("--camera", help="start at this scene camera (default: the first)")
    p.add_argument("--no-panel", action="store_true", help="start with the panel hidden (F1 shows it)")
    p.add_argument("--aa", choices=("none", "fxaa"), default="none", help="post-process antialiasing (default none)")
    add_mode_arg(p)
    add_bake_args(p, out=False)
    p = sub.add_parser("demo", help="bake SCENE, then walk it (or, with no display, shoot every camera)")
    p.add_argument("scene", type=Path, nargs="?", default=Path("assets/scenes/courtyard/scene.toml"))
    add_gl_args(p)
    p.add_argument("--outdir", type=Path, default=Path("out/demo"))
    add_bake_args(p, out=False)


def _bench_parser(sub) -> None:
    p = sub.add_parser("bench", help="frame timing per pass, medians and 95th percentiles")
    p.add_argument("scene", type=Path)
    add_gl_args(p)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--size", type=size, default=(1280, 720))
    p.add_argument("--json", action="store_true")
    p.add_argument("--chart", type=Path, help="write a PNG chart of the pass times")
    p.add_argument("--no-shadows", action="store_true",
                   help="the forward path without the scene's dynamic occluders (the shading-mode comparison)")
    p.add_argument("--shadow-scale", type=int, default=None, choices=(1, 2, 4),
                   help="the occluder passes at 1/N resolution (default: the scene's [shadows] scale)")
    add_mode_arg(p)
    p.add_argument("--modes", type=modes,
                   help="time these modes side by side in one run (comma-separated, interleaved); overrides --mode")
    p.add_argument("--panel", action="store_true",
                   help="time walk's panel: the frame with and without it, interleaved (docs/walk.md)")
    p.add_argument("--aa", choices=("none", "fxaa"), default="none",
                   help="fxaa: time the frame with and without walk's FXAA pass, interleaved")
    add_bake_args(p, out=False)


def _reference_parsers(sub) -> None:
    p = sub.add_parser("compare", help="compare a shot with the Mitsuba 3 path-traced reference")
    p.add_argument("scene", type=Path)
    add_gl_args(p)
    p.add_argument("--camera", required=True)
    p.add_argument("--spp", type=int, default=1024, help="reference samples per pixel")
    p.add_argument("--size", type=size)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--outdir", type=Path, default=Path("out/compare"))
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--noise-floor", action="store_true",
                   help="also render a second reference (another seed) and report their disagreement")
    add_mode_arg(p)
    add_bake_args(p, out=False)
    p = sub.add_parser("accuracy", help="compare every camera of SCENES with Mitsuba: a markdown table")
    p.add_argument("scenes", type=Path, nargs="+")
    add_gl_args(p)
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--noise-floor", action="store_true")
    p.add_argument("--outdir", type=Path, default=Path("out/compare"))
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write every number of the table as one JSON object, with rel_mae and flip of the "
                        "default mode at the top (the worst camera)")
    p.add_argument("--modes", type=modes,
                   help="shading modes to compare (comma-separated; MODE+sun: the sun as its own layer): a table of "
                        "mode x (bytes per texel, FLIP, rel. MAE) per camera")
    p.add_argument("--sun-mask", choices=("distance", "visibility"), default=None,
                   help="the sun layer's shadow-mask encoding (default: each scene's [sun] mask, distance)")
    p = sub.add_parser("chart", help="speed-versus-accuracy chart over bake settings")
    p.add_argument("scene", type=Path)
    add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--out", type=Path, help="PNG (default: out/chart_SCENE.png)")
    p.add_argument("--json", action="store_true")


def _tune_parser(sub) -> None:
    p = sub.add_parser("tune", help="the cheapest bake settings and shading mode whose error against Mitsuba meets "
                                    "a budget on every camera: a scene.toml patch, a report and charts")
    p.add_argument("scene", type=Path)
    add_gl_args(p)
    p.add_argument("--flip", type=float, help="budget: mean FLIP of the worst camera")
    p.add_argument("--mae", type=float, help="budget: relative MAE of the worst camera (per pixel)")
    p.add_argument("--mae4", type=float, help="budget: relative MAE on 4x4 block means of the worst camera")
    p.add_argument("--max-minutes", type=float, help="stop the search after this long and give the best found")
    p.add_argument("--max-bakes", type=int, help="stop the search after this many new bakes")
    p.add_argument("--modes", type=modes, help="representations to consider (default: flat,dominant,ad,sh and, "
                                               "with a sun, their +sun twins)")
    p.add_argument("--ref-spp", type=int, default=1024, help="samples per reference piece (default 1024)")
    p.add_argument("--max-ref-spp", type=int, default=8192, help="most samples per reference half (default 8192)")
    p.add_argument("--ssaa", type=int, default=8, help="supersampling of the chosen configuration's re-measure")
    p.add_argument("--search-ssaa", type=int, default=8, help="supersampling during the search (at most --ssaa; "
                                                              "below it, passing pairs are judged again at --ssaa)")
    p.add_argument("--bench-frames", type=int, default=12, help="frames per mode for the frame cost")
    p.add_argument("--bench-size", type=size, default=(1280, 720), help="WxH of the frame cost (default 1280x720)")
    p.add_argument("--workers", type=int, help="bake processes (default: 2)")
    p.add_argument("--weights", default="1,1,1", help="weights of bake seconds, lightmap bytes and frame ms in the "
                                                      "cost, each as a ratio to the scene as shipped (default 1,1,1)")
    p.add_argument("--outdir", type=Path, help="report and charts (default: out/tune/SCENE)")
    p.add_argument("--occluders", action="store_true", help="also tune the characters' level of detail, the occluder "
                                                             "passes' scale and the prop grid, on posed frames")
    p.add_argument("--no-sweep", action="store_true", help="skip the per-knob sweeps through the choice (the "
                                                            "report's knob charts: up to 12 more bakes)")
    p.add_argument("--write", action="store_true", help="apply the patch to scene.toml, after a backup beside it")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write the result as one JSON object")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="command", required=True)
    _bake_parsers(sub)
    _view_parsers(sub)
    _bench_parser(sub)
    _reference_parsers(sub)
    _tune_parser(sub)
    p = sub.add_parser("study", help="the studies and benchmarks beside the product: `dirlight study --list`, "
                                     "`dirlight study NAME --help`", add_help=False)
    p.add_argument("name", nargs="?", help="the study (see --list)")
    p.add_argument("--list", action="store_true", help="list the studies, one line each")
    p.add_argument("study_args", nargs=argparse.REMAINDER, help="the study's own arguments")
    return ap


def cmd_bake(args) -> int:
    ensure_bake(load(args.scene), args)
    return 0


def cmd_shot(args) -> int:
    from viewer.shot import render_linear, write_shot

    scene, bake = scene_and_bake(args, args.camera, need_camera=True)
    camera = scene.camera(args.camera or scene.cameras[0].name)
    options = frame_options(scene, args, deferred=bool(scene.occluders))  # the occluders placed at --time
    linear = render_linear(scene, bake, camera, size=args.size, ssaa=args.ssaa, time=args.time, options=options)
    args.image.parent.mkdir(parents=True, exist_ok=True)
    png, exr = write_shot(linear, args.image, scene.exposure)
    print(f"wrote {png} and {exr}")
    return 0


def cmd_init(args) -> int:
    from baker.gltfscene import write_init

    out = write_init(args.gltf, args.toml, force=args.force)
    load(out)  # what it wrote loads
    print(f"wrote {out} (edit it, then e.g. `dirlight walk {out}`)")
    return 0


def cmd_compare(args) -> int:
    import json

    from viewer.compare import compare

    scene, bake = scene_and_bake(args, args.camera)
    result = compare(scene, bake, args.camera, size=args.size, spp=args.spp, ssaa=args.ssaa,
                     outdir=args.outdir, noise_floor=args.noise_floor, log=log,
                     variant=args.mode, sun_mask=args.sun_mask)
    if args.json:
        print(json.dumps(result, sort_keys=True))
    else:
        for k in ("scene", "camera", "mode", "size", "spp", "rel_mae", "rel_mse", "flip_mean", "noise_floor_rel_mae",
                  "noise_floor_flip"):
            if k in result:
                print(f"{k:>20}: {result[k]}")
        print(f"{'images':>20}: {args.outdir}")
    return 0


def cmd_bench(args) -> int:
    import json

    from viewer.bench import bench, format_report, write_chart

    if args.panel:
        require("panel", "bench --panel")
    if args.chart:
        require("charts", "bench --chart")
    scene, bake = scene_and_bake(args)
    if args.panel or args.aa != "none":
        from viewer.bench import bench_display, format_display_report

        arms = ["panel"] * args.panel + ["fxaa"] * (args.aa == "fxaa")
        options = frame_options(scene, args, aa="none")
        report = bench_display(scene, bake, arms, frames=args.frames, size=args.size, options=options)
        print(json.dumps(report, sort_keys=True) if args.json else format_display_report(report))
        return 0
    report = bench(scene, bake, frames=args.frames, size=args.size, variants=args.modes,
                   options=frame_options(scene, args))
    print(json.dumps(report, sort_keys=True) if args.json else format_report(report))
    if args.chart:
        write_chart(report, args.chart)
    return 0


def cmd_walk(args) -> int:
    from viewer.walk import walk

    scene, bake = scene_and_bake(args, args.camera)
    walk(scene, bake, size=args.size, frames=args.frames, screenshot=args.screenshot,
         options=frame_options(scene, args), panel=not args.no_panel, camera=args.camera)
    return 0


def cmd_demo(args) -> int:
    """Bake the scene, then walk it if there is a display; otherwise shoot every camera."""
    import os

    from viewer.shot import render_linear, write_shot

    scene, bake = scene_and_bake(args)
    if os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        from viewer.walk import walk

        walk(scene, bake)
        return 0
    args.outdir.mkdir(parents=True, exist_ok=True)
    for cam in scene.cameras:
        png, _ = write_shot(render_linear(scene, bake, cam), args.outdir / f"{scene.name}_{cam.name}.png",
                            scene.exposure)
        print(f"no display: wrote {png}")
    return 0


def cmd_accuracy(args) -> int:
    from baker.variant import default_variant
    from dirlight.accuracy import accuracy_json, accuracy_markdown, accuracy_rows, modes_markdown

    scenes = [load(p) for p in args.scenes]
    for scene in scenes:  # every variant asked for, drawable on every scene, before any bake
        for v in args.modes or ():
            v.check(scene)
    if args.json and args.modes and not any(default_variant(s) in args.modes for s in scenes):
        print("dirlight: note: --modes lacks the scenes' default variant: the JSON's rel_mae and flip will be null",
              file=sys.stderr)
    rows = accuracy_rows(scenes, args.spp, args.ssaa, args.outdir, args.noise_floor,
                         log=log, modes=args.modes, sun_encoding=args.sun_mask)
    print(modes_markdown(rows) if args.modes else accuracy_markdown(rows))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, accuracy_json(rows, [s.name for s in scenes], args.spp, args.ssaa))
    return 0


def cmd_chart(args) -> int:
    import json

    from dirlight.accuracy import sweep, write_chart

    scene = load(args.scene)
    camera = scene.camera(args.camera).name if args.camera else scene.cameras[0].name if scene.cameras else None
    if camera is None:
        raise DirlightError(f"{scene.path} has no [[camera]] to compare")
    rows = sweep(scene, camera, args.spp, args.ssaa, log=log)
    out = args.out or Path("out") / f"chart_{scene.name}.png"
    write_chart(rows, out, f"{scene.name} / {camera}: bake time against error (Mitsuba {args.spp} spp)")
    if args.json:
        print(json.dumps(rows, sort_keys=True))
    else:
        print("| setting | texels | bake s | rel. MAE | FLIP |\n|---|---|---|---|---|")
        for r in rows:
            print(f"| {r['label']} | {r['texels']} | {r['bake_seconds']:.1f} | {r['rel_mae']:.4f} | {r['flip_mean']:.4f} |")
        print(f"chart: {out}")
    return 0


def cmd_tune(args) -> int:
    from dirlight import tune, tunereport

    budgets = [tune.Budget(k, v) for k, v in (("flip", args.flip), ("rel_mae", args.mae), ("rel_mae_block4", args.mae4))
               if v is not None]
    if args.flip is None and args.mae is None:
        raise DirlightError("tune needs a budget: --flip F or --mae M (with --mae4 M optionally)")
    for b in budgets:
        if not (0 < b.value < 10) or not math.isfinite(b.value):
            raise DirlightError(f"the {tune.METRICS[b.metric]} budget must be in (0, 10), got {b.value}")
    if args.max_minutes is not None and not args.max_minutes > 0:
        raise DirlightError(f"--max-minutes must be > 0, got {args.max_minutes}")
    if args.max_bakes is not None and args.max_bakes < 1:
        raise DirlightError(f"--max-bakes must be >= 1, got {args.max_bakes}")
    if not (1 <= args.ref_spp <= 1 << 16) or args.max_ref_spp < args.ref_spp:
        raise DirlightError(f"--ref-spp must be in [1, 65536] and --max-ref-spp at least it, got {args.ref_spp}, "
                            f"{args.max_ref_spp}")
    if args.bench_frames < 1:
        raise DirlightError(f"--bench-frames must be >= 1, got {args.bench_frames}")
    try:
        weights = tuple(float(w) for w in args.weights.split(","))
    except ValueError:
        raise DirlightError(f"--weights must be three comma-separated numbers, got {args.weights!r}") from None
    if len(weights) != 3 or not all(math.isfinite(w) and w >= 0 for w in weights) or sum(weights) <= 0:
        raise DirlightError(f"--weights must be three numbers >= 0, not all 0, got {args.weights!r}")
    scene = load(args.scene)
    from baker.variant import STUDY_BASES

    for v in args.modes or ():
        v.check(scene)
        if v.base in STUDY_BASES:
            raise DirlightError(f"--modes: {v.base} is a study's base, not a representation to ship")
    outdir = args.outdir or Path("out") / "tune" / scene.name
    tuner = tune.Tuner(scene, budgets, modes=args.modes, max_minutes=args.max_minutes, max_bakes=args.max_bakes,
                       piece_spp=args.ref_spp, max_pieces=max(1, args.max_ref_spp // args.ref_spp), ssaa=args.ssaa,
                       search_ssaa=args.search_ssaa,
                       bench_frames=args.bench_frames, bench_size=args.bench_size, workers=args.workers,
                       weights=weights, occluders=args.occluders, sweep=not args.no_sweep, log=log)
    result = tuner.run()
    charts = tunereport.write_charts(result, outdir, "tune")
    report = outdir / "tune.md"
    report.write_text(tunereport.markdown(result, charts), encoding="utf-8")
    (outdir / "patch.toml").write_text(result["patch"], encoding="utf-8")
    print(tunereport.markdown(result))
    print(f"report: {report}; charts: {', '.join(charts.values())}; patch: {outdir / 'patch.toml'}")
    if args.write:
        backup = tune.write_patch(scene, result["chosen"])
        print(f"wrote the patch to {scene.path} (backup: {backup})")
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, result)
    if not result["met"]:
        print("dirlight: the budget is not met by any configuration tried; the best found is given", file=sys.stderr)
        return 1
    return 0




def studies() -> dict[str, tuple]:
    """name -> (module, one-line help, extras it needs) of every study an installed package registers."""
    from importlib.metadata import entry_points

    found: dict[str, tuple[str, str]] = {}
    for ep in entry_points(group=STUDY_GROUP):
        found.update(ep.load())
    return dict(sorted(found.items()))


def cmd_study(args) -> int:
    import importlib

    known = studies()
    if args.list or not args.name or args.name in ("-h", "--help"):
        width = max((len(n) for n in known), default=0)
        print("dirlight study NAME [--help]: the studies and benchmarks (lab/)")
        for name, (_, text, *_) in known.items():
            print(f"  {name:<{width}}  {text}")
        if not known:
            print("  (none installed: `pip install -e .` from a checkout registers them)")
        return 0
    if args.name not in known:
        raise DirlightError(f"unknown study {args.name!r}: `dirlight study --list` names them")
    module, _, *needs = known[args.name]
    if not {"-h", "--help"} & set(args.study_args):  # a study's help needs none of its extras
        for extra in (needs[0] if needs else ()):
            require(extra, f"dirlight study {args.name}")
    return importlib.import_module(module).main(args.study_args)


COMMANDS = {"init": cmd_init, "bake": cmd_bake, "shot": cmd_shot, "compare": cmd_compare, "accuracy": cmd_accuracy,
            "chart": cmd_chart, "bench": cmd_bench, "walk": cmd_walk, "demo": cmd_demo, "tune": cmd_tune,
            "study": cmd_study}


NEEDS = {"compare": "reference", "accuracy": "reference", "chart": "reference", "tune": "reference"}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.command in NEEDS:
        try:
            require(NEEDS[args.command], f"dirlight {args.command}")
        except DirlightError as e:
            print(f"dirlight: error: {e}", file=sys.stderr)
            return 2
    if args.command == "study":  # the study parses and checks its own arguments
        try:
            return cmd_study(args)
        except DirlightError as e:
            print(f"dirlight: error: {e}", file=sys.stderr)
            return 2
    return run(args, COMMANDS[args.command])


def entry() -> None:
    """The `dirlight` command (and `python -m dirlight`)."""
    raise SystemExit(main())
