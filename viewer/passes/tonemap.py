"""Linear radiance -> display framebuffer (shaders/tonemap.glsl; numpy twin viewer/tonemap.py)."""

from __future__ import annotations

import moderngl

from viewer.frame import Frame
from viewer.passes.base import fullscreen_vao
from viewer.shaders import load_program, set_uniforms

RADIANCE_UNIT = 0


class TonemapPass:
    """exposure x ACES (Narkowicz) -> sRGB, quantised to 8 bits, into frame.output."""

    name = "tonemap"
    reads = ("radiance",)
    writes = ("output",)

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "tonemap")
        self.vao = fullscreen_vao(ctx, self.prog)
        set_uniforms(self.prog, {"u_radiance": RADIANCE_UNIT})
        self.raw = False  # the radiance target holds display colours (a debug view): shown as they are
        self.to_ldr = False  # write the targets' "ldr" texture (a post AA pass reads it), not frame.output

    def render(self, frame: Frame) -> None:
        (frame.targets.ldr_fbo if self.to_ldr else frame.output).use()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        frame.targets.radiance.use(RADIANCE_UNIT)
        set_uniforms(self.prog, {"u_exposure": float(frame.exposure), "u_raw": self.raw})
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
        self.prog.release()
