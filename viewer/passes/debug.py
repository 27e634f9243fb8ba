"""Walk's debug views (the panel's "debug view"): what the frame is made of, shown alone.

  texels       a checker with one cell per lightmap texel (texel density, Unity's and Godot's view)
  direction    the dominant direction d as the colour 0.5 + 0.5 d (the normal in flat and sh)
  ambient      the ambient part alone, lit and tonemapped as usual
  directional  the directional part alone, with the sun layer where it is on
  visibility   the occluder passes' visibility target (r ambient, g directional, b sun); deferred path only

texels, direction and ambient / directional are the lightmap pass's DEBUG_VIEW programs
(shaders/lightmap.glsl); visibility is VisibilityViewPass below. PropBoxPass draws the prop
volumes' boxes (the margin included: where a prop's occlusion reaches) over any view.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from viewer.frame import Frame
from viewer.passes.base import fullscreen_vao
from viewer.shaders import load_program, set_uniforms

BOX_COLOUR = (4.0, 0.2, 4.0)  # magenta radiance, bright enough through the tonemap at the usual exposures
_BOX_EDGES = np.array([[0, 1], [2, 3], [4, 5], [6, 7], [0, 2], [1, 3], [4, 6], [5, 7], [0, 4], [1, 5], [2, 6], [3, 7]])


@dataclass(frozen=True)
class DebugView:
    """parts: weights of (ambient, directional, sun layer); code: shaders/lightmap.glsl u_debug;
    raw: the radiance target holds display colours (TonemapPass.raw); deferred: needs the deferred path."""

    name: str
    parts: tuple[float, float, float] = (1.0, 1.0, 1.0)
    code: int = 0
    raw: bool = False
    deferred: bool = False


DEBUG_VIEWS = {v.name: v for v in (
    DebugView("texels", code=1, raw=True),
    DebugView("direction", code=2, raw=True),
    DebugView("ambient", parts=(1.0, 0.0, 0.0)),
    DebugView("directional", parts=(0.0, 1.0, 1.0)),
    DebugView("visibility", raw=True, deferred=True),
)}
VIEW_NAMES = ("off", *DEBUG_VIEWS)


def check_view(name: str) -> DebugView | None:
    """"off" -> None, a DEBUG_VIEWS name -> its DebugView; else ValueError."""
    if name == "off":
        return None
    if name not in DEBUG_VIEWS:
        raise ValueError(f"unknown debug view {name!r} ({', '.join(VIEW_NAMES)})")
    return DEBUG_VIEWS[name]


class VisibilityViewPass:
    """The visibility target over the radiance, as a display colour."""

    name = "visibility_view"
    reads = ("visibility",)
    writes = ("radiance",)

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.prog = load_program(ctx, "debug_visibility")
        self.vao = fullscreen_vao(ctx, self.prog)
        set_uniforms(self.prog, {"u_visibility": 0})

    def render(self, frame: Frame) -> None:
        gb = frame.targets.gbuffer
        frame.targets.radiance_fbo.use()
        self.ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        gb["visibility"].use(0)
        set_uniforms(self.prog, {"u_scale": gb.scale})
        self.vao.render(moderngl.TRIANGLES, vertices=3)

    def release(self) -> None:
        self.vao.release()
        self.prog.release()


def box_lines(lo: np.ndarray, hi: np.ndarray, matrix: np.ndarray | None = None) -> np.ndarray:
    """Box lo, hi (3,) in a frame placed by matrix (4, 4) (None: world) -> (24, 3) float32 line endpoints."""
    corners = np.array([[(hi if i & 4 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 1 else lo)[2]]
                        for i in range(8)], np.float64)
    if matrix is not None:
        m = np.asarray(matrix, np.float64)
        corners = corners @ m[:3, :3].T + m[:3, 3]
    return corners[_BOX_EDGES.ravel()].astype(np.float32)


class PropBoxPass:
    """Each placed prop's volume box (its mesh's bounds grown by the margin) as lines."""

    name = "prop_boxes"
    reads = ("depth", "radiance")  # lines over the frame
    writes = ("radiance",)

    def __init__(self, ctx: moderngl.Context, volumes) -> None:
        self.ctx = ctx
        self.volumes = {v.owner: v for v in volumes}
        self.placements = []
        self.prog = load_program(ctx, "boxes")
        self.vbo = ctx.buffer(reserve=24 * 12 * max(1, len(self.volumes)), dynamic=True)
        self.vao = ctx.vertex_array(self.prog, [(self.vbo, "3f", "in_position")])
        set_uniforms(self.prog, {"u_colour": np.asarray(BOX_COLOUR, np.float32)})

    def lines(self) -> np.ndarray:
        """-> (24 k, 3) float32 world endpoints of the k placed props that have a volume."""
        parts = [box_lines(v.box[0] - v.margin, v.box[1] + v.margin, p.matrix)
                 for p in self.placements if (v := self.volumes.get(p.owner)) is not None]
        return np.concatenate(parts) if parts else np.zeros((0, 3), np.float32)

    def render(self, frame: Frame) -> None:
        lines = self.lines()
        if not len(lines):
            return
        if lines.nbytes > self.vbo.size:
            self.vao.release()
            self.vbo.release()
            self.vbo = self.ctx.buffer(reserve=lines.nbytes, dynamic=True)
            self.vao = self.ctx.vertex_array(self.prog, [(self.vbo, "3f", "in_position")])
        self.vbo.write(lines.tobytes())
        frame.targets.radiance_fbo.use()
        self.ctx.enable_only(moderngl.DEPTH_TEST)
        self.ctx.depth_func = "<="
        set_uniforms(self.prog, {"u_view_proj": frame.view_proj})
        self.vao.render(moderngl.LINES, vertices=len(lines))

    def release(self) -> None:
        for obj in (self.vao, self.vbo, self.prog):
            obj.release()
