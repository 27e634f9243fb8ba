"""Background radiance where no geometry was drawn (shaders/sky.glsl)."""

from __future__ import annotations

import moderngl
import numpy as np

from baker.scene import Sky
from viewer.frame import Frame
from viewer.passes.base import fullscreen_vao
from viewer.shaders import load_program, set_uniforms


class SkyPass:
    """Sky.radiance of each pixel's view ray (black without a sky), behind the geometry."""

    name = "sky"
    reads = ("depth", "radiance")  # only where nothing was drawn
    writes = ("radiance",)

    def __init__(self, ctx: moderngl.Context, sky: Sky | None) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "sky")
        self.vao = fullscreen_vao(ctx, self.prog)
        zenith = np.zeros(3) if sky is None else sky.zenith
        horizon = np.zeros(3) if sky is None else sky.horizon
        set_uniforms(self.prog, {"u_sky_zenith": np.asarray(zenith), "u_sky_horizon": np.asarray(horizon)})

    def render(self, frame: Frame) -> None:
        frame.targets.radiance_fbo.use()
        # Drawn at depth 1.0 against the cleared 1.0: only pixels no triangle covered pass "<=".
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<="
        self.ctx.depth_mask = False
        set_uniforms(self.prog, {"u_ray_basis": frame.ray_basis})
        self.vao.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.depth_mask = True

    def release(self) -> None:
        self.vao.release()
        self.prog.release()
