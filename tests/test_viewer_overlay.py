"""The on-screen readout: bitmap font (mode names and frame time), layout, and the pass drawing
glyphs where they belong."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import demo_scene

from baker.variant import Variant
from viewer import font
from viewer.camera import View
from viewer.options import FrameOptions
from viewer.passes.overlay import MARGIN
from viewer.renderer import Renderer
from viewer.walk import FrameClock

MODES = tuple(str(v) for v in Variant.all())  # every name the readout shows


def test_font_atlas_and_layout():
    atlas = font.atlas()
    assert atlas.shape == (font.CELL_H, font.CELL_W * len(font.CHARS)) and atlas.dtype == np.uint8
    one = atlas[:, font.CHARS.index("1") * font.CELL_W:][:, : font.CELL_W]
    assert one[1, 2] == 255 and one[0].max() == 0 and one[:, 5].max() == 0  # spacing row and column
    quads = font.layout("12", 10, 20, scale=3)
    assert quads.shape == (12, 4)
    assert quads[:, 0].min() == 10 and quads[:, 0].max() == 10 + 2 * font.CELL_W * 3
    assert quads[:, 1].min() == 20 and quads[:, 1].max() == 20 + font.CELL_H * 3
    with pytest.raises(ValueError, match="not in the overlay font"):
        font.layout("12 ms!", 0, 0, 1)


def test_frame_clock_text_uses_font_characters():
    clock = FrameClock()
    assert clock.text() == ""
    clock.tick()
    text = clock.text()
    assert text.endswith("fps") and " ms " in text
    font.layout(text, 0, 0, 1)


def test_overlay_draws_text_in_the_top_left(ctx):
    scene, bake = demo_scene()
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, overlay=True))
    assert r.part("overlay").scale == 2
    frame = r.frame(View.from_camera(scene.cameras[0]), (160, 120))
    r.render(frame)
    plain = r.read_output(frame).astype(int)
    r.set_overlay("88.88 ms")
    r.render(frame)
    shown = r.read_output(frame).astype(int)
    r.release()
    changed = np.nonzero(np.abs(shown - plain).sum(-1) > 0)
    rows, cols = changed
    assert rows.min() == MARGIN and rows.max() == MARGIN + font.CELL_H * 2 - 1  # row 0 = top
    assert cols.min() == MARGIN and cols.max() == MARGIN + 8 * font.CELL_W * 2 - 1
    ink = (shown[..., 0] > 240) & (shown[..., 2] < 170) & (shown[..., 2] > 140)
    assert ink.sum() > 100


def test_font_has_distinct_glyphs_for_lowercase_and_dash():
    atlas = font.atlas()
    cells = {ch: atlas[:, i * font.CELL_W : (i + 1) * font.CELL_W] for i, ch in enumerate(font.CHARS)}
    needed = "abcdefghijklmnopqrstuvwxyz-"
    assert set(needed) <= set(font.CHARS)
    for ch in needed:
        assert cells[ch].max() == 255, f"glyph {ch!r} is empty"
        assert cells[ch][0].max() == 0 and cells[ch][-1].max() == 0 and cells[ch][:, -1].max() == 0  # spacing
    inked = [ch for ch in font.CHARS if ch != " "]
    bitmaps = {cells[ch].tobytes() for ch in inked}
    assert len(bitmaps) == len(inked), "two characters share a glyph"


@pytest.mark.parametrize("mode", MODES)
def test_overlay_draws_every_mode_name(ctx, mode):
    scene, bake = demo_scene()
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, overlay=True))
    r.part("overlay").scale = 1
    frame = r.frame(View.from_camera(scene.cameras[0]), (160, 40))
    try:
        r.set_overlay(" " * len(mode))  # the background box alone
        r.render(frame)
        box = r.read_output(frame).astype(int)
        r.set_overlay(mode)
        r.render(frame)
        shown = r.read_output(frame).astype(int)
    finally:
        r.release()
    ink = np.abs(shown - box).sum(-1) > 0  # glyph texels differ from the bare box
    for i, ch in enumerate(mode):
        cell = ink[MARGIN : MARGIN + font.CELL_H, MARGIN + i * font.CELL_W : MARGIN + (i + 1) * font.CELL_W]
        want = font.atlas()[:, font.CHARS.index(ch) * font.CELL_W :][:, : font.CELL_W] > 0
        np.testing.assert_array_equal(cell, want, err_msg=f"{mode!r}: character {i} ({ch!r})")
    assert not ink[:, MARGIN + len(mode) * font.CELL_W :].any()
