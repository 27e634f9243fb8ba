"""Lighting from the SH lightmap into the linear radiance target (shaders/lightmap.glsl)."""

from __future__ import annotations

import moderngl

from viewer.frame import Frame
from viewer.resources import SceneResources
from viewer.shaders import load_program, set_uniforms

LIGHTMAP_UNIT = 0  # texture units
BASE_COLOR_UNIT = 1


class LightmapPass:
    """Clears radiance + depth, draws every atlas mesh: base colour / pi * E_SH(n) + emission."""

    name = "lightmap"
    reads = ()
    writes = ("radiance", "depth")

    def __init__(self, ctx: moderngl.Context, resources: SceneResources) -> None:
        self.ctx = ctx
        self.res = resources
        self.prog = load_program(ctx, "lightmap")
        set_uniforms(self.prog, {"u_lightmap": LIGHTMAP_UNIT, "u_base_color_texture": BASE_COLOR_UNIT})
        self.vaos = [(resources.vertex_array(self.prog, m), m.material) for m in resources.meshes]

    def render(self, frame: Frame) -> None:
        fbo = frame.targets.radiance_fbo
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        # No culling: the glTF loader does not carry doubleSided, and the reference renders both sides.
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<"
        self.res.lightmap.use(LIGHTMAP_UNIT)
        set_uniforms(self.prog, {"u_view_proj": frame.view_proj})
        for vao, mat_index in self.vaos:
            mat = self.res.materials[mat_index]
            mat.texture.use(BASE_COLOR_UNIT)
            set_uniforms(self.prog, {"u_base_color": mat.base_color, "u_emission": mat.emission})
            vao.render(moderngl.TRIANGLES)

    def release(self) -> None:
        for vao, _ in self.vaos:
            vao.release()
        self.prog.release()
