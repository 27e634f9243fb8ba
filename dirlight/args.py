"""What every command shares: the argument groups (bake settings, GL, shading variant), the scene
and its current bake, the checks made before any work, and one way to report an error.

The user's commands (dirlight/cli.py) and the studies (lab/) build their parsers from these
groups, so a flag means the same thing wherever it appears.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from baker.errors import DirlightError


def size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WxH, got {text!r}") from None
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise argparse.ArgumentTypeError(f"size must be between 8 and 8192 per side, got {text!r}")
    return w, h


def add_bake_args(p: argparse.ArgumentParser, out: bool = True, where: bool = True) -> None:
    """The bake's settings (bake_config reads them); `out`: the folder flag is --out (the bake
    command) rather than --bake-dir; `where` False: no --dask nor folder flag (a study
    that runs the bake's stages itself)."""
    p.add_argument("--quality", default="default", choices=["draft", "default", "high"])
    p.add_argument("--samples", type=int, help="gather rays per texel per pass")
    p.add_argument("--bounces", type=int, help="diffuse bounces")
    p.add_argument("--texel-density", type=float, help="texels per metre")
    p.add_argument("--workers", type=int, help="processes (default: 2)")
    if where:
        p.add_argument("--dask", metavar="ADDRESS|local[:N]",
                       help="bake on a Dask cluster: a scheduler address (tcp://host:port), a scheduler file, or "
                            "local[:N] for a local cluster of N worker processes (default N: 2); the same bake bit "
                            "for bit")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--filter", type=float, dest="filter_sigma",
                   help="blur of the gathered light within charts, sigma in texels (default 1.5; 0 = off)")
    from baker.denoise import DENOISERS

    p.add_argument("--denoise", choices=DENOISERS,
                   help="the gathered light's filter: the chart filter (--filter), Intel Open Image Denoise chart by "
                        "chart (the [denoise] extra) or none (default: the scene's [bake] denoise, chart)")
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
    if where:
        p.add_argument("--bake-dir" if not out else "--out", dest="out", type=Path,
                       help="bake folder (default: NAME.bake beside the scene)")


def add_gl_args(p: argparse.ArgumentParser) -> None:
    from viewer.context import BACKENDS, ENV_BACKEND

    p.add_argument("--gl", choices=BACKENDS, default=None,
                   help=f"headless OpenGL: egl, osmesa (Mesa's libOSMesa), or auto (EGL, then OSMesa; default, "
                        f"or ${ENV_BACKEND})")
    p.add_argument("--gpu", type=int, default=None, metavar="N",
                   help="render on EGL device N (EGL_EXT_device_enumeration; default: EGL's default device)")


def variant(text: str):
    """--mode: one shading variant (baker.variant.Variant.parse: BASE[+probes][+sun])."""
    from baker.variant import Variant

    try:
        return Variant.parse(text)
    except DirlightError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def modes(text: str) -> tuple:
    """--modes: comma-separated shading variants, each once."""
    from baker.variant import parse_list

    try:
        return parse_list(text)
    except DirlightError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_mode_arg(p: argparse.ArgumentParser, seams: bool = False) -> None:
    """--mode and --sun-mask (frame_options reads them); `seams`: also --seams."""
    from baker.sunmask import ENCODINGS

    p.add_argument("--mode", type=variant, default=None, metavar="VARIANT",
                   help="the shading variant: BASE[+probes][+sun], BASE one of flat, sh, dominant, ad, "
                        "ad-unfiltered; +sun draws the sun as its own layer, +probes the reflection probes' "
                        "specular (ad only) (default: the scene's: its [render] mode, +probes where it names "
                        "[[reflection_probe]], +sun where its [sun] layer is on)")
    p.add_argument("--sun-mask", choices=ENCODINGS, default=None,
                   help="the sun layer's shadow-mask encoding (default: the scene's [sun] mask, distance)")
    if seams:
        p.add_argument("--seams", action="store_true", help="paint the lightmap's UV seams over the frame")


def frame_options(scene, args, **changes):
    """The viewer.options.FrameOptions that --mode, --sun-mask, --seams, --shadow-scale, --aa and
    --no-shadows ask for on `scene` (each absent flag: the scene's own), with `changes` on top."""
    from viewer.options import FrameOptions

    opts = FrameOptions.for_scene(scene, getattr(args, "mode", None))
    if getattr(args, "sun_mask", None):
        changes.setdefault("sun_mask", args.sun_mask)
    if getattr(args, "seams", False):
        changes.setdefault("seams", True)
    if getattr(args, "aa", None):
        changes.setdefault("aa", args.aa)
    if getattr(args, "no_shadows", False):
        changes.setdefault("deferred", False)
    opts = replace(opts, **changes)
    if getattr(args, "shadow_scale", None) is not None:
        opts = opts.with_shadows(scale=args.shadow_scale)
    return opts.check(scene)


def load(path: Path):
    from baker.scene import load_scene

    return load_scene(path)


def bake_config(scene, args):
    """The BakeConfig that add_bake_args' flags ask for, on `scene`."""
    from baker.bake import resolve_config

    return resolve_config(scene, args.quality, args.samples, args.bounces, args.texel_density,
                          args.seed, args.workers, exact_normal=not getattr(args, "no_exact_normal", False),
                          filter_sigma=args.filter_sigma, direction_sigma=args.direction_sigma, fit=args.fit,
                          stitch=not args.no_stitch, stitch_lambda=args.stitch_lambda,
                          prop_resolution=args.prop_resolution, lightmap_uv=args.lightmap_uv,
                          denoise=getattr(args, "denoise", None))


def ensure_bake(scene, args) -> Path:
    """Reuse the current bake or make it first (commands that need a bake call this)."""
    from baker.bake import bake

    return bake(scene, bake_config(scene, args), out=args.out, force=getattr(args, "force", False), log=log,
                dask=getattr(args, "dask", None))


def scene_and_bake(args, camera: str | None = None, props: bool = False, need_camera: bool = False):
    """Load the scene, check the named camera (need_camera: that it has one, where none is named),
    (props) that it has props and that it can draw the variants asked for, before baking: a typo
    must not cost a bake; return (scene, its current bake)."""
    from baker.bakefolder import read_bake
    from baker.scene import PropOccluder

    scene = load(args.scene)
    if camera is not None:
        scene.camera(camera)
    elif need_camera and not scene.cameras:
        raise DirlightError(f"{scene.path} has no [[camera]]: pass --camera NAME or add one")
    if props and not any(isinstance(o, PropOccluder) for o in scene.occluders):
        raise DirlightError(f"{scene.path}: the scene has no [[occluder]] kind = \"prop\"")
    for v in [getattr(args, "mode", None), *(getattr(args, "modes", None) or [])]:
        if v is not None:
            v.check(scene)  # a variant the scene cannot draw: one line, before any bake
    return scene, read_bake(ensure_bake(scene, args))


def int_list(text: str, flag: str, lo: int, hi: int) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise DirlightError(f"{flag} must be comma-separated integers, got {text!r}") from None
    if not values or min(values) < lo or max(values) > hi:
        raise DirlightError(f"{flag} must be integers in [{lo}, {hi}], got {text!r}")
    return values


def number_list(text: str, flag: str, lo: float, hi: float, what: str) -> tuple[float, ...]:
    """"1,2.5" -> (1.0, 2.5), each in [lo, hi]; else one error line: `flag must be what, got text`."""
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise DirlightError(f"{flag} must be comma-separated numbers, got {text!r}") from None
    if not values or not all(lo <= v <= hi for v in values):
        raise DirlightError(f"{flag} must be {what}, got {text!r}")
    return values


def check_outputs(args) -> None:
    """Every output a command was asked to write, checked before its work (a bake, a render):
    the folder of --out FILE.png / --screenshot / --chart / --json FILE, the --outdir folder, and
    the folder a --out bake folder would go in (docs/commands.md)."""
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
        command = getattr(args, "command", None)
        flag = "--out" if command in ("bake", "chart") else "--bake-dir"
        if command != "chart" and out.exists() and not out.is_dir():
            raise DirlightError(f"{flag} {out}: is a file, not a bake folder")
        if command == "chart" and out.is_dir():
            raise DirlightError(f"{flag} {out}: is a folder, not a file")
        check_writable(out.parent, flag)


def check_numbers(args) -> None:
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



def run(args: argparse.Namespace, command: Callable[[argparse.Namespace], int]) -> int:
    """Run `command(args)` after the checks every command makes before its work; a DirlightError
    (bad input) or an OSError (a write nobody could foresee, a full disk) is one line and exit 2."""
    try:
        if hasattr(args, "gl"):  # the headless GL backend, before any context exists
            from viewer.context import configure, headless_context

            configure(args.gl, args.gpu)
            if args.gl is not None or args.gpu is not None:
                headless_context()  # a backend or device asked for by name: checked before any work
        check_numbers(args)
        check_outputs(args)
        return command(args)
    except DirlightError as e:
        print(f"dirlight: error: {e}", file=sys.stderr)
        return 2
    except OSError as e:
        where = f"{e.filename}: " if getattr(e, "filename", None) else ""
        print(f"dirlight: error: {where}{e.strerror or e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dirlight: interrupted (the previous bake, if any, is intact)", file=sys.stderr)
        return 130


def log(message: str) -> None:
    """Progress for the user: on stderr, so stdout holds only a command's result."""
    print(message, file=sys.stderr)
