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


def check_order(passes: list[Pass], external: tuple[str, ...] = ()) -> None:
    """Every target a pass reads must be written by an earlier pass (or be `external`)."""
    written = set(external)
    for p in passes:
        missing = [t for t in p.reads if t not in written]
        if missing:
            raise ValueError(f"pass '{p.name}' reads {missing} before any pass writes them")
        written.update(p.writes)
