"""The Mitsuba reference's cost and noise: the render time of one camera's reference and the
noise floor between two seeds (what a comparison against that reference cannot resolve below).

    dirlight study referencebench SCENE CAMERA [--spp N] [--size W H]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dirlight import args as args_


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight study referencebench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", type=Path)
    ap.add_argument("camera")
    ap.add_argument("--spp", type=int, default=1024)
    ap.add_argument("--size", type=int, nargs=2, metavar=("W", "H"))
    return ap


def command(args) -> int:
    from baker.extras import require

    require("reference", "dirlight study referencebench")
    from viewer.reference import SAMPLER, reference_noise_floor, variant

    scene = args_.load(args.scene)
    nf = reference_noise_floor(scene, args.camera, args.size, args.spp)
    w, h = args.size or scene.render_size
    rate = w * h * args.spp / max(nf["seconds"][0], 1e-9) / 1e6
    print(f"{scene.name}/{args.camera} {w}x{h} @ {args.spp} spp ({SAMPLER}, {variant()}): "
          f"{nf['seconds'][0]:.1f} s + {nf['seconds'][1]:.1f} s ({rate:.2f} Msamples/s on the first); "
          f"noise floor between seeds: rel_mae {nf['rel_mae']:.4f}, rel_mse {nf['rel_mse']:.2e}, "
          f"FLIP {nf['flip_mean']:.4f}")
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
