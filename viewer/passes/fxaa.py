"""Post-process antialiasing in walk: FXAA on the tonemapped frame (shaders/fxaa.glsl).

Why a post AA and not MSAA: the deferred path's G-buffer, the occluder passes' depth reconstruction
and the joint-bilateral upsample all read one sample per pixel; MSAA would need per-sample shading
in each of them. FXAA reads the finished 8-bit frame only, so it works on both paths and every
debug view. Its cost is measured by `dirlight bench SCENE --aa fxaa` (docs/walk.md).
"""

from __future__ import annotations

import moderngl

from viewer.frame import Frame
from viewer.passes.base import fullscreen_vao
from viewer.shaders import load_program, set_uniforms

LDR_UNIT = 0


class FxaaPass:
    name = "fxaa"
    reads = ("ldr",)
    writes = ("output",)

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "fxaa")
        self.vao = fullscreen_vao(ctx, self.prog)
        set_uniforms(self.prog, {"u_ldr": LDR_UNIT})

    def render(self, frame: Frame) -> None:
        frame.output.use()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        frame.targets.ldr.use(LDR_UNIT)
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
        self.prog.release()
