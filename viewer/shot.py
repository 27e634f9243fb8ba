"""Headless screenshots: linear radiance with supersampling, written as PNG + EXR.

The radiance is rendered at ssaa x the size and box-filtered down in numpy, so geometry edges
are pixel-area averages like a box-filtered path-traced reference.
"""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np

from baker import atomic
from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Camera, Scene
from viewer.camera import View
from viewer.context import headless_context
from viewer.imageio import write_exr, write_png
from viewer.options import FrameOptions
from viewer.renderer import LINEAR, Renderer
from viewer.tonemap import tonemap


def box_downsample(image: np.ndarray, factor: int) -> np.ndarray:
    """(h * f, w * f, C) -> (h, w, C) float32 mean over each f x f block."""
    hf, wf, c = image.shape
    if hf % factor or wf % factor:
        raise ValueError(f"image {wf}x{hf} is not a multiple of the factor {factor}")
    blocks = image.reshape(hf // factor, factor, wf // factor, factor, c)
    return blocks.mean(axis=(1, 3), dtype=np.float64).astype(np.float32)


def shot_options(scene: Scene, time: float | None = None, **changes) -> FrameOptions:
    """A shot's options: the scene's (FrameOptions.for_scene), the deferred path with the scene's
    occluders only when the shot places them at a `time`; `changes` on top."""
    return FrameOptions.for_scene(scene, **{"deferred": time is not None and bool(scene.occluders), **changes})


def render_linear(scene: Scene, bake: Bake, camera: Camera | View, size: tuple[int, int] | None = None,
                  ssaa: int = 3, ctx: moderngl.Context | None = None, time: float | None = None,
                  options: FrameOptions | None = None) -> np.ndarray:
    """Linear radiance of `camera`'s view -> (h, w, 3) float32, row 0 = top of the picture.

    size defaults to scene.render_size; ssaa >= 1 samples per pixel along each axis;
    ctx defaults to the shared headless EGL context; options: the frame's (default: shot_options).
    time None: the static scene (no dynamic occluders: what the plain references show); a time
    places the scene's [[occluder]] entries, shadowed and drawn, on the deferred path.
    """
    w, h = scene.render_size if size is None else size
    if ssaa < 1 or w < 1 or h < 1:
        raise DirlightError(f"bad shot size {w}x{h} or ssaa {ssaa}")
    ctx = headless_context() if ctx is None else ctx
    limit = min(ctx.info["GL_MAX_TEXTURE_SIZE"], ctx.info["GL_MAX_VIEWPORT_DIMS"][0])
    if max(w, h) * ssaa > limit:
        raise DirlightError(f"{w}x{h} at ssaa {ssaa} exceeds the GL size limit {limit}; lower --ssaa or the size")
    view = camera if isinstance(camera, View) else View.from_camera(camera)
    renderer = Renderer(ctx, scene, bake, shot_options(scene, time) if options is None else options)
    try:
        return render_view(renderer, view, (w, h), ssaa, 0.0 if time is None else time)
    finally:
        renderer.release()


def render_view(renderer: Renderer, view: View, size: tuple[int, int], ssaa: int, time: float = 0.0) -> np.ndarray:
    """One frame of `renderer` as it is set, (h, w, 3) float32 linear radiance at size (w, h):
    drawn at ssaa x the size, box-filtered down (the shared tail of every supersampled render)."""
    w, h = size
    frame = renderer.frame(view, (w * ssaa, h * ssaa), time=time)
    renderer.render(frame, outputs=LINEAR)
    radiance = renderer.read_radiance()
    return box_downsample(radiance, ssaa) if ssaa > 1 else radiance


def write_shot(linear: np.ndarray, out_png: str | Path, exposure: float) -> tuple[Path, Path]:
    """Tonemapped PNG at out_png and the linear radiance as the .exr beside it -> (png, exr)."""
    if linear.ndim != 3 or linear.shape[2] != 3:
        raise ValueError(f"linear image must be (h, w, 3), got {linear.shape}")
    png = Path(out_png)
    if png.suffix.lower() != ".png":
        raise DirlightError(f"shot output must be a .png file, got {png}")
    if not png.parent.is_dir():
        raise DirlightError(f"output folder does not exist: {png.parent}")
    exr = png.with_suffix(".exr")
    for target in (exr, png):
        if target.is_dir():
            raise DirlightError(f"cannot write {target} (a folder is in the way)")
    try:  # both staged, then both renamed: a full disk leaves the old pair
        atomic.write_files({exr: lambda tmp: write_exr(tmp, linear), png: lambda tmp: write_png(tmp, tonemap(linear, exposure))})
    except OSError as e:
        target = e.filename2 or e.filename or png
        raise DirlightError(f"cannot write {target} ({e.strerror or e})") from None
    return png, exr
