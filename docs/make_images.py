"""Rebuild the README's pictures from the commands' outputs (run after `dirlight accuracy`).

    python docs/make_images.py
Shots come from `dirlight shot`; the comparison strip from out/compare (written by compare).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "images"
SHOTS = [("courtyard", "entrance"), ("courtyard", "arch"), ("room", "inside"), ("cornell", "front")]
STRIP = [("cornell", "front"), ("courtyard", "arch"), ("room", "inside")]
MODES = ("flat", "dominant", "ad", "sh")  # the modes strip: each mode beside the reference
MODE_CROPS = [("courtyard", "entrance", (0, 120, 200, 120)), ("room", "inside", (60, 110, 200, 120))]  # x, y, w, h
ACC_DIR = ROOT / "out" / "acc3"  # where `dirlight accuracy ... --modes ... --outdir out/acc3` wrote its images


def crop_row(paths, crop) -> Image.Image:
    """The same (x, y, w, h) crop of each image, magnified 2x, side by side with 6 px gaps."""
    x, y, w, h = crop
    ims = [Image.open(p).convert("RGB").crop((x, y, x + w, y + h)).resize((2 * w, 2 * h), Image.NEAREST) for p in paths]
    row = Image.new("RGB", (sum(im.width for im in ims) + 6 * (len(ims) - 1), 2 * h), "white")
    for i, im in enumerate(ims):
        row.paste(im, (i * (2 * w + 6), 0))
    return row


def stack_rows(rows, path) -> None:
    """Rows one above the other with 6 px gaps -> path (PNG)."""
    out = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows) + 6 * (len(rows) - 1)), "white")
    for i, r in enumerate(rows):
        out.paste(r, (0, i * (r.height + 6)))
    out.save(path, optimize=True)


def modes_strip() -> None:
    """Crops of each mode's image and the reference (from the accuracy run), magnified 2x."""
    rows = [crop_row([ACC_DIR / f"{scene}_{cam}_{m}.ours.png" for m in MODES] + [ACC_DIR / f"{scene}_{cam}_ad.ref.png"],
                     crop) for scene, cam, crop in MODE_CROPS]
    stack_rows(rows, OUT / "modes.png")


def filter_strip() -> None:
    """The room's sun-patch edge in mode ad: direction filter off, the default radius, the reference."""
    from baker.bakefolder import read_bake
    from baker.scene import load_scene
    from lab.dirstudy import side_by_side

    scene = load_scene(ROOT / "assets/scenes/room/scene.toml")
    bake = read_bake(ROOT / "assets/scenes/room/room.bake")
    side_by_side(scene, bake, "inside", (0.0, bake.manifest["settings"]["direction_sigma"]), FILTER_CROP,
                 OUT / "filter_room.png", zoom=3)


FILTER_CROP = (130, 140, 110, 50)  # room `inside`: the floor where the sun patch ends (x, y, w, h)


FIGURE1 = ("room", "0.9,2.1,1.7,-1.45,0.25,-0.75,52", 1.3)  # scene, view, time: the walker in the sun patch


def figure1() -> None:
    """The talk's Figure 1: a character's soft shadow on the lightmapped floor; shadows off | on."""
    import numpy as np

    from baker.bakefolder import read_bake
    from baker.scene import load_scene
    from lab.shadowstudy import parse_view, render_ours
    from viewer.camera import View
    from viewer.context import headless_context
    from viewer.metrics import default_tonemap, to_uint8
    from viewer.options import FrameOptions
    from viewer.renderer import Renderer

    name, view, t = FIGURE1
    scene = load_scene(ROOT / "assets/scenes" / name / "scene.toml")
    bake = read_bake(ROOT / "assets/scenes" / name / f"{name}.bake")
    v = View.from_camera(parse_view(view))
    r = Renderer(headless_context(), scene, bake, FrameOptions.for_scene(scene, deferred=True))
    r.set_props([])  # the character alone
    try:
        ims = [render_ours(r, v, (480, 360), t, 3, shadows=on) for on in (False, True)]
    finally:
        r.release()
    tm = default_tonemap(scene.exposure)
    gap = np.full((360, 8, 3), 255, np.uint8)
    Image.fromarray(np.concatenate([to_uint8(tm(ims[0])), gap, to_uint8(tm(ims[1]))], 1)).save(
        OUT / "figure1.png", optimize=True)


PROP_FIGURE = [("courtyard", "table", 1, (60, 40, 200, 130)), ("room", "corner", 1, (20, 90, 200, 130))]  # x, y, w, h
PROP_DIR = ROOT / "out" / "propstudy"  # `dirlight propstudy ... --outdir out/propstudy` (docs/props.md)


def props_figure() -> None:
    """Per scene, one placement: no shadow | volume 32 | volume 32 along the true sun | 16 fitted
    spheres | reference, cropped around the prop and magnified 2x."""
    rows = []
    for scene, cam, k, (x, y, w, h) in PROP_FIGURE:
        tiles = []
        for cfg in ("none", "volume32", "sun32", "spheres16", None):
            im = Image.open(PROP_DIR / f"{scene}_{cam}_{k}_{cfg or 'none'}.png").convert("RGB")
            third = im.width // 3
            left = third if cfg is None else 0  # the reference is the middle third of every image
            tiles.append(im.crop((left + x, y, left + x + w, y + h)).resize((2 * w, 2 * h), Image.LANCZOS))
        row = Image.new("RGB", (sum(t.width for t in tiles) + 8 * (len(tiles) - 1), tiles[0].height), "white")
        for i, t in enumerate(tiles):
            row.paste(t, (i * (t.width + 8), 0))
        rows.append(row)
    fig = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows) + 8), "white")
    fig.paste(rows[0], (0, 0))
    fig.paste(rows[1], (0, rows[0].height + 8))
    fig.save(OUT / "props.png", optimize=True)


SUN_CROPS = [("courtyard", "entrance", (60, 90, 200, 140)), ("courtyard", "table", (150, 100, 170, 140))]  # x, y, w, h
SUN_CLOSE = "-0.5,0.6,-6.8,0.5,0.0,-6.0,30"  # the shadow of the courtyard's short column, seen from 60 cm above the floor


def sun_figure() -> None:
    """The sun layer: per camera crop, the talk's pair | ad+sun | Mitsuba | FLIP of each;
    and a shadow edge seen from close up: the visibility mask | the distance mask."""
    from baker.bakefolder import read_bake
    from baker.scene import load_scene
    from baker.variant import Base, Variant
    from lab.shadowstudy import parse_view
    from viewer.camera import View
    from viewer.compare import compare
    from viewer.metrics import default_tonemap, to_uint8
    from viewer.shot import render_linear, shot_options

    scene = load_scene(ROOT / "assets/scenes/courtyard/scene.toml")
    bake = read_bake(ROOT / "assets/scenes/courtyard/courtyard.bake")
    work = ROOT / "out" / "sun"
    rows = []
    for _, cam, crop in SUN_CROPS:
        for mode in ("ad", "ad+sun"):
            compare(scene, bake, cam, outdir=work, variant=Variant.parse(mode), log=lambda m: None)
        pair, layer = work / f"courtyard_{cam}_ad", work / f"courtyard_{cam}_ad_sun-distance"
        rows.append(crop_row([f"{pair}.ours.png", f"{layer}.ours.png", f"{pair}.ref.png", f"{pair}.flip.png",
                              f"{layer}.flip.png"], crop))
    stack_rows(rows, OUT / "sun_layer.png")
    view = View.from_camera(parse_view(SUN_CLOSE))
    tm = default_tonemap(scene.exposure)
    pair, layer = Variant(Base.AD), Variant(Base.AD, sun=True)
    options = [shot_options(scene, variant=v, **({"sun_mask": enc} if enc else {}))
               for v, enc in ((pair, None), (layer, "visibility"), (layer, "distance"))]
    ims = [Image.fromarray(to_uint8(tm(render_linear(scene, bake, view, (320, 200), 4, options=o)))) for o in options]
    close = Image.new("RGB", (3 * 320 + 12, 200), "white")
    for i, im in enumerate(ims):
        close.paste(im, (i * 326, 0))
    close.save(OUT / "sun_mask_close.png", optimize=True)


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    for scene, cam in SHOTS:
        subprocess.run([sys.executable, "-m", "dirlight", "shot", str(ROOT / "assets/scenes" / scene / "scene.toml"),
                        "--camera", cam, "--out", str(OUT / f"{scene}_{cam}.png")], check=True)
        (OUT / f"{scene}_{cam}.exr").unlink(missing_ok=True)  # the README shows PNGs only
    from baker.bakefolder import read_bake
    from baker.scene import load_scene
    from viewer.compare import compare

    rows = []
    for scene, cam in STRIP:  # each scene's default mode (ad+sun where it has a sun), references cached
        sc = load_scene(ROOT / "assets/scenes" / scene / "scene.toml")
        paths = compare(sc, read_bake(ROOT / "assets/scenes" / scene / f"{scene}.bake"), cam,
                        outdir=ROOT / "out" / "compare", log=lambda m: None)["images"]
        ims = [Image.open(paths[f"{k}_png"]).convert("RGB") for k in ("ours", "ref", "flip")]
        h = 240
        ims = [im.resize((round(im.width * h / im.height), h)) for im in ims]
        row = Image.new("RGB", (sum(im.width for im in ims) + 8 * 2, h), "white")
        x = 0
        for im in ims:
            row.paste(im, (x, 0))
            x += im.width + 8
        rows.append(row)
    strip = Image.new("RGB", (max(r.width for r in rows), sum(r.height for r in rows) + 8 * (len(rows) - 1)), "white")
    y = 0
    for r in rows:
        strip.paste(r, (0, y))
        y += r.height + 8
    strip.save(OUT / "compare.png", optimize=True)
    if ACC_DIR.is_dir():
        modes_strip()
    filter_strip()
    figure1()
    sun_figure()
    if PROP_DIR.is_dir():
        props_figure()
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
