"""The `dirlight` console script: the one place that knows both the baker and the viewer."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from baker.errors import DirlightError


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, got {text!r}") from None
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size must be between 8 and 8192 per side, got {text!r}")
    return w, h


def _add_bake_args(p: argparse.ArgumentParser, out: bool = True) -> None:
    p.add_argument("--quality", default="default", choices=["draft", "default", "high"])
    p.add_argument("--samples", type=int, help="gather rays per texel per pass")
    p.add_argument("--bounces", type=int, help="diffuse bounces")
    p.add_argument("--texel-density", type=float, help="texels per metre")
    p.add_argument("--workers", type=int, help="processes (default: 2)")
    p.add_argument("--dask", metavar="ADDRESS|local[:N]",
                   help="bake on a Dask cluster: a scheduler address (tcp://host:port), a scheduler file, or "
                        "local[:N] for a local cluster of N worker processes (default N: 2); the same bake bit for bit")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--filter", type=float, dest="filter_sigma",
                   help="blur of the gathered light within charts, sigma in texels (default 1.5; 0 = off)")
    p.add_argument("--direction-filter", type=float, dest="direction_sigma",
                   help="low-pass of the dominant direction within charts, sigma in texels (default 1.5; 0 = off)")
    p.add_argument("--no-stitch", action="store_true", help="leave lightmap UV seams unstitched")
    p.add_argument("--stitch-lambda", type=float,
                   help="seam stitching weight of the baked values (default: the scene's, 0.1)")
    p.add_argument("--fit", choices=["irradiance", "irradiance-lsq", "sh"],
                   help="measure of the ambient + directional fit: hemisphere irradiance exact at the normal "
                        "(default), the same unconstrained, or SH coefficients")
    p.add_argument("--prop-resolution", type=int,
                   help="cells along the longest axis of each prop's occlusion grid (default 32)")
    p.add_argument("--lightmap-uv", choices=["auto", "generate", "TEXCOORD_1"],
                   help="lightmap UVs: the meshes' TEXCOORD_1 where valid, else xatlas (auto), xatlas for all "
                        "(generate), or TEXCOORD_1 for all (default: the scene's [bake] lightmap_uv, auto)")
    p.add_argument("--bake-dir" if not out else "--out", dest="out", type=Path,
                   help="bake folder (default: NAME.bake beside the scene)")


def _add_gl_args(p: argparse.ArgumentParser) -> None:
    from viewer.context import BACKENDS, ENV_BACKEND

    p.add_argument("--gl", choices=BACKENDS, default=None,
                   help=f"headless OpenGL: egl, osmesa (Mesa's libOSMesa), or auto (EGL, then OSMesa; default, "
                        f"or ${ENV_BACKEND})")
    p.add_argument("--gpu", type=int, default=None, metavar="N",
                   help="render on EGL device N (EGL_EXT_device_enumeration; default: EGL's default device)")


def _modes(text: str) -> list[str]:
    from viewer.shading import VARIANTS

    modes = [m.strip() for m in text.split(",") if m.strip()]
    bad = [m for m in modes if m not in VARIANTS]
    if not modes or bad:
        raise argparse.ArgumentTypeError(f"modes must be a comma-separated list of {', '.join(VARIANTS)}; got {text!r}")
    return list(dict.fromkeys(modes))


def _add_mode_arg(p: argparse.ArgumentParser, seams: bool = False) -> None:
    from baker.sunmask import ENCODINGS
    from viewer.shading import DEFAULT_MODE, VARIANTS

    extra = ", or seams: the default mode with the lightmap's UV seams painted" if seams else ""
    p.add_argument("--mode", default=None, choices=VARIANTS + (("seams",) if seams else ()), metavar="MODE",
                   help=f"lighting representation the viewer shades with: {', '.join(VARIANTS)}; a plain mode is the "
                        f"talk's pair with the sun inside, MODE+sun the sun as its own layer (default: {DEFAULT_MODE}+sun "
                        f"where the scene has a sun and its [sun] layer is on, else {DEFAULT_MODE}){extra}")
    p.add_argument("--sun-mask", choices=ENCODINGS, default=None,
                   help="the sun layer's shadow-mask encoding (default: the scene's [sun] mask, distance)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("bake", help="bake SCENE's SH lightmap into its bake folder")
    p.add_argument("scene", type=Path)
    _add_bake_args(p)
    p.add_argument("--force", action="store_true", help="rebake even if the bake is current")
    p.add_argument("--no-exact-normal", action="store_true",
                   help="store the raw SH projection (no constraint of the irradiance at the normal)")

    p = sub.add_parser("init", help="write a commented scene.toml for a bare .glb / .gltf (FILE.toml beside it)")
    p.add_argument("gltf", type=Path, help="FILE.glb or FILE.gltf")
    p.add_argument("--out", dest="toml", type=Path, help="the scene.toml to write (default: FILE.toml beside the file)")
    p.add_argument("--force", action="store_true", help="overwrite an existing one")

    p = sub.add_parser("shot", help="headless screenshot: tonemapped PNG + linear EXR")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--out", dest="image", type=Path, required=True, help="FILE.png (FILE.exr beside it)")
    p.add_argument("--size", type=_size, help="WxH (default: the scene's render size)")
    p.add_argument("--ssaa", type=int, default=3, help="supersampling per axis (box filter)")
    p.add_argument("--time", type=float, default=0.0, help="animation time of dynamic occluders, s")
    _add_mode_arg(p, seams=True)
    _add_bake_args(p, out=False)

    p = sub.add_parser("compare", help="compare a shot with the Mitsuba 3 path-traced reference")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--camera", required=True)
    p.add_argument("--spp", type=int, default=1024, help="reference samples per pixel")
    p.add_argument("--size", type=_size)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--outdir", type=Path, default=Path("out/compare"))
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--noise-floor", action="store_true",
                   help="also render a second reference (another seed) and report their disagreement")
    _add_mode_arg(p)
    _add_bake_args(p, out=False)

    p = sub.add_parser("bench", help="frame timing per pass, medians and 95th percentiles")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--frames", type=int, default=60)
    p.add_argument("--size", type=_size, default=(1280, 720))
    p.add_argument("--json", action="store_true")
    p.add_argument("--chart", type=Path, help="write a PNG chart of the pass times")
    p.add_argument("--no-shadows", action="store_true",
                   help="the forward path without the scene's dynamic occluders (the shading-mode comparison)")
    p.add_argument("--shadow-scale", type=int, default=None, choices=(1, 2, 4),
                   help="the occluder pass at 1/N resolution (default: the renderer's)")
    p.add_argument("--props", action="store_true",
                   help="time the prop occluder pass per grid resolution against fitted sphere sets and a sphere of "
                        "the same coverage (at --camera, the middle placement of the props' paths)")
    p.add_argument("--camera", help="the camera of --props (default: the scene's first)")
    p.add_argument("--occluders", action="store_true",
                   help="time the occluder passes: 1/16/64/256 spheres at equal coverage, one at growing coverage, "
                        "the scene's character and 16 spheres fitted to assets/characters/humanoid.glb")
    _add_mode_arg(p)
    p.add_argument("--modes", type=_modes,
                   help="time these modes side by side in one run (comma-separated, interleaved); overrides --mode")
    p.add_argument("--panel", action="store_true",
                   help="time walk's panel: the frame with and without it, interleaved (docs/walk.md)")
    p.add_argument("--aa", choices=("none", "fxaa"), default="none",
                   help="fxaa: time the frame with and without walk's FXAA pass, interleaved")
    _add_bake_args(p, out=False)

    p = sub.add_parser("walk", help="interactive walkthrough (glfw window)")
    p.add_argument("scene", type=Path)
    p.add_argument("--size", type=_size, default=(1280, 720))
    p.add_argument("--frames", type=int, help="quit after N frames (for tests)")
    p.add_argument("--screenshot", type=Path, help="save the last frame to this PNG")
    p.add_argument("--camera", help="start at this scene camera (default: the first)")
    p.add_argument("--no-panel", action="store_true", help="start with the panel hidden (F1 shows it)")
    p.add_argument("--aa", choices=("none", "fxaa"), default="none", help="post-process antialiasing (default none)")
    _add_mode_arg(p)
    _add_bake_args(p, out=False)

    p = sub.add_parser("demo", help="bake SCENE, then walk it (or, with no display, shoot every camera)")
    p.add_argument("scene", type=Path, nargs="?", default=Path("assets/scenes/courtyard/scene.toml"))
    _add_gl_args(p)
    p.add_argument("--outdir", type=Path, default=Path("out/demo"))
    _add_bake_args(p, out=False)

    p = sub.add_parser("accuracy", help="compare every camera of SCENES with Mitsuba: a markdown table")
    p.add_argument("scenes", type=Path, nargs="+")
    _add_gl_args(p)
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--noise-floor", action="store_true")
    p.add_argument("--outdir", type=Path, default=Path("out/compare"))
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write every number of the table as one JSON object, with rel_mae and flip of the "
                        "default mode at the top (the worst camera)")
    p.add_argument("--modes", type=_modes,
                   help="shading modes to compare (comma-separated; MODE+sun: the sun as its own layer): a table of "
                        "mode x (bytes per texel, FLIP, rel. MAE) per camera")
    p.add_argument("--sun-mask", choices=("distance", "visibility"), default=None,
                   help="the sun layer's shadow-mask encoding (default: each scene's [sun] mask, distance)")

    p = sub.add_parser("dirstudy", help="direction filter radius and fit measure, refitted from SCENE's bake")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--spp", type=int, default=1024, help="reference samples per pixel")
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--sigmas", default="0,0.5,1,1.5,2,3", help="direction filter radii, texels (comma-separated)")
    p.add_argument("--json", action="store_true")
    _add_bake_args(p, out=False)

    p = sub.add_parser("shadowstudy", help="character shadows against Mitsuba renders with the actual capsules")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--view", help="px,py,pz,tx,ty,tz[,fov_deg]: a view of its own instead of a scene camera")
    p.add_argument("--poses", type=int, default=3)
    p.add_argument("--cones", default=",".join(f"{c:g}" for c in (2, 5, 10, 15, 20, 30)),
                   help="light-cone half-angles, degrees (comma-separated)")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=4)
    p.add_argument("--outdir", type=Path, help="write ours | reference | region images per pose")
    p.add_argument("--shadow-scale", type=int, default=1, choices=(1, 2, 4),
                   help="run the occluder pass at 1/N resolution (upsampled)")
    p.add_argument("--light", choices=("dominant", "sun"),
                   help="the light cone's axis: each pixel's dominant direction or the sun's (default: the scene's)")
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write every number of the table as one JSON object, with rel_mae and flip of the "
                        "scene's [shadows] method and cone at the top")
    _add_mode_arg(p)
    _add_bake_args(p, out=False)
    p = sub.add_parser("soak", help="many frames headless with the scene's characters and props, and many reloads: "
                                    "resident memory and live GL objects at the start and the end")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--frames", type=int, default=10_000)
    p.add_argument("--size", type=_size, default=(320, 180))
    p.add_argument("--reloads", type=int, default=20, help="times the renderer is created and released after the frames")
    _add_bake_args(p, out=False)

    p = sub.add_parser("sunstudy", help="the sun layer's mask encodings against texel density: mask error and "
                                        "FLIP / rel. MAE of every camera against Mitsuba")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--densities", default="3,4.5,6,9,12", help="texels per metre (comma-separated)")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--chart", type=Path, help="write the chart (PNG)")
    p.add_argument("--json", type=Path, metavar="FILE", help="also write every number of the table as one JSON object")

    p = sub.add_parser("propstudy", help="rigid-prop shadows against Mitsuba renders with the prop mesh: grid "
                                         "resolutions against texture memory, fitted sphere sets, pass cost")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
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
    _add_mode_arg(p)
    _add_bake_args(p, out=False)
    p = sub.add_parser("tune", help="the cheapest bake settings and shading mode whose error against Mitsuba meets "
                                    "a budget on every camera: a scene.toml patch, a report and charts")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--flip", type=float, help="budget: mean FLIP of the worst camera")
    p.add_argument("--mae", type=float, help="budget: relative MAE of the worst camera (per pixel)")
    p.add_argument("--mae4", type=float, help="budget: relative MAE on 4x4 block means of the worst camera")
    p.add_argument("--max-minutes", type=float, help="stop the search after this long and give the best found")
    p.add_argument("--max-bakes", type=int, help="stop the search after this many new bakes")
    p.add_argument("--modes", type=_modes, help="representations to consider (default: flat,dominant,ad,sh and, "
                                                "with a sun, their +sun twins)")
    p.add_argument("--ref-spp", type=int, default=1024, help="samples per reference piece (default 1024)")
    p.add_argument("--max-ref-spp", type=int, default=8192, help="most samples per reference half (default 8192)")
    p.add_argument("--ssaa", type=int, default=8, help="supersampling of the chosen configuration's re-measure")
    p.add_argument("--search-ssaa", type=int, default=8, help="supersampling during the search (at most --ssaa; "
                                                              "below it, passing pairs are judged again at --ssaa)")
    p.add_argument("--bench-frames", type=int, default=12, help="frames per mode for the frame cost")
    p.add_argument("--bench-size", type=_size, default=(1280, 720), help="WxH of the frame cost (default 1280x720)")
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

    p = sub.add_parser("seambench", help="seam stitching time/memory against seam texels, and the stitch-point density")
    p.add_argument("--sizes", default="10,20,30,40,50,60,70,85,100,120", help="grid sizes n (n x n one-quad charts)")
    p.add_argument("--scene", type=Path, help="also study the stitch-point density on this scene's unstitched bake")
    p.add_argument("--chart", type=Path, help="write the timing chart (PNG)")

    p = sub.add_parser("chart", help="speed-versus-accuracy chart over bake settings")
    p.add_argument("scene", type=Path)
    _add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--out", type=Path, help="PNG (default: out/chart_SCENE.png)")
    p.add_argument("--json", action="store_true")

    p = sub.add_parser("daskbench", help="the local bake against --dask local:1 and local:2, interleaved: seconds, "
                                         "overhead, identical or not, task profile, estimate at 8-64 workers")
    p.add_argument("scenes", type=Path, nargs="+")
    p.add_argument("--quality", default="default", choices=["draft", "default", "high"])
    p.add_argument("--repeat", type=int, default=1, help="runs of each, interleaved; medians are reported")
    p.add_argument("--json", type=Path, help="also write the rows as JSON")

    p = sub.add_parser("raybench", help="bake's ray rate against raw embreex casting the same rays")
    p.add_argument("scene", type=Path)
    p.add_argument("--json", action="store_true")
    _add_bake_args(p, out=False)

    p = sub.add_parser("fitspheres", help="fit N spheres to a closed mesh: volume IoU and surface distance against N")
    p.add_argument("mesh", type=Path, help="MESH.glb (or any format trimesh reads)")
    p.add_argument("--mesh", dest="mesh_name", help="the mesh (node or geometry) to fit (default: all, merged)")
    p.add_argument("--counts", default="1,2,4,8,16,32", help="sphere counts (comma-separated)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--toml", type=int, metavar="N",
                   help="instead: print an [[occluder]] kind = \"spheres\" entry of N spheres fitted to the mesh "
                        "(feet at y = 0, centred on its vertical axis), to paste into a scene.toml")
    return ap


def _scene(path: Path):
    from baker.scene import load_scene

    return load_scene(path)


def ensure_bake(scene, args) -> Path:
    """Reuse the current bake or make it first (commands that need a bake call this)."""
    from baker.bake import bake, resolve_config

    cfg = resolve_config(scene, args.quality, args.samples, args.bounces, args.texel_density,
                         args.seed, args.workers, exact_normal=not getattr(args, "no_exact_normal", False),
                         filter_sigma=args.filter_sigma, direction_sigma=args.direction_sigma, fit=args.fit,
                         stitch=not args.no_stitch, stitch_lambda=args.stitch_lambda,
                         prop_resolution=getattr(args, "prop_resolution", None),
                         lightmap_uv=getattr(args, "lightmap_uv", None))
    return bake(scene, cfg, out=args.out, force=getattr(args, "force", False),
                log=lambda m: print(m, file=sys.stderr), dask=getattr(args, "dask", None))


def _scene_and_bake(args, camera: str | None = None, props: bool = False, need_camera: bool = False):
    """Load the scene, check the named camera (need_camera: that it has one, where none is named)
    and (props) that it has props, before baking: a typo must not cost a bake; return (scene, its
    current bake)."""
    from baker.bakefolder import read_bake
    from baker.scene import PropOccluder

    scene = _scene(args.scene)
    if camera is not None:
        scene.camera(camera)
    elif need_camera and not scene.cameras:
        raise DirlightError(f"{scene.path} has no [[camera]]: pass --camera NAME or add one")
    if props and not any(isinstance(o, PropOccluder) for o in scene.occluders):
        raise DirlightError(f"{scene.path}: the scene has no [[occluder]] kind = \"prop\"")
    from viewer.shading import SUN_VARIANT

    asked = [getattr(args, "mode", None) or "", *(getattr(args, "modes", None) or [])]
    if scene.sun is None and any(m.endswith(SUN_VARIANT) for m in asked):
        raise DirlightError(f"no sun layer: {scene.path} has no [sun] (modes with {SUN_VARIANT} need one)")
    return scene, read_bake(ensure_bake(scene, args))


def cmd_bake(args) -> int:
    ensure_bake(_scene(args.scene), args)
    return 0


def cmd_shot(args) -> int:
    from viewer.shot import render_linear, write_shot

    scene, bake = _scene_and_bake(args, args.camera, need_camera=True)
    camera = scene.camera(args.camera or scene.cameras[0].name)
    linear = render_linear(scene, bake, camera, size=args.size, ssaa=args.ssaa, time=args.time,
                           mode=args.mode, sun_encoding=args.sun_mask)
    args.image.parent.mkdir(parents=True, exist_ok=True)
    png, exr = write_shot(linear, args.image, scene.exposure)
    print(f"wrote {png} and {exr}")
    return 0


def cmd_init(args) -> int:
    from baker.gltfscene import write_init

    out = write_init(args.gltf, args.toml, force=args.force)
    _scene(out)  # what it wrote loads
    print(f"wrote {out} (edit it, then e.g. `dirlight walk {out}`)")
    return 0


def cmd_compare(args) -> int:
    import json

    from viewer.compare import compare

    scene, bake = _scene_and_bake(args, args.camera)
    result = compare(scene, bake, args.camera, size=args.size, spp=args.spp, ssaa=args.ssaa,
                     outdir=args.outdir, noise_floor=args.noise_floor, log=lambda m: print(m, file=sys.stderr),
                     mode=args.mode, sun_encoding=args.sun_mask)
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

    scene, bake = _scene_and_bake(args, args.camera, props=args.props)
    if args.occluders:
        return _bench_occluders(scene, bake, args)
    if args.props:
        from dirlight import propstudy

        report = propstudy.prop_bench(scene, bake, args.camera, log=lambda m: print(m, file=sys.stderr))
        print(json.dumps(report, sort_keys=True) if args.json else propstudy.bench_markdown(report))
        return 0
    from viewer.shading import default_variant

    if args.panel or args.aa != "none":
        from viewer.bench import bench_display, format_display_report

        arms = ["panel"] * args.panel + ["fxaa"] * (args.aa == "fxaa")
        report = bench_display(scene, bake, arms, frames=args.frames, size=args.size, mode=args.mode)
        print(json.dumps(report, sort_keys=True) if args.json else format_display_report(report))
        return 0
    report = bench(scene, bake, frames=args.frames, size=args.size,
                   modes=args.modes or [args.mode or default_variant(scene, bake)],
                   shadows=False if args.no_shadows else None, sun_encoding=args.sun_mask)
    print(json.dumps(report, sort_keys=True) if args.json else format_report(report))
    if args.chart:
        write_chart(report, args.chart)
    return 0


def _bench_occluders(scene, bake, args) -> int:
    import json

    from viewer import occluderbench as ob

    report = ob.scene_bench(scene, bake, size=args.size, frames=min(args.frames, 30),
                            scales=(1, 2, 4) if args.shadow_scale is None else (args.shadow_scale,))
    print(json.dumps(report, indent=2) if args.json else ob.markdown(report))
    return 0


def cmd_walk(args) -> int:
    from viewer.walk import walk

    scene, bake = _scene_and_bake(args, args.camera)
    walk(scene, bake, size=args.size, frames=args.frames, screenshot=args.screenshot, mode=args.mode,
         panel=not args.no_panel, aa=args.aa, camera=args.camera)
    return 0


def cmd_demo(args) -> int:
    """Bake the scene, then walk it if there is a display; otherwise shoot every camera."""
    import os

    from viewer.shot import render_linear, write_shot

    scene, bake = _scene_and_bake(args)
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


def cmd_daskbench(args) -> int:
    import json

    from dirlight import daskbench

    rows = daskbench.run(args.scenes, args.quality, max(1, args.repeat), log=lambda m: print(m, file=sys.stderr))
    print(daskbench.markdown(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, sort_keys=True))
    return 0 if all(all(r["identical"].values()) for r in rows) else 1


def cmd_raybench(args) -> int:
    import json

    from baker import raybench
    from baker.bake import resolve_config

    scene = _scene(args.scene)
    cfg = resolve_config(scene, args.quality, args.samples, args.bounces, args.texel_density, args.seed, args.workers)
    r = raybench.run(scene, cfg)
    if args.json:
        print(json.dumps(r, sort_keys=True))
    else:
        print(f"{r['scene']}: {r['rays'] / 1e6:.1f} M gather rays on {r['workers']} processes, "
              f"median of {r['repeats']} runs each")
        print(f"  raw embreex : {r['raw_rays_per_second'] / 1e6:7.2f} M rays/s")
        print(f"  bake        : {r['bake_rays_per_second'] / 1e6:7.2f} M rays/s")
        print(f"  ratio       : {r['ratio']:.2f}")
    return 0


def cmd_dirstudy(args) -> int:
    import json

    from dirlight.dirstudy import study, study_markdown

    try:
        sigmas = tuple(float(v) for v in args.sigmas.split(","))
    except ValueError:
        raise DirlightError(f"--sigmas must be comma-separated numbers, got {args.sigmas!r}") from None
    if not sigmas or not all(0 <= v <= 16 for v in sigmas):  # the bake's own range (baker.bake.resolve_config)
        raise DirlightError(f"--sigmas must be direction-filter radii in [0, 16] texels, got {args.sigmas!r}")
    scene, bake = _scene_and_bake(args)
    rows = study(scene, bake, sigmas=sigmas, spp=args.spp, ssaa=args.ssaa, log=lambda m: print(m, file=sys.stderr))
    print(json.dumps(rows, indent=2) if args.json else study_markdown(rows))
    return 0


def cmd_seambench(args) -> int:
    from baker import seambench as sb

    try:
        sizes = [int(v) for v in args.sizes.split(",")]
    except ValueError:
        raise DirlightError(f"--sizes must be comma-separated integers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 1 or max(sizes) > 200:
        raise DirlightError("--sizes must be between 1 and 200")
    sb.measure(4)  # warm up imports and the allocator
    rows = [sb.measure(n) for n in sizes]
    print(sb.markdown(rows))
    if args.chart:
        sb.write_chart(rows, args.chart)
        print(f"wrote {args.chart}", file=sys.stderr)
    if args.scene:
        away, dens, lams = sb.scene_study(_scene(args.scene), log=lambda m: print(m, file=sys.stderr))
        print(sb.scene_markdown(away, dens, lams))
    return 0


def cmd_accuracy(args) -> int:
    from dirlight.studies import accuracy_json, accuracy_markdown, accuracy_rows, modes_markdown

    if args.json and args.modes and not any(m.startswith("ad") and m.removeprefix("ad") in ("", "+sun")
                                            for m in args.modes):
        print("dirlight: note: --modes lacks the default (ad, or ad+sun with a sun layer): the JSON's rel_mae and "
              "flip will be null", file=sys.stderr)
    scenes = [_scene(p) for p in args.scenes]
    rows = accuracy_rows(scenes, args.spp, args.ssaa, args.outdir, args.noise_floor,
                         log=lambda m: print(m, file=sys.stderr), modes=args.modes, sun_encoding=args.sun_mask)
    print(modes_markdown(rows) if args.modes else accuracy_markdown(rows))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, accuracy_json(rows, [s.name for s in scenes], args.spp, args.ssaa))
    return 0


def cmd_chart(args) -> int:
    import json

    from dirlight.studies import sweep, write_chart

    scene = _scene(args.scene)
    camera = scene.camera(args.camera).name if args.camera else scene.cameras[0].name if scene.cameras else None
    if camera is None:
        raise DirlightError(f"{scene.path} has no [[camera]] to compare")
    rows = sweep(scene, camera, args.spp, args.ssaa, log=lambda m: print(m, file=sys.stderr))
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


def cmd_fitspheres(args) -> int:
    from baker.spherefit import fit_report

    try:
        counts = [int(v) for v in args.counts.split(",")]
    except ValueError:
        raise DirlightError(f"--counts must be comma-separated integers, got {args.counts!r}") from None
    if args.toml is not None:
        from baker.spherefit import fit_spheres, load_mesh, sphere_set_toml

        if args.toml < 1:
            raise DirlightError(f"--toml needs a positive sphere count, got {args.toml}")
        verts, faces, _ = load_mesh(args.mesh, args.mesh_name)
        print(sphere_set_toml(fit_spheres(verts, faces, args.toml, seed=args.seed), verts))
        return 0
    print(fit_report(args.mesh, counts, mesh_name=args.mesh_name, seed=args.seed))
    return 0


def cmd_shadowstudy(args) -> int:
    from dirlight.shadowstudy import json_report, markdown, study

    plain = _scene(args.scene)  # the scene's own checks, before any bake
    if not plain.occluders:
        raise DirlightError(f"{args.scene} has no [[occluder]] entries to study")
    if args.light == "sun" and plain.sun is None:
        raise DirlightError(f"{args.scene}: --light sun needs a scene with a [sun]")
    scene, bake = _scene_and_bake(args)
    try:
        cones = tuple(float(v) for v in args.cones.split(","))
    except ValueError:
        raise DirlightError(f"--cones must be comma-separated numbers, got {args.cones!r}") from None
    if not cones or min(cones) < 0 or max(cones) > 90:
        raise DirlightError("--cones must be half-angles in [0, 90] degrees")
    from dirlight.shadowstudy import parse_view

    camera = parse_view(args.view) if args.view else args.camera
    if isinstance(camera, str):
        scene.camera(camera)
    if args.light == "sun" and scene.sun is None:
        raise DirlightError(f"{args.scene}: --light sun needs a scene with a [sun]")
    result = study(scene, bake, camera, args.poses, cones, args.spp, args.ssaa,
                   log=lambda m: print(m, file=sys.stderr), outdir=args.outdir, shadow_scale=args.shadow_scale,
                   light=args.light, mode=args.mode)
    print(markdown(result))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, json_report(result))
    return 0


def _int_list(text: str, flag: str, lo: int, hi: int) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise DirlightError(f"{flag} must be comma-separated integers, got {text!r}") from None
    if not values or min(values) < lo or max(values) > hi:
        raise DirlightError(f"{flag} must be integers in [{lo}, {hi}], got {text!r}")
    return values


def cmd_soak(args) -> int:
    from viewer import soak

    if args.reloads < 0:
        raise DirlightError("--reloads must be >= 0")
    scene, bake = _scene_and_bake(args)
    result = soak.soak(scene, bake, args.frames, args.size, args.reloads, log=lambda m: print(m, file=sys.stderr))
    print(soak.markdown(result))
    flat = soak.is_flat(result)
    print(f"{result['frames']} frames at {args.size[0]}x{args.size[1]} and {args.reloads} reloads in {result['seconds']} s: "
          + ("flat (GL objects equal, resident memory within 8 MiB)" if flat else "NOT FLAT"))
    return 0 if flat else 1


def cmd_sunstudy(args) -> int:
    from dirlight import sunstudy

    try:
        densities = tuple(float(v) for v in args.densities.split(","))
    except ValueError:
        raise DirlightError(f"--densities must be comma-separated numbers, got {args.densities!r}") from None
    if not densities or min(densities) < 0.5 or max(densities) > 256:
        raise DirlightError("--densities must be in [0.5, 256] texels/m")
    scene = _scene(args.scene)
    if scene.sun is None:
        raise DirlightError(f"{scene.path} has no [sun]: no sun layer to study")
    if not scene.cameras:
        raise DirlightError(f"{scene.path} has no [[camera]] to compare")
    result = sunstudy.study(scene, densities, args.spp, args.ssaa, log=lambda m: print(m, file=sys.stderr))
    print(sunstudy.markdown(result))
    if args.chart:
        print(f"chart: {sunstudy.chart(result, args.chart)}")
    if args.json:
        from dirlight.jsonout import write_json

        default = [r for r in result["rows"] if r["encoding"] == "distance"
                   and r["texel_density"] == scene.bake.texel_density]
        top = {"rel_mae": default[0]["rel_mae_worst"], "flip": default[0]["flip_worst"]} if default else \
            {"rel_mae": None, "flip": None}
        write_json(args.json, {"command": "sunstudy", **top, **result})
    return 0


def cmd_propstudy(args) -> int:
    import json

    from dirlight import propstudy
    from dirlight.shadowstudy import parse_view

    resolutions = _int_list(args.resolutions, "--resolutions", 2, 256)
    counts = _int_list(args.spheres, "--spheres", 1, 256)
    if not (16 <= args.rays <= 1 << 16):
        raise DirlightError("--rays must be in [16, 65536]")
    if args.cone is not None and not (0 <= args.cone <= 90):
        raise DirlightError(f"--cone must be a half-angle in [0, 90] degrees, got {args.cone}")
    try:
        times = None if not args.times else [float(v) for v in args.times.split(",")]
    except ValueError:
        raise DirlightError(f"--times must be comma-separated seconds, got {args.times!r}") from None
    camera = parse_view(args.view) if args.view else args.camera
    if args.json and propstudy.DEFAULT_RESOLUTION not in resolutions:
        print(f"dirlight: note: --resolutions lacks the default {propstudy.DEFAULT_RESOLUTION}: the JSON's rel_mae "
              "and flip will be null", file=sys.stderr)
    if args.chart:
        args.chart.parent.mkdir(parents=True, exist_ok=True)
    others = []
    for path in args.chart_with:
        try:
            others.append(json.loads(Path(path).read_text()))
        except (OSError, ValueError) as e:
            raise DirlightError(f"--chart-with {path}: cannot read a propstudy JSON ({e})") from None
    scene, bake = _scene_and_bake(args, None if args.view else args.camera, props=True)
    result = propstudy.study(scene, bake, camera, times, resolutions, counts, args.spp, args.ssaa, args.rays,
                             timing=not args.no_timing, log=lambda m: print(m, file=sys.stderr), outdir=args.outdir,
                             cone_deg=args.cone, mode=args.mode)
    print(propstudy.markdown(result))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, propstudy.json_report(result))
    if args.chart:
        propstudy.chart([result, *others], args.chart)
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
    scene = _scene(args.scene)
    from viewer.shading import SUN_VARIANT

    if scene.sun is None and args.modes and any(m.endswith(SUN_VARIANT) for m in args.modes):
        raise DirlightError(f"no sun layer: {scene.path} has no [sun] (modes with {SUN_VARIANT} need one)")
    if args.modes and any(m.startswith("ad-unfiltered") for m in args.modes):
        raise DirlightError("--modes: ad-unfiltered is a study mode, not a representation to ship")
    outdir = args.outdir or Path("out") / "tune" / scene.name
    tuner = tune.Tuner(scene, budgets, modes=args.modes, max_minutes=args.max_minutes, max_bakes=args.max_bakes,
                       piece_spp=args.ref_spp, max_pieces=max(1, args.max_ref_spp // args.ref_spp), ssaa=args.ssaa,
                       search_ssaa=args.search_ssaa,
                       bench_frames=args.bench_frames, bench_size=args.bench_size, workers=args.workers,
                       weights=weights, occluders=args.occluders, sweep=not args.no_sweep, log=lambda m: print(m, file=sys.stderr))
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


COMMANDS = {"tune": cmd_tune, "accuracy": cmd_accuracy, "sunstudy": cmd_sunstudy, "soak": cmd_soak, "shadowstudy": cmd_shadowstudy,
            "propstudy": cmd_propstudy, "dirstudy": cmd_dirstudy,
            "seambench": cmd_seambench,
            "chart": cmd_chart, "bake": cmd_bake, "shot": cmd_shot, "compare": cmd_compare, "bench": cmd_bench,
            "walk": cmd_walk, "demo": cmd_demo, "init": cmd_init, "raybench": cmd_raybench, "fitspheres": cmd_fitspheres,
            "daskbench": cmd_daskbench}


def _check_outputs(args) -> None:
    """Every output a command was asked to write, checked before its work (a bake, a render):
    the folder of --out FILE.png / --screenshot / --chart / --json FILE, the --outdir folder, and
    the folder a --out bake folder would go in (issue #15)."""
    from dirlight.jsonout import check_writable as json_writable
    from viewer.imageio import check_writable

    if isinstance(getattr(args, "json", None), Path):  # a file (a flag where it is a bool)
        json_writable(args.json)
    for name, flag in (("image", "--out"), ("screenshot", "--screenshot"), ("chart", "--chart")):
        path = getattr(args, name, None)
        if isinstance(path, Path):
            if path.is_dir():
                raise DirlightError(f"{flag} {path}: is a folder, not a file")
            check_writable(path.parent, flag)
    if getattr(args, "outdir", None) is not None:
        if args.outdir.exists() and not args.outdir.is_dir():
            raise DirlightError(f"--outdir {args.outdir}: is a file, not a folder")
        check_writable(args.outdir, "--outdir")
    out = getattr(args, "out", None)
    if isinstance(out, Path):  # chart's PNG, or a bake folder: its parent must take it
        flag = "--out" if args.command in ("bake", "chart") else "--bake-dir"
        if args.command != "chart" and out.exists() and not out.is_dir():
            raise DirlightError(f"{flag} {out}: is a file, not a bake folder")
        if args.command == "chart" and out.is_dir():
            raise DirlightError(f"{flag} {out}: is a folder, not a file")
        check_writable(out.parent, flag)


def _check_numbers(args) -> None:
    """The flags argparse types but does not bound, checked before any work."""
    import math

    for name, flag in (("spp", "--spp"), ("ssaa", "--ssaa"), ("frames", "--frames"), ("poses", "--poses"),
                       ("search_ssaa", "--search-ssaa")):
        value = getattr(args, name, None)
        if value is not None and value < 1:
            raise DirlightError(f"{flag} must be >= 1, got {value}")
    value = getattr(args, "time", None)
    if value is not None and not math.isfinite(value):
        raise DirlightError(f"--time must be a finite number of seconds, got {value}")


def entry() -> None:
    """The `dirlight` command (and `python -m dirlight`)."""
    raise SystemExit(main())


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if hasattr(args, "gl"):  # the headless GL backend, before any context exists
            from viewer.context import configure

            configure(args.gl, args.gpu)
        _check_numbers(args)
        _check_outputs(args)
        return COMMANDS[args.command](args)
    except DirlightError as e:
        print(f"dirlight: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:  # a write the checks above could not foresee (a disk that fills up)
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"dirlight: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dirlight: interrupted (the previous bake, if any, is intact)", file=sys.stderr)
        return 130
