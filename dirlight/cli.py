"""The `dirlight` console script: the one place that knows both the baker and the viewer."""

from __future__ import annotations

import argparse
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


def _add_bake_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quality", default="default", choices=["draft", "default", "high"])
    p.add_argument("--samples", type=int, help="gather rays per texel per pass")
    p.add_argument("--bounces", type=int, help="diffuse bounces")
    p.add_argument("--texel-density", type=float, help="texels per metre")
    p.add_argument("--workers", type=int, help="processes (default: 2)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", type=Path, help="bake folder (default: NAME.bake beside the scene)")


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight", description=__doc__)
    sub = ap.add_subparsers(dest="command", required=True)
    p = sub.add_parser("bake", help="bake SCENE's SH lightmap into its bake folder")
    p.add_argument("scene", type=Path)
    _add_bake_args(p)
    p.add_argument("--force", action="store_true", help="rebake even if the bake is current")
    return ap


def _scene(path: Path):
    from baker.scene import load_scene

    return load_scene(path)


def ensure_bake(scene, args) -> Path:
    """Reuse the current bake or make it first (commands that need a bake call this)."""
    from baker.bake import bake, resolve_config

    cfg = resolve_config(scene, args.quality, args.samples, args.bounces, args.texel_density,
                         args.seed, args.workers)
    return bake(scene, cfg, out=args.out, force=getattr(args, "force", False),
                log=lambda m: print(m, file=sys.stderr))


def cmd_bake(args) -> int:
    ensure_bake(_scene(args.scene), args)
    return 0


COMMANDS = {"bake": cmd_bake}


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return COMMANDS[args.command](args)
    except DirlightError as e:
        print(f"dirlight: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("dirlight: interrupted (the previous bake, if any, is intact)", file=sys.stderr)
        return 130
