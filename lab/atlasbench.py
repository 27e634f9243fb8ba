"""The atlas study (docs/atlas.md): what the repacking (baker/atlaspack.py) saves and
what it costs. Run as a module:

    dirlight study atlasbench fill SCENE... [--quality draft|default|high]
        per scene xatlas's own packing, with padding 1, with its brute-force packer
        (PackOptions.bruteForce) and the repacked one, at the same texel density: the map, its
        texels (the bake's, baker/texels.py), the share of the map they fill, texels per m^2 of
        surface (both sides of double-sided meshes), whether it passes the bake's padding rule
        (baker/lightmapuv.check) and the atlas seconds;
    dirlight study atlasbench error SCENE [--cameras a,b] [--quality q] [--spp 1024] [--ssaa 8]
        the scene baked twice into temporary folders, xatlas's packing and the repacked one (the
        same settings and seed), each drawn in the scene's default mode and compared with the
        cached Mitsuba reference: FLIP, rel. MAE and 4x4 MAE per camera, and the bake seconds.

A study, not a pipeline stage: it sets baker.atlas.REPACK and PACK_OPTIONS for the xatlas rows.
"""

from __future__ import annotations

import argparse
import contextlib
import tempfile
import time
from pathlib import Path

import numpy as np

from dirlight import args as args_

# the packings compared: (baker.atlas.REPACK, extra xatlas PackOptions)
PACKINGS = {"xatlas": (False, {}), "xatlas padding 1": (False, {"padding": 1}),
            "xatlas brute force": (False, {"bruteForce": True}), "repacked": (True, {})}


@contextlib.contextmanager
def packing(repack: bool, options: dict | None = None):
    from baker import atlas

    old = atlas.REPACK, atlas.PACK_OPTIONS
    atlas.REPACK, atlas.PACK_OPTIONS = repack, dict(options or {})
    try:
        yield
    finally:
        atlas.REPACK, atlas.PACK_OPTIONS = old


def surface_area(scene) -> float:
    """m^2 of every triangle the bake gives texels (both sides of double-sided meshes)."""
    from baker.sides import split_double_sided

    total = 0.0
    for m in split_double_sided(scene).meshes:
        p = m.positions.astype(np.float64)[m.indices]  # (T, 3, 3)
        total += float(0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum())
    return total


def fill_row(scene, quality: str) -> dict:
    from baker import bake, lightmapuv

    cfg = bake.resolve_config(scene, quality=quality)
    area = surface_area(scene)
    row = {"scene": scene.name, "quality": quality, "density": cfg.texel_density, "area_m2": area}
    for name, (repack, options) in PACKINGS.items():
        with packing(repack, options):
            t = time.perf_counter()
            _, (w, h), work = bake.prepare(scene, cfg)
            secs = time.perf_counter() - t
        n = len(work.texels)
        # the bake's padding rule (baker/lightmapuv.py), on the whole atlas at its own size
        rule = lightmapuv.check(work.tris.positions, work.tris.uv1, (w, h), cfg.texel_density)
        row[name] = {"map": [w, h], "texels": n, "fill": n / (w * h), "texels_per_m2": n / area, "seconds": secs,
                     "rule_ok": bool(rule.ok), "rule": rule.reason}
        row["triangles"] = len(work.tris)
    return row


def format_fill(rows: list[dict]) -> str:
    names = list(PACKINGS)
    lines = ["| scene | quality | texels/m | triangles | surface m² | texels | texels/m² | packing | map | fill | "
             "map texels vs xatlas | padding rule | atlas s |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        base = r["xatlas"]["map"][0] * r["xatlas"]["map"][1]
        for i, name in enumerate(names):
            p = r[name]
            head = (f"| {r['scene']} | {r['quality']} | {r['density']:g} | {r['triangles']} | {r['area_m2']:.0f} | "
                    f"{r['repacked']['texels']} | {r['repacked']['texels_per_m2']:.1f} " if i == 0 else "| | | | | | | ")
            rule = "ok" if p["rule_ok"] else "FAILS: " + p["rule"]
            texels = "" if p["texels"] == r["repacked"]["texels"] else f" ({p['texels']} texels)"
            lines.append(head + f"| {name}{texels} | {p['map'][0]}x{p['map'][1]} | {p['fill']:.0%} | "
                         f"{p['map'][0] * p['map'][1] / base:.2f} | {rule} | {p['seconds']:.1f} |")
    return "\n".join(lines)


def error_rows(scene, cameras: list[str], quality: str, spp: int, ssaa: int, log) -> dict:
    from baker import bake
    from baker.bakefolder import read_bake
    from viewer.compare import BLOCK, compare

    cfg = bake.resolve_config(scene, quality=quality)
    out = {"scene": scene.name, "quality": quality, "spp": spp, "ssaa": ssaa, "rows": {}}
    with tempfile.TemporaryDirectory(prefix="atlasbench-") as tmp:
        for name, repack in (("xatlas", False), ("repacked", True)):
            folder = Path(tmp) / name
            with packing(repack):
                t = time.perf_counter()
                bake.bake(scene, cfg, out=folder, force=True, log=lambda m: None)
                secs = time.perf_counter() - t
            b = read_bake(folder)
            cams = {}
            for cam in cameras:
                r = compare(scene, b, cam, spp=spp, ssaa=ssaa, log=log)
                cams[cam] = {"flip": r["flip_mean"], "rel_mae": r["rel_mae"], "mae4": r[f"rel_mae_block{BLOCK}"]}
            out["rows"][name] = {"seconds": secs, "cameras": cams, "texels": b.manifest["stats"]["texels"],
                                 "map": [int(b.sh.shape[1]), int(b.sh.shape[0])]}
            log(f"{name}: baked in {secs:.1f} s")
    return out


def format_error(res: dict) -> str:
    cams = list(next(iter(res["rows"].values()))["cameras"])
    lines = [f"{res['scene']} ({res['quality']} bake, ours at ssaa {res['ssaa']} against Mitsuba {res['spp']} spp)", "",
             "| packing | map | texels | bake s | " + " | ".join(f"{c} FLIP / rel. MAE / 4x4 MAE" for c in cams) + " |",
             "|---|---|---|---|" + "---|" * len(cams)]
    for name, r in res["rows"].items():
        cells = " | ".join(f"{r['cameras'][c]['flip']:.4f} / {r['cameras'][c]['rel_mae']:.2%} / "
                           f"{r['cameras'][c]['mae4']:.2%}" for c in cams)
        lines.append(f"| {name} | {r['map'][0]}x{r['map'][1]} | {r['texels']} | {r['seconds']:.1f} | {cells} |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight study atlasbench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="what", required=True)
    f = sub.add_parser("fill", help="map filled by the texels: xatlas against the repacked atlas")
    f.add_argument("scenes", type=Path, nargs="+")
    e = sub.add_parser("error", help="each camera's error against Mitsuba with either atlas")
    e.add_argument("scene", type=Path)
    e.add_argument("--cameras", help="comma-separated (default: every camera)")
    e.add_argument("--spp", type=int, default=1024)
    e.add_argument("--ssaa", type=int, default=8)
    for p in (f, e):
        p.add_argument("--quality", default="default", choices=("draft", "default", "high"))
    return ap


def command(args) -> int:
    if args.what == "fill":
        print(format_fill([fill_row(args_.load(s), args.quality) for s in args.scenes]))
    else:
        scene = args_.load(args.scene)
        cams = args.cameras.split(",") if args.cameras else [c.name for c in scene.cameras]
        print(format_error(error_rows(scene, cams, args.quality, args.spp, args.ssaa, args_.log)))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
