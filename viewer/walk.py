"""Interactive walkthrough in a glfw window: WASD + mouse look, frame time on screen.

Keys: W/S forward/back, A/D left/right, Q/E down/up, Shift faster, -/= exposure down/up a half
stop, M next base representation (baker/variant.py; the variant is named on screen and in the
title), R the reflection probes on / off (bakes with probes), L the sun as its own layer on / off
(scenes with a sun), K seam view (lightmap UV seams painted: green stitched, orange creases); with
dynamic occluders O toggles their shadows, [ and ] narrow / widen the light cone by 2 degrees, P
pauses their animation; F1 shows / hides the panel (viewer/panel.py; the [panel] extra); Esc quits.
With the panel hidden (F1, or panel=False) the mouse is captured (cursor disabled) and its motion
turns the view; with the panel shown the cursor is free, and a drag with the left button outside
the panel turns the view. Every key changes the frame's options (viewer/options.py), as the
panel's widgets do.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import glfw
import numpy as np

from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Scene
from baker.variant import Base, Variant
from viewer.camera import FlyCamera, View, start_view
from viewer.context import create_window
from viewer.frame import Frame
from viewer.options import FrameOptions
from viewer.panel import Panel, TimingHistory, WalkState
from viewer.renderer import Renderer

DEFAULT_SIZE = (1280, 720)  # window, pixels
SPEED_PER_DIAGONAL = 0.25  # walking speed as a fraction of the scene box diagonal per second
MIN_SPEED = 1.0  # m/s
FAST_FACTOR = 4.0  # with Shift
READOUT_INTERVAL = 0.25  # seconds between updates of the on-screen and title frame time
SMOOTHING = 0.1  # exponential moving average weight of the newest frame time
EXPOSURE_STEP = math.sqrt(2.0)  # half a stop per key press
SCREENSHOT_DIR = Path("out/walk")  # the panel's screenshot button writes NAME_NNN.png + .exr here
NO_PANEL = "no panel: pip install 'dirlight[panel]'"  # the title's note when imgui-bundle is missing


def panel_installed() -> bool:
    """Whether the panel's library (imgui-bundle, the [panel] extra) can be imported."""
    from baker.extras import installed

    return installed("panel")


class FrameClock:
    """Frame-to-frame CPU time, smoothed, with a readout that changes at a readable rate."""

    def __init__(self) -> None:
        self.last = time.perf_counter()
        self.mean_ms: float | None = None
        self.shown_ms: float | None = None
        self.shown_at = -math.inf

    def tick(self) -> float:
        """-> seconds since the previous tick."""
        now = time.perf_counter()
        dt, self.last = now - self.last, now
        ms = dt * 1000.0
        self.mean_ms = ms if self.mean_ms is None else (1 - SMOOTHING) * self.mean_ms + SMOOTHING * ms
        if now - self.shown_at >= READOUT_INTERVAL:
            self.shown_ms, self.shown_at = self.mean_ms, now
        return dt

    def text(self) -> str:
        """'12.34 ms  81 fps' (only characters the overlay font has)."""
        if self.shown_ms is None:
            return ""
        return f"{self.shown_ms:.2f} ms  {1000.0 / max(self.shown_ms, 1e-6):.0f} fps"


def next_base(variant: Variant) -> Variant:
    """The variant on the base after its own (key M), wrapping around; its layers kept where the
    new base takes them."""
    bases = list(Base)
    return variant.with_base(bases[(bases.index(variant.base) + 1) % len(bases)])


def toggle_probes(renderer) -> bool:
    """Key R: the reflection probes on / off (on moves to the ad pair), where the bake holds
    them -> whether anything changed."""
    if not renderer.probes_available:
        return False
    v = renderer.variant
    renderer.update(variant=v.with_probes(False) if v.probes else v.with_base(Base.AD).with_probes(True))
    return True


CONE_STEP_DEG = 2.0  # [ and ] change the light-cone half-angle by this much
CONE_RANGE_DEG = (0.0, 90.0)


def toggle_sun_layer(renderer) -> bool:
    """Key L: the sun as its own layer on / off, where the scene and its bake have one -> whether
    anything changed."""
    if not renderer.sun_available:
        return False
    renderer.update(variant=renderer.variant.with_sun(not renderer.variant.sun))
    return True


def overlay_text(variant: Variant, timing: str, shadows: str = "") -> str:
    """On-screen readout: the variant, the shadow settings, then the frame time (viewer/font.py
    draws all three)."""
    return "  ".join(t for t in (str(variant), shadows, timing) if t)


def shadow_text(renderer) -> str:
    """"shadows on  cone 12 deg" for a renderer with occluders, "" without (only characters the
    overlay font has: viewer/font.py)."""
    if not renderer.deferred:
        return ""
    s = renderer.options.shadows
    cone = "scene cone" if s.cone_deg is None else f"cone {s.cone_deg:.0f} deg"
    return f"shadows {'on' if s.enabled else 'off'}  {cone}"


def step_cone(renderer, sign: int) -> None:
    """[ / ]: the light-cone half-angle down / up by CONE_STEP_DEG, from the scene's first value."""
    s = renderer.options.shadows
    cone = float(renderer.scene.shadows.cone_deg) if s.cone_deg is None else s.cone_deg
    lo, hi = CONE_RANGE_DEG
    renderer.configure(renderer.options.with_shadows(cone_deg=float(np.clip(cone + sign * CONE_STEP_DEG, lo, hi))))


def _movement(window) -> tuple[float, float, float, bool]:
    def down(*keys: int) -> bool:
        return any(glfw.get_key(window, k) == glfw.PRESS for k in keys)

    forward = float(down(glfw.KEY_W)) - float(down(glfw.KEY_S))
    right = float(down(glfw.KEY_D)) - float(down(glfw.KEY_A))
    up = float(down(glfw.KEY_E)) - float(down(glfw.KEY_Q))
    return forward, right, up, down(glfw.KEY_LEFT_SHIFT, glfw.KEY_RIGHT_SHIFT)


@dataclass
class WalkFrame:
    """What a walk driver (tests) sees after each frame is drawn, before the buffer swap."""

    count: int  # frames drawn so far, this one included
    renderer: Renderer
    panel: Panel | None
    state: WalkState
    frame: Frame
    window: object  # the glfw window
    press: Callable[[int], None]  # glfw key -> the same handler a key press reaches (from the next frame on)

    def read(self) -> np.ndarray:
        """The window's framebuffer as shown -> (h, w, 3) uint8, row 0 = top."""
        return self.renderer.read_output(self.frame)


def next_screenshot(folder: Path, name: str) -> Path:
    """folder/NAME_NNN.png with the first NNN whose PNG does not exist."""
    k = 0
    while (folder / f"{name}_{k:03d}.png").exists():
        k += 1
    return folder / f"{name}_{k:03d}.png"


def save_screenshot(renderer: Renderer, exposure: float, png: Path) -> tuple[Path, Path]:
    """The frame's linear radiance as EXR and its tonemap as PNG (viewer.shot.write_shot; a debug
    view's display colours are written as they are) -> (png, exr)."""
    from viewer.imageio import write_exr, write_png
    from viewer.shot import write_shot

    linear = renderer.read_radiance()
    png.parent.mkdir(parents=True, exist_ok=True)
    if not renderer.raw:
        return write_shot(linear, png, exposure)
    exr = png.with_suffix(".exr")
    write_exr(exr, linear)
    write_png(png, (np.clip(linear, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8))
    return png, exr


def walk(scene: Scene, bake: Bake, frames: int | None = None, screenshot: str | Path | None = None,
         size: tuple[int, int] | None = DEFAULT_SIZE, camera: str | None = None, vsync: bool = False,
         options: FrameOptions | None = None, panel: bool = True,
         driver: Callable[[WalkFrame], None] | None = None) -> None:
    """Open a window and walk through the lit scene until Esc (or after `frames` frames).

    size: window (width, height), None = DEFAULT_SIZE. camera: start at this scene camera
    (default: the first). screenshot: PNG path for the last frame as shown (the window's
    framebuffer, read back before the buffer swap, the panel included). options: the frame's to
    start with (default: the scene's). panel: show the panel (F1 toggles it; without imgui-bundle
    there is none). driver: called after each frame is drawn with a WalkFrame (tests click the
    panel and read frames back through it).
    """
    size = DEFAULT_SIZE if size is None else size
    window, ctx = create_window(size, f"dirlight - {scene.name}", vsync)
    session = None
    try:
        session = Walk(window, ctx, scene, bake, options, panel, camera)
        session.run(frames, screenshot, driver)
    finally:
        if session is not None:
            session.release()
        glfw.destroy_window(window)
        glfw.terminate()


class Walk:
    """One walk: the window's input, the fly camera, the renderer and the panel, frame by frame."""

    def __init__(self, window, ctx, scene: Scene, bake: Bake, options: FrameOptions | None, panel: bool,
                 camera: str | None) -> None:
        from viewer.bench import pass_timer

        self.window, self.ctx, self.scene = window, ctx, scene
        self.fly = FlyCamera.from_view(start_view(scene, camera))
        lo, hi = scene.bounds()
        self.speed = max(MIN_SPEED, SPEED_PER_DIAGONAL * float(np.linalg.norm(hi - lo)))
        options = FrameOptions.for_scene(scene) if options is None else options
        installed = panel_installed()
        self.renderer = Renderer(ctx, scene, bake, replace(options, overlay=True, panel=installed))
        self.ui = Panel() if installed else None
        self.state = WalkState(exposure=scene.exposure, show_panel=panel and self.ui is not None)
        self.history, self.timer = TimingHistory(), pass_timer(ctx)
        self.drag = {"look": False}  # a left-button drag that began outside the panel turns the view
        glfw.set_key_callback(window, self.on_key)
        glfw.set_cursor_pos_callback(window, lambda win, x, y: self.ui and self.ui.mouse_move(x, y))
        glfw.set_mouse_button_callback(window, self.on_button)
        glfw.set_scroll_callback(window, lambda win, dx, dy: self.ui and self.ui.scroll(dx, dy))
        self.capture()
        if glfw.raw_mouse_motion_supported():
            glfw.set_input_mode(window, glfw.RAW_MOUSE_MOTION, True)
        glfw.poll_events()
        self.cursor = glfw.get_cursor_pos(window)  # after disabling: that mode change may move it
        self.clock = FrameClock()

    def capture(self) -> None:
        mode = glfw.CURSOR_NORMAL if self.state.show_panel else glfw.CURSOR_DISABLED
        glfw.set_input_mode(self.window, glfw.CURSOR, mode)

    def on_key(self, win, key, scancode, action, mods) -> None:
        if action != glfw.PRESS:
            return
        r, state = self.renderer, self.state
        if state.show_panel and self.ui.io.want_text_input:  # typing into a slider (ctrl+click)
            return
        actions = {
            glfw.KEY_ESCAPE: lambda: glfw.set_window_should_close(win, True),
            glfw.KEY_F1: self.toggle_panel,
            glfw.KEY_MINUS: lambda: setattr(state, "exposure", state.exposure / EXPOSURE_STEP),
            glfw.KEY_EQUAL: lambda: setattr(state, "exposure", state.exposure * EXPOSURE_STEP),
            glfw.KEY_M: lambda: r.update(variant=next_base(r.variant)),
            glfw.KEY_R: lambda: toggle_probes(r),
            glfw.KEY_L: lambda: toggle_sun_layer(r),
            glfw.KEY_K: lambda: r.update(seams=not r.options.seams),
            glfw.KEY_O: lambda: r.deferred and r.configure(r.options.with_shadows(enabled=not r.options.shadows.enabled)),
            glfw.KEY_LEFT_BRACKET: lambda: r.deferred and step_cone(r, -1),
            glfw.KEY_RIGHT_BRACKET: lambda: r.deferred and step_cone(r, +1),
            glfw.KEY_P: lambda: setattr(state, "paused", not state.paused),
        }
        if key in actions:
            actions[key]()

    def toggle_panel(self) -> None:
        if self.ui is not None:
            self.state.show_panel = not self.state.show_panel
            self.capture()

    def on_button(self, win, button, action, mods) -> None:
        if self.ui is not None:
            self.ui.mouse_button(button, action == glfw.PRESS)
        if button == glfw.MOUSE_BUTTON_LEFT:
            self.drag["look"] = action == glfw.PRESS and not (self.ui is not None and self.ui.wants_mouse)

    def step(self) -> tuple[float, tuple[int, int]] | None:
        """Input and motion for one frame -> (dt, framebuffer size), None when minimised."""
        glfw.poll_events()
        dt, state = self.clock.tick(), self.state
        if not state.paused:
            state.time += min(dt, 0.1)
        x, y = glfw.get_cursor_pos(self.window)
        if not state.show_panel or self.drag["look"]:
            self.fly.look(x - self.cursor[0], y - self.cursor[1])
        self.cursor = (x, y)
        forward, right, up, fast = _movement(self.window)
        self.fly.move(forward, right, up, self.speed * (FAST_FACTOR if fast else 1.0) * min(dt, 0.1))
        w, h = glfw.get_framebuffer_size(self.window)
        return None if w == 0 or h == 0 else (dt, (w, h))

    def draw(self, dt: float, size: tuple[int, int]) -> Frame:
        """The display additions (title, overlay, panel), then the frame, timed when the panel shows."""
        r, state = self.renderer, self.state
        self.ctx.screen.viewport = (0, 0, *size)
        timing = self.clock.text()
        r.set_overlay("" if state.show_panel else overlay_text(r.variant, timing, shadow_text(r)))
        if timing:
            note = "" if self.ui is not None else f" - {NO_PANEL}"
            glfw.set_window_title(self.window, f"dirlight - {self.scene.name} - {r.variant} - {timing}{note}")
        if self.ui is not None:
            r.set_panel(None)
        if state.show_panel:
            self.ui.new_frame(glfw.get_window_size(self.window), dt)
            self.ui.build(state, r, self.history)
            r.set_panel(self.ui.end_frame())
        if state.camera is not None:
            self.fly = FlyCamera.from_view(View.from_camera(self.scene.camera(state.camera)))
            state.camera = None
        frame = r.frame(self.fly.view(), size, output=self.ctx.screen, exposure=state.exposure, time=state.time)
        t0 = time.perf_counter()
        r.render(frame, hook=self.timer if state.show_panel else None)
        if state.show_panel:
            self.ctx.finish()
            self.history.push(self.timer.collect(), (time.perf_counter() - t0) * 1000.0)
        return frame

    def screenshot(self) -> None:
        """The panel's button: PNG + EXR of the frame just drawn; the walk goes on if it fails."""
        self.state.screenshot = False
        try:
            png, _ = save_screenshot(self.renderer, self.state.exposure, next_screenshot(SCREENSHOT_DIR, self.scene.name))
            self.state.message = f"wrote {png} + .exr"
        except (DirlightError, OSError) as e:
            self.state.message = f"screenshot failed: {e}"

    def run(self, frames: int | None, screenshot: str | Path | None, driver) -> None:
        """Frames until the window closes (or `frames` are drawn); the last one to `screenshot`."""
        from PIL import Image

        count = 0
        while not glfw.window_should_close(self.window):
            stepped = self.step()
            if stepped is None:  # minimised: nothing to draw into
                continue
            frame = self.draw(*stepped)
            count += 1
            if self.state.screenshot:
                self.screenshot()
            if driver is not None:
                driver(WalkFrame(count, self.renderer, self.ui, self.state, frame, self.window,
                                 lambda key: self.on_key(self.window, key, 0, glfw.PRESS, 0)))
            if frames is not None and count >= frames:
                if screenshot is not None:
                    Image.fromarray(self.renderer.read_output(frame)).save(str(screenshot))
                break
            glfw.swap_buffers(self.window)

    def release(self) -> None:
        self.renderer.release()
        if self.ui is not None:
            self.ui.destroy()
