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


def main() -> int:
    OUT.mkdir(parents=True, exist_ok=True)
    for scene, cam in SHOTS:
        subprocess.run([sys.executable, "-m", "dirlight", "shot", str(ROOT / "assets/scenes" / scene / "scene.toml"),
                        "--camera", cam, "--out", str(OUT / f"{scene}_{cam}.png")], check=True)
        (OUT / f"{scene}_{cam}.exr").unlink(missing_ok=True)  # the README shows PNGs only
    rows = []
    for scene, cam in STRIP:
        stem = ROOT / "out" / "compare" / f"{scene}_{cam}"
        ims = [Image.open(f"{stem}.{k}.png").convert("RGB") for k in ("ours", "ref", "flip")]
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
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
