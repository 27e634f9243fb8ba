"""Shots on disk: PNG = tonemap(linear), EXR = linear float32, both with row 0 at the top."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import demo_scene
from PIL import Image

from baker.errors import DirlightError
from viewer.imageio import read_exr
from viewer.shot import box_downsample, render_linear, write_shot
from viewer.tonemap import tonemap


def read_exr_rgb(path) -> np.ndarray:
    """A shot's EXR -> (h, w, 3) float32, row 0 at the top."""
    return read_exr(path)[0]


def test_write_shot_round_trip(tmp_path):
    lin = np.random.default_rng(1).uniform(0, 4, (5, 7, 3)).astype(np.float32)
    lin[0, 0] = (100.0, 0.0, 0.0)  # a marker in the top-left corner
    png, exr = write_shot(lin, tmp_path / "a.png", exposure=0.5)
    assert exr == tmp_path / "a.exr"
    back = read_exr_rgb(exr)
    assert back.dtype == np.float32 and np.array_equal(back, lin)
    img = np.asarray(Image.open(png))
    assert np.array_equal(img, tonemap(lin, 0.5)) and img[0, 0].tolist() == [255, 0, 0]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.exr", "a.png"]  # no temporaries left


def test_write_shot_bad_outputs(tmp_path):
    lin = np.zeros((2, 2, 3), np.float32)
    with pytest.raises(DirlightError, match="must be a .png"):
        write_shot(lin, tmp_path / "a.jpg", 1.0)
    with pytest.raises(DirlightError, match="folder does not exist"):
        write_shot(lin, tmp_path / "nowhere" / "a.png", 1.0)
    assert list(tmp_path.iterdir()) == []


def test_shot_of_demo_scene_is_upright(ctx, tmp_path):
    # Red box left of the image centre, blue right, green block in the upper half, floor at the bottom.
    scene, bake = demo_scene()
    lin = render_linear(scene, bake, scene.camera("front"), size=(96, 72), ssaa=2, ctx=ctx)
    png, _ = write_shot(lin, tmp_path / "front.png", scene.exposure)
    img = np.asarray(Image.open(png)).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    red = np.nonzero((r > g + 60) & (r > b + 60))
    blue = np.nonzero((b > r + 60) & (b > g + 30))
    green = np.nonzero((g > r + 60) & (g > b + 60))
    assert red[1].max() < 48 < blue[1].min()
    assert green[0].max() < min(36, red[0].min(), blue[0].min())
    assert np.isfinite(lin).all() and lin.min() >= 0


def test_box_downsample_and_bad_sizes(ctx):
    a = np.arange(4 * 6 * 1, dtype=np.float32).reshape(4, 6, 1)
    np.testing.assert_allclose(box_downsample(a, 2)[..., 0], [[3.5, 5.5, 7.5], [15.5, 17.5, 19.5]])
    with pytest.raises(ValueError):
        box_downsample(a, 4)
    scene, bake = demo_scene()
    with pytest.raises(DirlightError, match="GL size limit"):
        render_linear(scene, bake, scene.cameras[0], size=(9000, 10), ssaa=3, ctx=ctx)
    with pytest.raises(DirlightError, match="bad shot size"):
        render_linear(scene, bake, scene.cameras[0], size=(10, 10), ssaa=0, ctx=ctx)
