"""Walk's on-screen panel: every knob of the frame, debug views and a live per-pass timing graph.

Dear ImGui through imgui-bundle (docs/libraries.md says why), drawn by viewer/passes/panel.py.
`Panel.build` is the UI layer: it lays the widgets out and applies what the user changed to the
renderer's frame options (Renderer.configure) and to the WalkState the walk loop owns. It records where each widget landed
(`rects`), so a test can click a widget by its label through ImGui's own input queue (`click`)
exactly as the mouse would.

At the top a screenshot button (PNG + EXR like `shot`); then the sections: shading (base, probes,
sun layer, exposure), shadows (on/off, method, light axis, cone, influence, occluder-pass scale), view
(seams, debug view, prop boxes, antialiasing), time (time, pause), cameras (one button per scene
camera), timing (one graph per pass, by the bench's pass names, and the frame; in a window of its
own at the right where the window is SIDE_TIMING_WIDTH wide or more, else at the panel's end).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from baker.scene import SHADOW_SCALES
from baker.variant import Base

PANEL_WIDTH = 330  # ImGui units (pixels at scale 1)
PANEL_MARGIN = 8
ITEM_WIDTH = 170  # sliders' width; their labels take the rest
HISTORY_FRAMES = 240  # frames each timing graph shows
GRAPH_HEIGHT = 28
SIDE_TIMING_WIDTH = 960  # from this window width the timing graphs get a window of their own at the right
EXPOSURE_STOPS = (-8.0, 8.0)  # the exposure slider's range, stops about 1
INFLUENCE_RANGE = (0.05, 10.0)  # metres, the influence slider
DEFAULT_INFLUENCE = 1.0  # metres: the slider's start where [shadows] sets no influence
TIME_RANGE = (0.0, 120.0)  # seconds, the time slider


@dataclass
class WalkState:
    """What the walk loop owns and the panel may change (besides the Renderer itself)."""

    exposure: float
    time: float = 0.0  # the occluders' animation clock, seconds
    paused: bool = False
    show_panel: bool = True
    camera: str | None = None  # a bookmark asked for: the loop moves there and clears it
    screenshot: bool = False  # asked for: the loop writes PNG + EXR after the next frame
    message: str = ""  # the last screenshot's path, or why it failed


class TimingHistory:
    """The last HISTORY_FRAMES frames' per-pass and frame times, ms, by pass name."""

    def __init__(self, frames: int = HISTORY_FRAMES) -> None:
        self.frames = frames
        self.series: dict[str, deque[float]] = {}

    def push(self, per_pass: dict[str, float], frame_ms: float | None = None) -> None:
        items = dict(per_pass)
        if frame_ms is not None:
            items["frame"] = frame_ms
        for name, ms in items.items():
            self.series.setdefault(name, deque(maxlen=self.frames)).append(float(ms))

    def values(self, name: str) -> np.ndarray:
        """-> (k,) float32, oldest first."""
        return np.asarray(self.series.get(name, ()), np.float32)

    def median(self, name: str) -> float:
        v = self.values(name)
        return float(np.median(v)) if len(v) else math.nan


class Panel:
    """An ImGui context of its own, the widgets, and the input that reaches them."""

    def __init__(self) -> None:
        from imgui_bundle import imgui

        self.imgui = imgui
        self.context = imgui.create_context()
        io = imgui.get_io()
        io.set_ini_filename("")  # no imgui.ini beside the user's files
        io.backend_flags |= imgui.BackendFlags_.renderer_has_textures
        self.rects: dict[str, tuple[float, float, float, float]] = {}  # label -> (x0, y0, x1, y1), ImGui units
        self._events: deque = deque()  # one input step per frame (click)

    # ------------------------------------------------------------------ input
    @property
    def io(self):
        self.imgui.set_current_context(self.context)
        return self.imgui.get_io()

    @property
    def wants_mouse(self) -> bool:
        """The mouse is over the panel or dragging one of its widgets."""
        return bool(self.io.want_capture_mouse)

    def mouse_move(self, x: float, y: float) -> None:
        self.io.add_mouse_pos_event(float(x), float(y))

    def mouse_button(self, button: int, down: bool) -> None:
        self.io.add_mouse_button_event(int(button), bool(down))

    def scroll(self, dx: float, dy: float) -> None:
        self.io.add_mouse_wheel_event(float(dx), float(dy))

    def click(self, label: str, fx: float = 0.5, fy: float = 0.5) -> None:
        """Queue a left click at (fx, fy) of the widget `label`'s last rectangle: the pointer moves
        there in one frame, the button goes down in the next and up in the one after."""
        if label not in self.rects:
            raise KeyError(f"no widget {label!r} on the panel (have: {', '.join(self.rects)})")
        x0, y0, x1, y1 = self.rects[label]
        x, y = x0 + fx * (x1 - x0), y0 + fy * (y1 - y0)
        self._events.extend([lambda: self.mouse_move(x, y), lambda: self.mouse_button(0, True),
                             lambda: self.mouse_button(0, False)])

    @property
    def busy(self) -> bool:
        """Queued input not yet given to ImGui."""
        return bool(self._events)

    # ------------------------------------------------------------------ frame
    def new_frame(self, size: tuple[int, int], dt: float) -> None:
        """Start a frame of `size` ImGui units (the window's size) after dt seconds."""
        imgui = self.imgui
        imgui.set_current_context(self.context)
        io = imgui.get_io()
        io.display_size = imgui.ImVec2(float(size[0]), float(size[1]))
        io.delta_time = max(float(dt), 1e-4)
        if self._events:
            self._events.popleft()()
        imgui.new_frame()

    def end_frame(self):
        """-> the frame's imgui.ImDrawData (for viewer.passes.panel.PanelPass)."""
        self.imgui.set_current_context(self.context)
        self.imgui.render()
        return self.imgui.get_draw_data()

    def destroy(self) -> None:
        self.imgui.destroy_context(self.context)

    # ------------------------------------------------------------------ widgets
    def _rect(self, label: str, width: float | None = None) -> None:
        """Record the last item's rectangle; width: its frame's (a slider's label lies to its right)."""
        a, b = self.imgui.get_item_rect_min(), self.imgui.get_item_rect_max()
        self.rects[label] = (a.x, a.y, b.x if width is None else a.x + width, b.y)

    def _radio(self, label: str, active: bool) -> bool:
        clicked = self.imgui.radio_button(label, active)
        self._rect(label)
        return clicked and not active

    def _checkbox(self, label: str, value: bool) -> tuple[bool, bool]:
        changed, value = self.imgui.checkbox(label, value)
        self._rect(label)
        return changed, value

    def _slider(self, label: str, value: float, lo: float, hi: float, fmt: str = "%.1f") -> tuple[bool, float]:
        width = self.imgui.calc_item_width()
        changed, value = self.imgui.slider_float(label, float(value), lo, hi, fmt)
        self._rect(label, width)
        return changed, value

    def _button(self, label: str) -> bool:
        clicked = self.imgui.button(label)
        self._rect(label)
        return clicked

    def _header(self, label: str) -> bool:
        imgui = self.imgui
        return imgui.collapsing_header(label, imgui.TreeNodeFlags_.default_open)

    def build(self, state: WalkState, renderer, history: TimingHistory) -> None:
        """Lay out the panel for this frame and apply the user's changes."""
        imgui = self.imgui
        io = imgui.get_io()
        height = max(100.0, io.display_size.y - 2 * PANEL_MARGIN)
        imgui.set_next_window_pos(imgui.ImVec2(PANEL_MARGIN, PANEL_MARGIN), imgui.Cond_.always)
        imgui.set_next_window_size(imgui.ImVec2(PANEL_WIDTH, height), imgui.Cond_.always)
        imgui.set_next_window_bg_alpha(0.8)
        flags = imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
        imgui.begin("dirlight (F1 hides)", None, flags)
        imgui.push_item_width(ITEM_WIDTH)
        try:
            ms = history.median("frame")
            fps = 1000.0 / ms if ms > 0 else math.nan
            imgui.text(f"{renderer.scene.name}  {renderer.variant}  {ms:.2f} ms  {fps:.0f} fps")
            if self._button("screenshot (PNG + EXR)"):
                state.screenshot = True
            if state.message:
                imgui.text_wrapped(state.message)
            if self._header("shading"):
                self._shading(state, renderer)
            if self._header("shadows"):
                self._shadows(renderer)
            if self._header("view"):
                self._view(renderer)
            if self._header("time"):
                self._time(state)
            if self._header("cameras"):
                self._cameras(state, renderer)
            side = io.display_size.x >= SIDE_TIMING_WIDTH
            if not side and self._header("timing"):
                self._timing(history, renderer)
        finally:
            imgui.pop_item_width()
            imgui.end()
        if side:
            self._timing_window(history, renderer)

    def _timing_window(self, history: TimingHistory, renderer) -> None:
        """The timing graphs in a window of their own at the top right (wide windows only)."""
        imgui = self.imgui
        width = PANEL_WIDTH - 10
        imgui.set_next_window_pos(imgui.ImVec2(imgui.get_io().display_size.x - width - PANEL_MARGIN, PANEL_MARGIN),
                                  imgui.Cond_.always)
        imgui.set_next_window_size(imgui.ImVec2(width, 0), imgui.Cond_.always)
        imgui.set_next_window_bg_alpha(0.6)
        flags = (imgui.WindowFlags_.no_saved_settings | imgui.WindowFlags_.no_move | imgui.WindowFlags_.no_resize
                 | imgui.WindowFlags_.always_auto_resize)
        imgui.begin("timing, ms per pass", None, flags)
        try:
            self._timing(history, renderer)
        finally:
            imgui.end()

    def _shading(self, state: WalkState, renderer) -> None:
        imgui = self.imgui
        variant = renderer.variant
        for k, base in enumerate(Base):
            if k % 3:
                imgui.same_line()
            if self._radio(str(base), variant.base is base):
                renderer.update(variant=variant.with_base(base))
        imgui.begin_disabled(not renderer.probes_available or variant.base is not Base.AD)
        changed, on = self._checkbox("reflection probes (R)", variant.probes)
        if changed:
            renderer.update(variant=variant.with_probes(on))
        imgui.end_disabled()
        imgui.begin_disabled(not renderer.sun_available)
        changed, on = self._checkbox("sun layer (L)", renderer.variant.sun)
        if changed:
            renderer.update(variant=renderer.variant.with_sun(on))
        imgui.end_disabled()
        stops = math.log2(state.exposure)
        changed, stops = self._slider("exposure, stops", stops, *EXPOSURE_STOPS, "%+.1f")
        if changed:
            state.exposure = 2.0 ** stops

    def _shadows(self, renderer) -> None:
        from baker.occlusion import METHODS

        imgui = self.imgui
        if not renderer.deferred:
            imgui.text_wrapped("no dynamic occluders: the forward path has no shadow settings")
            return
        s = renderer.options.shadows
        options = renderer.options
        changed, on = self._checkbox("shadows (O)", s.enabled)
        if changed:
            renderer.configure(options.with_shadows(enabled=on))
        imgui.text("method")
        for method in METHODS:
            imgui.same_line()
            if self._radio(method, s.method == method):
                renderer.configure(options.with_shadows(method=method))
        imgui.text("light axis")
        for light in ("dominant", "sun"):
            imgui.same_line()
            imgui.begin_disabled(light == "sun" and renderer.scene.sun is None)
            if self._radio(f"{light}##light", s.light == light):  # "dominant" is a base's label too
                renderer.configure(options.with_shadows(light=light))
            imgui.end_disabled()
        cone = renderer.scene.shadows.cone_deg if s.cone_deg is None else s.cone_deg
        changed, cone = self._slider("cone, deg ([ ])", cone, 0.0, 90.0, "%.1f")
        if changed:
            renderer.configure(options.with_shadows(cone_deg=float(cone)))
        changed, scene_value = self._checkbox("scene's influence", s.influence is None)
        if changed:  # one value for every occluder, from the scene's [shadows] influence where it sets one
            value = None if scene_value else float(renderer.scene.shadows.influence or DEFAULT_INFLUENCE)
            renderer.configure(options.with_shadows(influence=value))
        if renderer.options.shadows.influence is not None:
            changed, value = self._slider("influence, m", renderer.options.shadows.influence, *INFLUENCE_RANGE, "%.2f")
            if changed:
                renderer.configure(renderer.options.with_shadows(influence=float(value)))
        imgui.text("occluder pass at 1/")
        for scale in SHADOW_SCALES:
            imgui.same_line()
            if self._radio(f"{scale}##scale", renderer.options.shadows.scale == scale):
                renderer.configure(renderer.options.with_shadows(scale=scale))

    def _view(self, renderer) -> None:
        from viewer.options import AA_MODES
        from viewer.passes.debug import DEBUG_VIEWS, VIEW_NAMES

        imgui = self.imgui
        o = renderer.options
        changed, on = self._checkbox("seams (K)", o.seams)
        if changed:
            renderer.update(seams=on)
        imgui.text("debug view")
        for k, name in enumerate(VIEW_NAMES):
            if k % 3:
                imgui.same_line()
            view = DEBUG_VIEWS.get(name)
            imgui.begin_disabled(view is not None and view.deferred and not renderer.deferred)
            if self._radio(f"{name}##view", renderer.options.debug_view == name):
                renderer.update(debug_view=name)
            imgui.end_disabled()
        imgui.begin_disabled(not renderer.has_props)
        changed, on = self._checkbox("prop volume boxes", renderer.options.prop_boxes)
        if changed:
            renderer.update(prop_boxes=on)
        imgui.end_disabled()
        imgui.begin_disabled(not renderer.deferred)
        changed, on = self._checkbox("characters drawn", renderer.options.characters)
        if changed:
            renderer.update(characters=on)
        imgui.end_disabled()
        imgui.text("antialiasing")
        for aa in AA_MODES:
            imgui.same_line()
            if self._radio(f"{aa}##aa", renderer.options.aa == aa):
                renderer.update(aa=aa)

    def _time(self, state: WalkState) -> None:
        changed, t = self._slider("time, s", state.time, *TIME_RANGE, "%.1f")
        if changed:
            state.time = float(t)
        changed, state.paused = self._checkbox("pause (P)", state.paused)

    def _cameras(self, state: WalkState, renderer) -> None:
        imgui = self.imgui
        if not renderer.scene.cameras:
            imgui.text("the scene has no [[camera]]")
        for k, cam in enumerate(renderer.scene.cameras):
            if k % 3:
                imgui.same_line()
            if self._button(f"{cam.name}##camera"):
                state.camera = cam.name

    def _timing(self, history: TimingHistory, renderer) -> None:
        imgui = self.imgui
        names = [p.name for p in renderer.passes]
        # one scale for every pass (their graphs compare), the frame's own
        top = max((float(history.values(n).max()) for n in names if len(history.values(n))), default=1.0)
        for name in [*names, "frame"]:
            values = history.values(name)
            if not len(values):
                continue
            scale = float(values.max()) if name == "frame" else top
            imgui.plot_lines(f"##{name}", values, overlay_text=f"{name} {history.median(name):.2f} ms",
                             scale_min=0.0, scale_max=max(scale, 1e-3),
                             graph_size=imgui.ImVec2(PANEL_WIDTH - 34, GRAPH_HEIGHT))
            self._rect(f"graph {name}")
