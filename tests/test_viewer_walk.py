"""walk() in a real glfw window under Xvfb: a few frames, the last read back from the window."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import demo_scene
from PIL import Image

from viewer.camera import View
from viewer.passes.overlay import MARGIN
from viewer.renderer import LINEAR, Renderer

REPO = Path(__file__).resolve().parent.parent
SIZE = (320, 240)
OVERLAY_ROWS = 40  # the frame-time readout's band at the top; excluded from the comparison
WALK_TIMEOUT = 120  # seconds for the walk subprocess (llvmpipe, 2 cores)


@pytest.mark.slow
def test_walk_renders_and_reads_back_the_window(xvfb_display, tmp_path, ctx):
    scene, bake = demo_scene()
    with open(tmp_path / "scene.pkl", "wb") as f:
        pickle.dump((scene, bake), f)
    shot = tmp_path / "walk.png"
    script = ("import pickle, sys; from viewer.walk import walk; "
              "s, b = pickle.load(open(sys.argv[1], 'rb')); "
              f"walk(s, b, frames=8, screenshot=sys.argv[2], size={SIZE}, panel=False)")
    env = dict(os.environ, DISPLAY=xvfb_display, PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, "-c", script, str(tmp_path / "scene.pkl"), str(shot)],
                         env=env, cwd=REPO, capture_output=True, text=True, timeout=WALK_TIMEOUT)
    assert run.returncode == 0, run.stderr[-2000:]
    got = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert got.shape == (SIZE[1], SIZE[0], 3)
    assert got.std() > 10, "the window frame is blank"

    # The same view headless: equal up to driver noise outside the overlay band (no input was
    # given, so the walk camera never left the scene's first camera).
    r = Renderer(ctx, scene, bake)
    frame = r.frame(View.from_camera(scene.cameras[0]), SIZE)
    r.render(frame)
    want = r.read_output(frame).astype(int)
    r.release()
    diff = np.abs(got - want)[OVERLAY_ROWS:]
    assert diff.mean() < 0.5 and (diff <= 2).mean() > 0.99, f"mean diff {diff.mean():.2f}"

    # The frame-time readout is drawn: overlay ink (1, 1, 0.6) in the top-left band only.
    band = got[MARGIN:OVERLAY_ROWS, :200]
    ink = (band[..., 0] > 240) & (band[..., 1] > 240) & (np.abs(band[..., 2] - 153) < 8)
    assert ink.sum() > 50


def test_mode_key_cycles_every_mode_and_the_readout_names_it():
    from baker.errors import DirlightError
    from baker.variant import Base, Variant
    from viewer import font
    from viewer.walk import next_base, overlay_text

    bases = list(Base)
    seen, v = [], Variant(bases[0])
    for _ in bases:
        seen.append(v.base)
        v = next_base(v)
    assert seen == bases and v == Variant(bases[0])
    for variant in Variant.all():  # every mode, with and without its layers
        text = overlay_text(variant, "12.34 ms  81 fps")
        assert text == f"{variant}  12.34 ms  81 fps"
        assert len(font.layout(text, 0, 0, 1)) == 6 * len(text)  # every character is drawable
    assert overlay_text(Variant(Base.SH), "") == "sh"
    with pytest.raises(DirlightError, match="unknown shading variant"):
        overlay_text(Variant.parse("phong"), "")


def test_sun_key_toggles_the_layer_where_there_is_one(ctx, tmp_path):
    """Key L (walk.toggle_sun_layer): a scene with a sun layer switches between ad+sun and ad and
    the frame changes; a bake without one (the hand-built demo bake) ignores the key."""
    import sys

    from conftest import demo_scene

    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake
    from baker.scene import load_scene
    from viewer.camera import View
    from viewer.renderer import Renderer
    from viewer.walk import overlay_text, toggle_sun_layer

    scene, fake = demo_scene()
    r = Renderer(ctx, scene, fake)
    try:
        assert not toggle_sun_layer(r) and str(r.variant) == "ad"
    finally:
        r.release()
    sys.path.insert(0, str(Path(__file__).parent))
    from scenegen import box, quad, write_scene

    path = write_scene(tmp_path / "sun", {"floor": quad([0, 0, 0], [4, 4], 1, "floor"),
                                          "block": box([0, 0.5, 0], [1, 1, 1], "block")},
                       "[sun]\ndirection = [0.6, 0.7, 0.3]\nirradiance = [2.0, 2.0, 2.0]\n"
                       "[bake]\ntexel_density = 4.0\nsamples = 16\nbounces = 0\n"
                       "[[camera]]\nname = \"a\"\nposition = [3.0, 3.0, 3.0]\ntarget = [0.0, 0.0, 0.0]\n")
    sun_scene = load_scene(path)
    b = read_bake(bake(sun_scene, resolve_config(sun_scene, workers=1), log=lambda m: None))
    r = Renderer(ctx, sun_scene, b)
    try:
        view = View.from_camera(sun_scene.cameras[0])
        images = []
        for _ in range(3):
            images.append((str(r.variant), _frame(r, view)))
            assert toggle_sun_layer(r)
        assert [v for v, _ in images] == ["ad+sun", "ad", "ad+sun"]
        assert np.array_equal(images[0][1], images[2][1])  # back to the same frame
        assert np.abs(images[0][1] - images[1][1]).max() > 0  # the two representations differ
        assert overlay_text(r.variant, "1 ms") == "ad  1 ms"
    finally:
        r.release()


def _frame(r, view) -> np.ndarray:
    frame = r.frame(view, (64, 48))
    r.render(frame, outputs=LINEAR)
    return r.read_radiance()


def test_shadow_keys_toggle_and_clamp_the_cone(ctx):
    from conftest import demo_scene

    from baker.variant import Variant
    from viewer.options import FrameOptions
    from viewer.renderer import Renderer
    from viewer.walk import CONE_RANGE_DEG, overlay_text, shadow_text, step_cone

    scene, bake = demo_scene()
    plain = Renderer(ctx, scene, bake)
    assert shadow_text(plain) == ""  # no occluders: nothing to say
    plain.release()
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, deferred=True))
    try:
        assert shadow_text(r).startswith("shadows on")
        r.configure(r.options.with_shadows(enabled=False))
        assert not (r.deferred and r.options.shadows.enabled) and shadow_text(r).startswith("shadows off")
        for _ in range(100):
            step_cone(r, +1)
        assert r.options.shadows.cone_deg == CONE_RANGE_DEG[1]
        for _ in range(100):
            step_cone(r, -1)
        assert r.options.shadows.cone_deg == CONE_RANGE_DEG[0] and "cone 0 deg" in shadow_text(r)
        from viewer.font import CHARS

        assert set(overlay_text(Variant.parse("ad"), "12.3 ms  81 fps", shadow_text(r))) <= set(CHARS)  # drawable
    finally:
        r.release()
