"""Deferred lighting (shaders/lighting.glsl): radiance += ambient part x ambient visibility +
directional part x directional visibility (+ the sun layer x sun visibility), added onto the emission the G-buffer pass wrote; a
visibility target at 1/shadow_scale resolution is upsampled with a depth-aware (joint bilateral)
filter."""

from __future__ import annotations

import moderngl

from viewer.frame import Frame
from viewer.passes.base import fullscreen_vao
from viewer.shaders import load_program, set_uniforms


class LightingPass:
    name = "lighting"
    reads = ("ambient", "directional", "direction", "visibility", "depth", "radiance")  # added onto the emission
    writes = ("radiance",)

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self._programs: dict[tuple[bool, bool], tuple[moderngl.Program, moderngl.VertexArray]] = {}
        self.sun_layer = False  # + the sun layer's target x sun visibility (the Renderer sets it)

    def _program(self, upsample: bool, sun: bool) -> tuple[moderngl.Program, moderngl.VertexArray]:
        """One program per (upsample, sun layer) (a CPU rasteriser pays for every branch)."""
        key = (upsample, sun)
        if key not in self._programs:
            defines = {**({"UPSAMPLE": 1} if upsample else {}), **({"SUN_LAYER": 1} if sun else {})}
            prog = load_program(self.ctx, "lighting", defines or None)
            units = {"u_ambient": 0, "u_directional": 1, "u_visibility": 2}
            if upsample:
                units["u_depth"] = 3
            if sun:
                units["u_direction"] = 4
            set_uniforms(prog, units)
            self._programs[key] = (prog, fullscreen_vao(self.ctx, prog))
        return self._programs[key]

    def render(self, frame: Frame) -> None:
        gb = frame.targets.gbuffer
        frame.targets.radiance_fbo.use()
        for unit, name in enumerate(("ambient", "directional", "visibility")):
            gb[name].use(unit)
        sun = self.sun_layer
        if sun:
            gb["direction"].use(4)
        prog, vao = self._program(gb.scale > 1, sun)
        if gb.scale > 1:
            frame.targets.depth.use(3)
            set_uniforms(prog, {"u_scale": gb.scale, "u_near": frame.near, "u_far": frame.far})
        self.ctx.enable_only(moderngl.BLEND)
        self.ctx.blend_func = moderngl.ONE, moderngl.ONE
        vao.render(moderngl.TRIANGLES, vertices=3)
        self.ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        for prog, vao in self._programs.values():
            vao.release()
            prog.release()
        self._programs.clear()
