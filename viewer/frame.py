"""Per-frame state shared by the passes: camera matrices, the off-screen targets, the output.

Targets by name (what passes declare in `reads`/`writes`):
  "radiance"  RGBA32F linear radiance (the lighting result; no exposure, no tonemap)
  "depth"     depth attachment of the radiance framebuffer
  "ambient", "directional", "normal", "direction"
              the deferred path's G-buffer (RGBA16F each, allocated on first use; GBuffer below)
              with the sun layer (docs/sun.md) the alphas of ambient, directional and direction hold
              its masked radiance (r, g, b)
  "visibility" RGBA16F: r = ambient, g = directional, b = sun visibility, multiplied into by the occluders;
              1/shadow_scale of the frame along each axis, upsampled by the lighting pass
  "ldr"       RGBA8 tonemapped frame, linear filtering: written by tonemap when a post AA pass
              (viewer/passes/fxaa.py) follows, which reads it into "output" (allocated on first use)
  "output"    the display framebuffer (window or off-screen RGBA8), written by display passes
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from viewer.camera import View, perspective
from viewer.context import release_framebuffer

GBUFFER = ("ambient", "directional", "normal", "direction")  # colour attachments 1.. after radiance


class GBuffer:
    """The deferred path's targets at one size: the G-buffer textures (GBUFFER), the visibility
    target, and their framebuffers: `fbo` = radiance + GBUFFER + depth (the G-buffer pass),
    `visibility_fbo` = visibility alone (the occluder passes sample depth, so it is not attached)."""

    def __init__(self, ctx: moderngl.Context, size: tuple[int, int], radiance: moderngl.Texture,
                 depth: moderngl.Texture, shadow_scale: int = 1) -> None:
        """shadow_scale: the visibility target is 1/shadow_scale of the frame along each axis."""
        self.scale = int(shadow_scale)
        self.visibility_size = (-(-size[0] // self.scale), -(-size[1] // self.scale))
        self.textures = {name: _nearest(ctx.texture(size, 4, dtype="f2")) for name in GBUFFER}
        self.textures["visibility"] = _nearest(ctx.texture(self.visibility_size, 4, dtype="f2"))
        self.fbo = ctx.framebuffer([radiance, *(self.textures[n] for n in GBUFFER)], depth)
        self.visibility_fbo = ctx.framebuffer([self.textures["visibility"]])

    def __getitem__(self, name: str) -> moderngl.Texture:
        return self.textures[name]

    def release(self) -> None:
        release_framebuffer(self.fbo)
        release_framebuffer(self.visibility_fbo)
        for tex in self.textures.values():
            tex.release()


def _nearest(tex: moderngl.Texture) -> moderngl.Texture:
    tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
    tex.repeat_x = tex.repeat_y = False
    return tex


class Targets:
    """Off-screen render targets, reallocated when the frame size changes."""

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.size: tuple[int, int] | None = None
        self.radiance: moderngl.Texture | None = None
        self.depth: moderngl.Texture | None = None
        self.radiance_fbo: moderngl.Framebuffer | None = None
        self._gbuffer: GBuffer | None = None
        self._ldr: tuple[moderngl.Texture, moderngl.Framebuffer] | None = None
        self.shadow_scale = 1  # the visibility target's downscale (Renderer's shadow_scale)

    @property
    def gbuffer(self) -> GBuffer:
        """The deferred targets at the current size (made on first use: the forward path has none)."""
        if self._gbuffer is not None and self._gbuffer.scale != self.shadow_scale:
            self._gbuffer.release()
            self._gbuffer = None
        if self._gbuffer is None:
            self._gbuffer = GBuffer(self.ctx, self.size, self.radiance, self.depth, self.shadow_scale)
        return self._gbuffer

    @property
    def ldr(self) -> moderngl.Texture:
        """The tonemapped RGBA8 frame a post AA pass reads (made on first use)."""
        return self._ldr_pair()[0]

    @property
    def ldr_fbo(self) -> moderngl.Framebuffer:
        return self._ldr_pair()[1]

    def _ldr_pair(self) -> tuple[moderngl.Texture, moderngl.Framebuffer]:
        if self._ldr is None:
            tex = self.ctx.texture(self.size, 4)
            tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
            tex.repeat_x = tex.repeat_y = False
            self._ldr = (tex, self.ctx.framebuffer([tex]))
        return self._ldr

    def ensure(self, size: tuple[int, int]) -> None:
        if size == self.size:
            return
        self.release()
        self.radiance = self.ctx.texture(size, 4, dtype="f4")
        self.radiance.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.radiance.repeat_x = self.radiance.repeat_y = False
        self.depth = self.ctx.depth_texture(size)
        self.depth.compare_func = ""  # sampled as plain depth by the occluder passes
        self.depth.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.radiance_fbo = self.ctx.framebuffer([self.radiance], self.depth)
        self.size = size

    def release(self) -> None:
        if self._gbuffer is not None:
            self._gbuffer.release()
            self._gbuffer = None
        if self._ldr is not None:
            release_framebuffer(self._ldr[1])
            self._ldr[0].release()
            self._ldr = None
        if self.radiance_fbo is not None:
            release_framebuffer(self.radiance_fbo)
        for obj in (self.radiance, self.depth):
            if obj is not None:
                obj.release()
        self.radiance = self.depth = self.radiance_fbo = None
        self.size = None


@dataclass
class Frame:
    """One frame's inputs. Matrices are numpy (4, 4) column-vector convention (clip = P @ V @ p)."""

    view: View
    size: tuple[int, int]  # (width, height) pixels
    near: float
    far: float
    exposure: float
    targets: Targets
    output: moderngl.Framebuffer  # where display passes draw (ctx.screen in a window)
    time: float = 0.0  # seconds, places animated occluders (later passes)

    @property
    def aspect(self) -> float:
        return self.size[0] / self.size[1]

    @property
    def view_matrix(self) -> np.ndarray:
        return self.view.view_matrix()

    @property
    def projection(self) -> np.ndarray:
        return perspective(self.view.fov_y_deg, self.aspect, self.near, self.far)

    @property
    def view_proj(self) -> np.ndarray:
        return self.projection @ self.view_matrix

    @property
    def ray_basis(self) -> np.ndarray:
        return self.view.ray_basis(self.aspect)
