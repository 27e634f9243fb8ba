"""The seam view (`shot --mode seams`, key K in walk): lightmap UV seams painted over the scene."""

from __future__ import annotations

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.geometry import flatten
from baker.scene import Scene
from viewer.frame import Frame
from viewer.shaders import load_program, set_uniforms

LINE_RADIANCE = 8.0  # W/(m^2 sr): still saturated at the 1/3-pixel coverage of a shot at ssaa 3


def seam_lines(scene: Scene, bake: Bake) -> np.ndarray:
    """(2k, 4) float32 line vertices: world position and 1.0 for creases, 0.0 for stitched seams."""
    from baker.seams import find_seams

    seams = find_seams(flatten(scene, bake.atlas), bake.size)
    pos = seams.positions.reshape(-1, 3)
    crease = np.repeat(seams.crease.astype(np.float32), 2)[:, None]
    return np.ascontiguousarray(np.concatenate([pos, crease], 1), np.float32)


class SeamPass:
    """Draws every seam edge as a line, depth-tested against the lit scene."""

    name = "seams"
    reads = ("depth", "radiance")  # lines over the lit frame
    writes = ("radiance",)

    def __init__(self, ctx: moderngl.Context, scene: Scene, bake: Bake) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "seams")
        lines = seam_lines(scene, bake)
        self.count = len(lines)
        self.vbo = ctx.buffer(lines.tobytes() if len(lines) else np.zeros(4, np.float32).tobytes())
        self.vao = ctx.vertex_array(self.prog, [(self.vbo, "3f 1f", "in_position", "in_crease")])
        set_uniforms(self.prog, {"u_intensity": LINE_RADIANCE})

    def render(self, frame: Frame) -> None:
        if self.count == 0:
            return
        frame.targets.radiance_fbo.use()
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<="
        set_uniforms(self.prog, {"u_view_proj": frame.view_proj})
        self.vao.render(moderngl.LINES, vertices=self.count)

    def release(self) -> None:
        self.vao.release()
        self.vbo.release()
        self.prog.release()
