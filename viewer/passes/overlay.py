"""On-screen text (the frame time) drawn over the output (shaders/text.glsl, viewer/font.py)."""

from __future__ import annotations

import moderngl
import numpy as np

from viewer import font
from viewer.frame import Frame
from viewer.shaders import load_program, set_uniforms

FONT_UNIT = 0
MAX_CHARS = 96  # vertex buffer capacity
MARGIN = 8  # pixels from the top-left corner
INK = (1.0, 1.0, 0.6, 1.0)
BACKGROUND = (0.0, 0.0, 0.0, 0.65)  # behind the glyph cells, so text reads on bright scenes


class TextOverlayPass:
    """Draws `self.text` (set by the caller each frame) in the top-left corner of frame.output."""

    name = "overlay"
    reads = ("output",)
    writes = ("output",)

    def __init__(self, ctx: moderngl.Context, scale: int = 2) -> None:
        self.ctx = ctx
        self.scale = scale
        self.text = ""
        self.prog = load_program(ctx, "text")
        glyphs = font.atlas()
        self.font = ctx.texture((glyphs.shape[1], glyphs.shape[0]), 1, glyphs.tobytes())
        self.font.filter = (moderngl.NEAREST, moderngl.NEAREST)
        self.vbo = ctx.buffer(reserve=MAX_CHARS * 6 * 4 * 4, dynamic=True)
        self.vao = ctx.vertex_array(self.prog, [(self.vbo, "2f 2f", "in_position", "in_texcoord_0")])
        set_uniforms(self.prog, {"u_font": FONT_UNIT, "u_color": INK, "u_background": BACKGROUND})

    def render(self, frame: Frame) -> None:
        if not self.text:
            return
        verts = font.layout(self.text[:MAX_CHARS], MARGIN, MARGIN, self.scale)
        self.vbo.write(verts.tobytes())
        frame.output.use()
        self.ctx.enable_only(moderngl.BLEND)
        self.ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        self.font.use(FONT_UNIT)
        set_uniforms(self.prog, {"u_viewport": np.array(frame.size, np.float32)})
        self.vao.render(moderngl.TRIANGLES, vertices=len(verts))
        self.ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.font, self.prog):
            obj.release()
