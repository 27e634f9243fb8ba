"""The pass interface and the one full-screen triangle every full-screen pass draws."""

from __future__ import annotations

from typing import ClassVar, Protocol

import moderngl

from viewer.frame import Frame


class Pass(Protocol):
    name: str
    reads: ClassVar[tuple[str, ...]]  # target names (viewer/frame.py) read by render()
    writes: ClassVar[tuple[str, ...]]  # target names written

    def render(self, frame: Frame) -> None: ...

    def release(self) -> None: ...


def fullscreen_vao(ctx: moderngl.Context, prog: moderngl.Program) -> moderngl.VertexArray:
    """Attribute-less VAO: the vertex shader makes the triangle from gl_VertexID (common.glsl)."""
    return ctx.vertex_array(prog, [])
