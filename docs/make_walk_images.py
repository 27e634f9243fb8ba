"""docs/walk.md's pictures: the panel in the walk window, and the debug views side by side.

    xvfb-run -a -s "-screen 0 1600x900x24" python docs/make_walk_images.py
The panel picture is `dirlight walk`'s own --screenshot (it needs a display: Xvfb will do); the
debug views are rendered headless at the courtyard's `entrance` camera, the characters at 2 s.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "images"
SCENE = ROOT / "assets/scenes/courtyard/scene.toml"
VIEWS = ("off", "texels", "direction", "ambient", "directional", "visibility")
TILE = (320, 180)  # pixels per debug view
TIME = 2.0  # seconds: where the characters and the table stand


def panel_picture() -> None:
    subprocess.run([sys.executable, "-m", "dirlight", "walk", str(SCENE), "--frames", "40", "--size", "1280x720",
                    "--camera", "table", "--screenshot", str(OUT / "walk_panel.png")], check=True)


def debug_views() -> None:
    """The six views, then the prop volume box over the lit frame, in 2 rows of 4 (the last tile
    is the lit frame with FXAA)."""
    from baker.bakefolder import default_folder, read_bake
    from baker.scene import load_scene
    from viewer.camera import View
    from viewer.context import headless_context
    from viewer.renderer import Renderer

    scene = load_scene(SCENE)
    r = Renderer(headless_context(), scene, read_bake(default_folder(scene.path)))
    view = View.from_camera(scene.camera("entrance"))
    tiles = []
    try:
        for name in VIEWS:
            r.update(debug_view=name)
            frame = r.frame(view, TILE, time=TIME)
            r.render(frame)
            tiles.append(r.read_output(frame))
        r.update(debug_view="off", prop_boxes=True)
        frame = r.frame(view, TILE, time=TIME)
        r.render(frame)
        tiles.append(r.read_output(frame))
        r.update(prop_boxes=False, aa="fxaa")
        frame = r.frame(view, TILE, time=TIME)
        r.render(frame)
        tiles.append(r.read_output(frame))
    finally:
        r.release()
    rows = [np.concatenate(tiles[:4], 1), np.concatenate(tiles[4:], 1)]
    Image.fromarray(np.concatenate(rows, 0)).save(OUT / "walk_debug.png", optimize=True)


def main() -> int:
    debug_views()
    panel_picture()
    print(f"wrote {OUT / 'walk_debug.png'} and {OUT / 'walk_panel.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
