"""Studies of the directional stage on an existing bake: the direction filter's radius and the
fit's error measure (`dirlight study dirstudy SCENE`).

The SH in the bake folder is refitted in memory for each setting (no re-tracing): the texels are
re-rasterised from the bake's own atlas, so they are the bake's texels. For every setting this
reports what the filter removes (the angle the direction turns between neighbouring texels of a
chart: mean, 99th percentile), what it costs (the pair's hemisphere RMS irradiance error against
the SH), and, with a Mitsuba reference, the image error of mode `ad` per camera.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np

from baker.bake import BakeConfig, directional_maps, scene_eps
from baker.bakefolder import Bake
from baker.geometry import flatten
from baker.scene import Scene
from baker.texels import filter_labels, push_out_of_walls, rasterize
from baker.variant import Base, Variant
from dirlight import args as args_


def bake_texels(scene: Scene, bake: Bake):
    """The bake's texels and the maps its directional stage reads -> (texels, valid, labels, normal_map)."""
    from baker.bake import EDGE_INSET as inset

    size = bake.size
    tris = flatten(scene, bake.atlas)
    texels = rasterize(tris, size, inset=inset * scene_eps(scene))
    texels = push_out_of_walls(tris, texels, scene_eps(scene), int(bake.manifest.get("settings", {}).get("seed", 0)))
    w, h = size
    covered = np.zeros(h * w, bool)
    covered[texels.index] = True
    covered = covered.reshape(h, w)
    valid = bake.valid if bake.valid is not None else covered
    normal_map = np.zeros((h * w, 3), np.float32)
    normal_map[texels.index] = texels.normal
    return texels, valid & covered, filter_labels(texels, size), normal_map.reshape(h, w, 3)


def refit(scene: Scene, bake: Bake, direction_sigma: float, fit: str, prepared=None) -> tuple[Bake, dict]:
    """A copy of `bake` whose directional maps are refitted with these settings -> (bake, stats)."""
    texels, valid, labels, normal_map = prepared or bake_texels(scene, bake)
    coeffs = bake.sh.reshape(-1, 9, 3)[texels.index]
    irradiance = bake.maps["irradiance"].reshape(-1, 3)[texels.index]
    cfg = replace(BakeConfig(), direction_sigma=float(direction_sigma), fit=fit)
    maps, stats = directional_maps(coeffs, irradiance, texels, bake.size, valid, labels, normal_map, cfg)
    settings = bake.manifest.get("settings", {})
    if settings.get("stitch"):  # as the bake did: the SH and irradiance are stored stitched; stitch the fit
        from baker import seams

        system, _ = seams.prepare(flatten(scene, bake.atlas), bake.size, settings["stitch_lambda"],
                                  settings["stitch_density"])
        maps.update(seams.stitch_named(system, maps, {}))
    maps["irradiance"] = bake.maps["irradiance"]
    stats["direction_step"] = direction_steps(maps["direction"], valid, labels)
    stats["direction_step_unfiltered"] = direction_steps(maps["direction_unfiltered"], valid, labels)
    return replace(bake, maps=maps), stats


def _neighbour_angles(direction: np.ndarray, valid: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """Angle (degrees) between the directions of horizontally and vertically adjacent valid texels
    of one chart; direction (H, W, 3) unit -> (pairs,)."""
    steps = []
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        pair = valid[a] & valid[b] & (labels[a] == labels[b])
        cos = np.clip(np.sum(direction[a][pair] * direction[b][pair], -1), -1, 1)
        steps.append(np.degrees(np.arccos(cos)))
    return np.concatenate(steps)


def direction_steps(direction: np.ndarray, valid: np.ndarray, labels: np.ndarray) -> dict:
    """_neighbour_angles summarised: {"mean", "p99", "max"} in degrees."""
    s = _neighbour_angles(direction, valid, labels)
    if s.size == 0:
        return {"mean": 0.0, "p99": 0.0, "max": 0.0}
    return {"mean": round(float(s.mean()), 3), "p99": round(float(np.percentile(s, 99)), 3),
            "max": round(float(s.max()), 3)}


SIGMAS = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)  # texels: the direction filter radii the study sweeps


def direction_jumps(direction: np.ndarray, valid: np.ndarray, labels: np.ndarray, limit_deg: float = 10.0) -> float:
    """Share of adjacent valid texel pairs within a chart whose directions differ by > limit_deg."""
    s = _neighbour_angles(direction, valid, labels)
    return float(np.mean(s > limit_deg)) if s.size else 0.0


def study(scene: Scene, bake: Bake, sigmas=SIGMAS, fits=("irradiance", "irradiance-lsq", "sh"), spp: int = 1024, ssaa: int = 8,
          mode=None, log=print) -> list[dict]:
    """One row per (fit, sigma): the fit's hemisphere error, the direction field's steps and, per
    camera, the image error of `mode` against the Mitsuba reference (cached by compare)."""
    from viewer.compare import compare

    prepared = bake_texels(scene, bake)
    _, valid, labels, _ = prepared
    settings = [(fits[0], s) for s in sigmas] + [(f, bake.manifest["settings"]["direction_sigma"]) for f in fits[1:]]
    rows = []
    for fit, sigma in settings:
        refitted, stats = refit(scene, bake, sigma, fit, prepared)
        row = {"fit": fit, "direction_sigma": sigma, "hemisphere_rms": stats["hemisphere_rms"],
               "step": stats["direction_step"],
               "jumps": direction_jumps(refitted.maps["direction"], valid, labels), "cameras": {}}
        for cam in scene.cameras:
            r = compare(scene, refitted, cam.name, spp=spp, ssaa=ssaa, variant=mode or Variant(Base.AD), log=log)
            row["cameras"][cam.name] = {"flip": r["flip_mean"], "rel_mae": r["rel_mae"]}
        log(f"dirstudy: fit {fit}, sigma {sigma}: hemisphere RMS {row['hemisphere_rms']:.4f}, "
            f"jumps > 10 deg {row['jumps']:.4%}")
        rows.append(row)
    return rows


def study_markdown(rows: list[dict]) -> str:
    cams = list(rows[0]["cameras"]) if rows else []
    head = ("| fit | direction sigma (texels) | hemisphere RMS | direction step mean / p99 / max (deg) | "
            "steps > 10 deg | " + " | ".join(f"{c}: FLIP / rel. MAE" for c in cams) + " |\n"
            + "|---" * (5 + len(cams)) + "|\n")
    lines = []
    for r in rows:
        s = r["step"]
        per = " | ".join(f"{r['cameras'][c]['flip']:.4f} / {r['cameras'][c]['rel_mae']:.4f}" for c in cams)
        lines.append(f"| {r['fit']} | {r['direction_sigma']:g} | {r['hemisphere_rms']:.4f} | "
                     f"{s['mean']:.2f} / {s['p99']:.2f} / {s['max']:.1f} | {r['jumps']:.3%} | {per} |")
    return head + "\n".join(lines)


def side_by_side(scene: Scene, bake: Bake, camera: str, sigmas: tuple[float, float], crop: tuple[int, int, int, int],
                 path, size: tuple[int, int] | None = None, zoom: int = 3, mode=None) -> None:
    """A PNG of `camera`'s crop (x, y, w, h in pixels of `size`) for two filter radii and the
    Mitsuba reference, each magnified `zoom` x with nearest-neighbour pixels."""
    from viewer.imageio import write_png
    from viewer.reference import render_reference_timed
    from viewer.shot import render_linear, shot_options
    from viewer.tonemap import tonemap

    cam = scene.camera(camera)
    size = tuple(size) if size else tuple(scene.render_size)
    prepared = bake_texels(scene, bake)
    x, y, w, h = crop
    tiles = []
    for s in sigmas:
        b, _ = refit(scene, bake, s, bake.manifest["settings"]["fit"], prepared)
        options = shot_options(scene, variant=mode or Variant(Base.AD))
        tiles.append(render_linear(scene, b, cam, size=size, ssaa=4, options=options)[y:y + h, x:x + w])
    tiles.append(render_reference_timed(scene, cam, size=size, spp=1024, seed=0).image[y:y + h, x:x + w])
    gap = np.ones((h, 2, 3), np.float32) * 0.0
    row = np.concatenate(sum(([t, gap] for t in tiles), [])[:-1], 1)
    img = tonemap(row, scene.exposure)
    write_png(path, np.repeat(np.repeat(img, zoom, 0), zoom, 1))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study dirstudy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--spp", type=int, default=1024, help="reference samples per pixel")
    p.add_argument("--ssaa", type=int, default=8)
    p.add_argument("--sigmas", default="0,0.5,1,1.5,2,3", help="direction filter radii, texels (comma-separated)")
    p.add_argument("--json", action="store_true")
    args_.add_bake_args(p, out=False)

    return p


def command(args) -> int:
    import json

    # the bake's own range (baker.bake.resolve_config)
    sigmas = args_.number_list(args.sigmas, "--sigmas", 0, 16, "direction-filter radii in [0, 16] texels")
    scene, bake = args_.scene_and_bake(args)
    rows = study(scene, bake, sigmas=sigmas, spp=args.spp, ssaa=args.ssaa, log=args_.log)
    print(json.dumps(rows, indent=2) if args.json else study_markdown(rows))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
