"""Dear ImGui's draw data drawn with moderngl over the display output (shaders/panel.glsl).

imgui-bundle ships a renderer written on PyOpenGL; this one is a pass like the others (program,
buffers, a `render(frame)`), so the panel goes through the same moderngl state handling, and bench
can time it by name. It honours ImGui's RendererHasTextures protocol: the font atlas arrives as an
ImTextureData to create or update, and each draw command names the texture it samples.
"""

from __future__ import annotations

import moderngl
import numpy as np

from viewer.frame import Frame
from viewer.shaders import load_program, set_uniforms

TEXTURE_UNIT = 0
VERTEX_FORMAT = "2f 2f 4f1"  # ImDrawVert: pos, uv, col (RGBA8); imgui.VERTEX_SIZE = 20 bytes
INITIAL_BYTES = 1 << 16  # vertex and index buffers grow by doubling from this


class PanelPass:
    """Draws `self.draw_data` (an imgui.ImDrawData, set by viewer.panel.Panel each frame; None: nothing)."""

    name = "panel"
    reads = ("output",)
    writes = ("output",)

    def __init__(self, ctx: moderngl.Context) -> None:
        from imgui_bundle import imgui

        if imgui.INDEX_SIZE != 4 or imgui.VERTEX_SIZE != 20:
            raise RuntimeError(f"unexpected ImGui vertex/index sizes {imgui.VERTEX_SIZE}/{imgui.INDEX_SIZE}")
        self.ctx = ctx
        self.draw_data = None
        self.prog = load_program(ctx, "panel")
        set_uniforms(self.prog, {"u_texture": TEXTURE_UNIT})
        self.vbo = ctx.buffer(reserve=INITIAL_BYTES, dynamic=True)
        self.ibo = ctx.buffer(reserve=INITIAL_BYTES, dynamic=True)
        self.vao = self._vao()
        self.textures: dict[int, moderngl.Texture] = {}  # ImTextureID (the GL name) -> texture

    def _vao(self) -> moderngl.VertexArray:
        return self.ctx.vertex_array(self.prog, [(self.vbo, VERTEX_FORMAT, "in_position", "in_texcoord_0",
                                                  "in_color_0")], self.ibo, index_element_size=4)

    def _ensure(self, vbytes: int, ibytes: int) -> None:
        if vbytes <= self.vbo.size and ibytes <= self.ibo.size:
            return
        self.vao.release()
        for name, need in (("vbo", vbytes), ("ibo", ibytes)):
            buf = getattr(self, name)
            if need > buf.size:
                size = buf.size
                while size < need:
                    size *= 2
                buf.release()
                setattr(self, name, self.ctx.buffer(reserve=size, dynamic=True))
        self.vao = self._vao()

    def update_textures(self) -> None:
        """Create, update and destroy the textures ImGui asks for (its font atlas)."""
        from imgui_bundle import imgui

        status = imgui.ImTextureStatus
        for tex in imgui.get_platform_io().textures:
            if tex.status in (status.want_create, status.want_updates):
                if tex.status == status.want_create or tex.tex_id not in self.textures:
                    gl = self.ctx.texture((tex.width, tex.height), 4)
                    gl.filter = (moderngl.LINEAR, moderngl.LINEAR)
                    gl.repeat_x = gl.repeat_y = False
                    self.textures[gl.glo] = gl
                    tex.set_tex_id(gl.glo)
                self.textures[tex.tex_id].write(np.ascontiguousarray(tex.get_pixels_array()).tobytes())
                tex.status = status.ok
            elif tex.status == status.want_destroy:
                gl = self.textures.pop(tex.tex_id, None)
                if gl is not None:
                    gl.release()
                tex.set_tex_id(0)
                tex.status = status.destroyed

    def render(self, frame: Frame) -> None:
        dd = self.draw_data
        if dd is None or not dd.valid:
            return
        self.update_textures()
        w, h = frame.size
        dw, dh = dd.display_size.x, dd.display_size.y
        if dw <= 0 or dh <= 0:
            return
        sx, sy = w / dw, h / dh  # framebuffer pixels per ImGui unit
        frame.output.use()
        ctx = self.ctx
        ctx.enable_only(moderngl.BLEND)
        ctx.blend_func = moderngl.SRC_ALPHA, moderngl.ONE_MINUS_SRC_ALPHA
        set_uniforms(self.prog, {"u_display": np.array([dw, dh], np.float32)})
        try:
            for cl in dd.cmd_lists:
                vbytes, ibytes = cl.vtx_buffer.size() * 20, cl.idx_buffer.size() * 4
                self._ensure(vbytes, ibytes)
                self.vbo.write(_bytes(cl.vtx_buffer.data_address(), vbytes))
                self.ibo.write(_bytes(cl.idx_buffer.data_address(), ibytes))
                for cmd in cl.cmd_buffer:
                    x0, y0, x1, y1 = cmd.clip_rect.x, cmd.clip_rect.y, cmd.clip_rect.z, cmd.clip_rect.w
                    if x1 <= x0 or y1 <= y0 or cmd.elem_count == 0:
                        continue
                    tex = self.textures.get(cmd.tex_ref.get_tex_id())
                    if tex is None:
                        continue
                    tex.use(TEXTURE_UNIT)
                    ctx.scissor = (int(x0 * sx), int(h - y1 * sy), int((x1 - x0) * sx), int((y1 - y0) * sy))
                    self.vao.render(moderngl.TRIANGLES, vertices=cmd.elem_count, first=cmd.idx_offset)
        finally:
            ctx.scissor = None
            ctx.disable(moderngl.BLEND)

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.ibo, self.prog, *self.textures.values()):
            obj.release()
        self.textures.clear()


def _bytes(address: int, n: int) -> bytes:
    import ctypes

    return ctypes.string_at(address, n)
