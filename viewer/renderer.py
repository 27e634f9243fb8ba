"""The frame: passes over one scene + bake, chosen by one function (`build_frame`) from the
frame's options (viewer/options.py) and compiled into a frame graph (viewer/graph.py).

    forward   lightmap [-> seams] [-> prop_boxes] -> sky
    deferred  gbuffer -> occluders [-> props] -> lighting [-> visibility_view] [-> seams]
              [-> characters] [-> prop_meshes] [-> prop_boxes] -> sky
    display   tonemap [-> fxaa] [-> overlay] [-> panel]

The deferred path is the default where the scene has [[occluder]] entries; without occluders it
draws the image of the forward path (to half-float rounding). A render asks the graph for its
outputs: "output" (the display) runs every pass; "radiance" (a shot's linear image) culls the
display passes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.props import prop_meshes as scene_prop_meshes
from baker.scene import Scene
from viewer.camera import View, clip_range
from viewer.context import release_framebuffer
from viewer.frame import Frame, Targets
from viewer.graph import FrameGraph, PassHook
from viewer.options import FrameOptions
from viewer.passes import LightmapPass, Pass, SkyPass, TonemapPass
from viewer.passes.characters import CharacterPass
from viewer.passes.lighting import LightingPass
from viewer.passes.occluders import OccluderPass, scene_rows
from viewer.passes.props import PropMeshPass, PropOcclusionPass, scene_placements
from viewer.passes.reflections import ReflectionProbes
from viewer.resources import SceneResources

DISPLAY = ("output",)  # what a displayed frame asks for
LINEAR = ("radiance",)  # what a shot reads back


def build_frame(options: FrameOptions, r: Renderer) -> list[Pass]:
    """The frame's passes in the order they draw (the module docstring), from `options`: the one
    place that decides which passes there are. `r` makes each pass on first use."""
    from viewer.passes.debug import DEBUG_VIEWS

    view = DEBUG_VIEWS.get(options.debug_view)
    passes: list[Pass] = [r.part("lightmap")]
    if options.deferred:
        passes += [r.part("occluders"), *([r.part("props")] if r.has_props else []), r.part("lighting")]
        if view is not None and view.deferred:
            passes.append(r.part("visibility_view"))
    if options.seams:
        passes.append(r.part("seams"))
    if options.deferred:
        passes += [r.part("characters")] if options.characters else []
        passes += [r.part("prop_meshes")] if r.has_props else []
    if options.prop_boxes:
        passes.append(r.part("prop_boxes"))
    passes += [r.part("sky"), r.part("tonemap")]
    passes += [r.part("fxaa")] if options.aa == "fxaa" else []
    passes += [r.part("overlay")] if options.overlay else []
    passes += [r.part("panel")] if options.panel else []
    return passes


class Renderer:
    """Owns the GPU copies of one scene + bake, the targets and the passes; works on any context."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, bake: Bake, options: FrameOptions | None = None,
                 precision: str = "auto", occluder_source: Callable | None = None,
                 prop_meshes: dict | None = None) -> None:
        """options: the frame's (default: the scene's, FrameOptions.for_scene); occluder_source(time)
        -> rows (viewer/passes/occluders.py) places the occluders each frame (default: the scene's
        paths); prop_meshes: [[occluder]] index -> baker.props.PropMesh (default: the scene's)."""
        options = FrameOptions.for_scene(scene) if options is None else options
        options.check(scene, bake)  # before anything is uploaded
        self.ctx, self.scene, self.bake = ctx, scene, bake
        self.bounds = scene.bounds()
        self.resources = SceneResources(ctx, scene, bake, precision)
        self.probes = ReflectionProbes(ctx, getattr(bake, "reflections", None))  # read by +probes variants
        self.targets = Targets(ctx)
        self._parts: dict[str, Pass] = {}
        self._meshes = scene_prop_meshes(scene) if prop_meshes is None else prop_meshes
        self.occluder_source = occluder_source or (self._scene_rows if scene.occluders else None)
        self.prop_source = self._scene_props  # time -> [PropPlacement] (set_props)
        self._graphs: dict[tuple[str, ...], FrameGraph] = {}
        self._options: FrameOptions | None = None
        self._output: moderngl.Framebuffer | None = None  # off-screen RGBA8 when no output is given
        try:
            self.configure(options)
        except BaseException:
            self.release()
            raise

    # ------------------------------------------------------------------ options
    @property
    def options(self) -> FrameOptions:
        return self._options

    @property
    def variant(self):
        return self._options.variant

    @property
    def deferred(self) -> bool:
        return self._options.deferred

    @property
    def has_props(self) -> bool:
        """Whether the scene's props are drawn and shadow (the deferred path, prop meshes given)."""
        return self._options.deferred and bool(self._meshes)

    @property
    def sun_available(self) -> bool:
        """Whether the sun layer can be drawn: a sun, and a bake that holds its layer."""
        return self.scene.sun is not None and bool(getattr(self.bake, "has_sun_layer", False))

    @property
    def probes_available(self) -> bool:
        """Whether the bake holds reflection probes (for a +probes variant)."""
        refl = getattr(self.bake, "reflections", None)
        return refl is not None and len(refl) > 0

    @property
    def raw(self) -> bool:
        """The radiance target holds a debug view's display colours, not light."""
        return self.part("tonemap").raw

    def configure(self, options: FrameOptions) -> None:
        """Draw every frame from now on with `options` (validated first: one error line when the
        scene or the bake cannot draw them); a variant's programs compile on first use."""
        if options == self._options:
            return
        options.check(self.scene, self.bake)
        if self._options is not None and options.deferred != self._options.deferred:
            if "lightmap" in self._parts:  # the G-buffer's programs are others
                self._parts.pop("lightmap").release()
        self._options = options
        self._apply(options)
        self._graphs.clear()
        self.graph(DISPLAY)  # a frame that cannot run fails here, not at its first render

    def update(self, **changes) -> None:
        """configure() with these FrameOptions fields changed."""
        self.configure(replace(self._options, **changes))

    def _apply(self, o: FrameOptions) -> None:
        """Each pass's settings from the options."""
        from viewer.passes.debug import DEBUG_VIEWS

        view = DEBUG_VIEWS.get(o.debug_view)
        self.part("lightmap").configure(o.variant, o.sun_mask, None if view is None or view.deferred else view)
        tonemap = self.part("tonemap")
        tonemap.raw = view is not None and view.raw
        tonemap.to_ldr = o.aa == "fxaa"
        tonemap.writes = ("ldr",) if tonemap.to_ldr else ("output",)
        self.targets.shadow_scale = o.shadows.scale  # the G-buffer is remade at the next frame
        if not o.deferred:
            return
        s = o.shadows
        sun = None
        if o.variant.sun:
            sun = np.array([*self.scene.sun.direction, self.scene.shadows.sun_cone_rad(self.scene.sun)])
        axis = None if s.light == "dominant" else np.asarray(self.scene.sun.direction, np.float64)
        for name in ("occluders", "props") if self.has_props else ("occluders",):
            p = self.part(name)
            p.method, p.light, p.sun, p.enabled = s.method, axis, sun, s.enabled
        self.part("lighting").sun_layer = o.variant.sun
        for name in ("characters", "prop_meshes") if self.has_props else ("characters",):
            self.part(name).set_sun_layer(o.variant.sun)

    # ------------------------------------------------------------------ passes
    def part(self, name: str) -> Pass:
        """The pass `name`, made on first use (build_frame and _apply ask for them). Names are the
        passes' own, but for "lightmap": the first pass, which is named "gbuffer" on the deferred path."""
        p = self._parts.get(name)
        if p is None:
            p = self._parts[name] = self._make(name)
        return p

    def _make(self, name: str) -> Pass:
        ctx, scene, bake, o = self.ctx, self.scene, self.bake, self._options
        probes = getattr(bake, "probes", None)
        if name == "lightmap":
            p = LightmapPass(ctx, self.resources, o.variant, deferred=o.deferred, sun=scene.sun,
                             sun_encoding=o.sun_mask, probes=self.probes)
            p.lightmap_size = bake.size
            return p
        if name == "characters":
            return CharacterPass(ctx, probes, scene.sky, sun=scene.sun, sun_layer=o.variant.sun)
        if name == "prop_meshes":
            return PropMeshPass(ctx, self._meshes, probes, scene.sky, sun=scene.sun, sun_layer=o.variant.sun)
        simple = {"occluders": lambda: OccluderPass(ctx), "lighting": lambda: LightingPass(ctx),
                  "props": lambda: PropOcclusionPass(ctx, getattr(bake, "props", [])),
                  "sky": lambda: SkyPass(ctx, scene.sky), "tonemap": lambda: TonemapPass(ctx)}
        if name in simple:
            return simple[name]()
        return _debug_pass(name, ctx, scene, bake)

    def graph(self, outputs: tuple[str, ...] = DISPLAY) -> FrameGraph:
        """The compiled frame for `outputs` (cached until the options change)."""
        g = self._graphs.get(outputs)
        if g is None:
            g = self._graphs[outputs] = FrameGraph.compile(build_frame(self._options, self), outputs)
        return g

    @property
    def passes(self) -> tuple[Pass, ...]:
        """The passes a displayed frame runs, in order."""
        return self.graph(DISPLAY).passes

    # ------------------------------------------------------------------ what is drawn
    def set_occluders(self, rows) -> None:
        """Fixed occluder rows (viewer/passes/occluders.py occluder_rows) for every frame from now on,
        shadowed and drawn; None returns to the scene's occluders placed at each frame's time."""
        if not self.deferred:
            raise ValueError("occluders need the deferred path (FrameOptions.deferred)")
        if rows is None:
            self.occluder_source = self._scene_rows if self.scene.occluders else None
        else:
            self.occluder_source = lambda t, rows=rows: rows

    def set_props(self, placements) -> None:
        """Fixed prop placements (viewer/passes/props.py PropPlacement; [] = no props, neither drawn
        nor shadowing) for every frame from now on; None returns to the scene's props at each time."""
        self.prop_source = self._scene_props if placements is None else (lambda t, p=list(placements): p)

    def set_prop_volumes(self, volumes) -> None:
        """Replace the bake's prop occlusion volumes (baker/props.py PropVolume, matched by owner)."""
        if self.has_props:
            self.part("props").set_volumes(volumes)

    def set_overlay(self, text: str) -> None:
        """The overlay's text (FrameOptions.overlay)."""
        self.part("overlay").text = text

    def set_panel(self, draw_data) -> None:
        """The panel's ImGui draw data for the next frame (FrameOptions.panel; None: nothing)."""
        self.part("panel").draw_data = draw_data

    def _scene_rows(self, t: float):
        s = self._options.shadows
        return scene_rows(self.scene, t, s.cone_deg, s.influence)

    def _scene_props(self, t: float):
        s = self._options.shadows
        return scene_placements(self.scene, t, s.cone_deg, s.influence)

    # ------------------------------------------------------------------ frames
    def frame(self, view: View, size: tuple[int, int], output: moderngl.Framebuffer | None = None,
              exposure: float | None = None, time: float = 0.0) -> Frame:
        """Frame state for `view` at `size`; output defaults to an off-screen RGBA8 framebuffer."""
        self.targets.ensure(size)
        if output is None:
            output = self._offscreen_output(size)
        near, far = clip_range(np.asarray(view.position), self.bounds)
        return Frame(view=view, size=size, near=near, far=far,
                     exposure=self.scene.exposure if exposure is None else exposure,
                     targets=self.targets, output=output, time=time)

    def render(self, frame: Frame, hook: PassHook | None = None, outputs: tuple[str, ...] = DISPLAY) -> None:
        """Draw `frame`: the passes that `outputs` need, in order (hook: viewer.graph.FrameGraph.execute)."""
        graph = self.graph(outputs)
        names = set(graph.names)
        if self.deferred and self.occluder_source is not None:
            rows = self.occluder_source(frame.time)
            self.part("occluders").set_rows(rows)
            if "characters" in names:
                self.part("characters").set_rows(rows)
        if self.has_props:
            placements = self.prop_source(frame.time)
            self.part("props").set_placements(placements)
            self.part("prop_meshes").set_placements(placements)
            if "prop_boxes" in names:
                self.part("prop_boxes").placements = placements
        graph.execute(frame, hook)

    def read_radiance(self) -> np.ndarray:
        """The linear radiance target -> (h, w, 3) float32, row 0 = top of the picture."""
        w, h = self.targets.size
        data = np.frombuffer(self.targets.radiance.read(), np.float32).reshape(h, w, 4)
        return np.ascontiguousarray(data[::-1, :, :3])  # GL row 0 is the bottom

    def read_output(self, frame: Frame) -> np.ndarray:
        """frame.output -> (h, w, 3) uint8, row 0 = top."""
        w, h = frame.size
        data = np.frombuffer(frame.output.read(viewport=(0, 0, w, h), components=3), np.uint8)
        return np.ascontiguousarray(data.reshape(h, w, 3)[::-1])

    def _offscreen_output(self, size: tuple[int, int]) -> moderngl.Framebuffer:
        if self._output is None or self._output.size != size:
            self._release_output()
            self._output = self.ctx.framebuffer([self.ctx.renderbuffer(size, 4)])
        return self._output

    def _release_output(self) -> None:
        if self._output is not None:
            attachments = self._output.color_attachments
            release_framebuffer(self._output)
            for att in attachments:
                att.release()
            self._output = None

    def release(self) -> None:
        for p in self._parts.values():
            p.release()
        self._parts.clear()
        self._graphs.clear()
        self._release_output()
        self.targets.release()
        self.resources.release()
        self.probes.release()


def _debug_pass(name: str, ctx: moderngl.Context, scene: Scene, bake: Bake) -> Pass:
    """The passes that only a view option asks for (seams, debug views, AA, overlay, panel)."""
    if name == "seams":
        from viewer.passes.seams import SeamPass

        return SeamPass(ctx, scene, bake)
    if name == "visibility_view":
        from viewer.passes.debug import VisibilityViewPass

        return VisibilityViewPass(ctx)
    if name == "prop_boxes":
        from viewer.passes.debug import PropBoxPass

        return PropBoxPass(ctx, getattr(bake, "props", []))
    if name == "fxaa":
        from viewer.passes.fxaa import FxaaPass

        return FxaaPass(ctx)
    if name == "overlay":
        from viewer.passes.overlay import TextOverlayPass

        return TextOverlayPass(ctx)
    if name == "panel":
        from viewer.passes.panel import PanelPass

        return PanelPass(ctx)
    raise KeyError(f"no pass named {name!r}")
