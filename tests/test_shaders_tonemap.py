"""The tonemap pass (shaders/include/tonemap.glsl) against its numpy twin viewer.tonemap."""

from __future__ import annotations

import numpy as np
import pytest

from viewer.camera import View
from viewer.context import release_framebuffer
from viewer.frame import Frame, Targets
from viewer.passes import TonemapPass
from viewer.tonemap import tonemap

W, H = 64, 64


def inputs() -> np.ndarray:
    """(H, W, 3) linear values: log-spaced 1e-5..1e3 per channel (shifted per channel), plus
    exact zeros, negatives, values around the sRGB cutoff and huge ones."""
    rng = np.random.default_rng(3)
    ramp = np.logspace(-5, 3, W * H, dtype=np.float64)
    img = np.stack([ramp, np.roll(ramp, 1000), rng.permutation(ramp)], -1).reshape(H, W, 3)
    img[0, :8] = [[0, 0, 0], [-1, -0.5, 0], [0.0031308, 0.003, 0.0032], [1e30, 1e6, 7.3],
                  [1, 1, 1], [0.18, 0.18, 0.18], [1e-8, 5e-4, 2e-3], [64, 65, 1e4]]
    return img.astype(np.float32)


def gl_tonemap(ctx, linear: np.ndarray, exposure: float) -> np.ndarray:
    """Upload (H, W, 3) to the radiance target, run TonemapPass, read -> (H, W, 3) uint8."""
    h, w, _ = linear.shape
    targets = Targets(ctx)
    targets.ensure((w, h))
    rgba = np.concatenate([linear, np.ones((h, w, 1), np.float32)], -1)
    targets.radiance.write(np.ascontiguousarray(rgba[::-1]).tobytes())  # row 0 = top -> GL bottom row
    out_rb = ctx.renderbuffer((w, h), 4)
    out = ctx.framebuffer([out_rb])
    view = View(np.zeros(3), np.array([0.0, 0.0, -1.0]))
    frame = Frame(view=view, size=(w, h), near=0.1, far=10.0, exposure=exposure, targets=targets, output=out)
    tm = TonemapPass(ctx)
    tm.render(frame)
    got = np.frombuffer(out.read(components=3), np.uint8).reshape(h, w, 3)[::-1]
    tm.release()
    release_framebuffer(out)
    out_rb.release()
    targets.release()
    return got


@pytest.mark.parametrize("exposure", [1.0, 0.25, 8.0])
def test_glsl_tonemap_matches_numpy(ctx, exposure):
    lin = inputs()
    want = tonemap(lin, exposure)
    got = gl_tonemap(ctx, lin, exposure)
    diff = np.abs(got.astype(int) - want.astype(int))
    # Both quantise explicitly; only values within float32 rounding of a code boundary may differ.
    assert diff.max() <= 1
    assert (diff == 0).mean() > 0.995, f"{(diff != 0).sum()} of {diff.size} values differ by 1"


def test_tonemap_fixed_points():
    lin = np.array([[[0.0, -3.0, 1e30], [np.nan, np.inf, 0.18]]], np.float32)
    out = tonemap(lin, 1.0)
    assert out.dtype == np.uint8 and out.shape == (1, 2, 3)
    assert out[0, 0].tolist() == [0, 0, 255]
    assert out[0, 1, :2].tolist() == [0, 255]
    # Middle grey: ACES(0.18) = 0.2669 -> sRGB 0.5535 -> 141.1 -> 141.
    assert out[0, 1, 2] == 141
