"""Interactive walkthrough in a glfw window: WASD + mouse look, frame time on screen.

Keys: W/S forward/back, A/D left/right, Q/E down/up, Shift faster, -/= exposure down/up a half
stop, M next shading mode (viewer/shading.py MODES; named on screen and in the title), R the
reflection probes on / off (ad <-> ad+probes, issue #19; bakes with probes), L the sun
as its own layer on / off (issue #13; scenes with a sun; "+sun" after the mode name), K seam view
(lightmap UV seams painted: green stitched, orange creases); with dynamic occluders O toggles their
shadows, [ and ] narrow / widen the light cone by 2 degrees, P pauses their animation; F1 shows /
hides the panel (viewer/panel.py); Esc quits.
With the panel hidden (F1, or panel=False) the mouse is captured (cursor disabled) and its motion
turns the view; with the panel shown the cursor is free, and a drag with the left button outside
the panel turns the view.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import glfw
import numpy as np

from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Scene
from viewer.camera import FlyCamera, View, start_view
from viewer.context import create_window
from viewer.frame import Frame
from viewer.panel import Panel, TimingHistory, WalkState
from viewer.passes import TextOverlayPass
from viewer.renderer import Renderer
from viewer.shading import MODES, PROBE_MODE, check_mode, default_variant, probes_available, split_variant

DEFAULT_SIZE = (1280, 720)  # window, pixels
SPEED_PER_DIAGONAL = 0.25  # walking speed as a fraction of the scene box diagonal per second
MIN_SPEED = 1.0  # m/s
FAST_FACTOR = 4.0  # with Shift
READOUT_INTERVAL = 0.25  # seconds between updates of the on-screen and title frame time
SMOOTHING = 0.1  # exponential moving average weight of the newest frame time
EXPOSURE_STEP = math.sqrt(2.0)  # half a stop per key press
SCREENSHOT_DIR = Path("out/walk")  # the panel's screenshot button writes NAME_NNN.png + .exr here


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


def next_mode(mode: str) -> str:
    """The mode after `mode` in MODES, wrapping around (key M)."""
    return MODES[(MODES.index(check_mode(mode)) + 1) % len(MODES)]


def toggle_probes(renderer) -> bool:
    """Key R: ad+probes <-> ad (from any other mode: ad+probes), where the bake holds reflection
    probes -> whether anything changed."""
    if not probes_available(renderer.bake):
        return False
    renderer.set_mode("ad" if renderer.mode == PROBE_MODE else PROBE_MODE)
    return True


CONE_STEP_DEG = 2.0  # [ and ] change the light-cone half-angle by this much
CONE_RANGE_DEG = (0.0, 90.0)


def toggle_sun_layer(renderer) -> bool:
    """Key L: the sun as its own layer on / off, where the scene and its bake have one -> whether
    anything changed."""
    if not renderer.sun_available:
        return False
    renderer.set_sun_layer(not renderer.sun_layer)
    return True


def overlay_text(mode: str, timing: str, shadows: str = "") -> str:
    """On-screen readout: the mode name, the shadow settings, then the frame time (viewer/font.py
    draws all three)."""
    split_variant(mode)  # a MODES name, or one with "+sun"
    return "  ".join(t for t in (mode, shadows, timing) if t)


def shadow_text(renderer) -> str:
    """"shadows on  cone 12 deg" for a renderer with occluders, "" without (only characters the
    overlay font has: viewer/font.py)."""
    if not renderer.deferred:
        return ""
    cone = "scene cone" if renderer.cone_deg is None else f"cone {renderer.cone_deg:.0f} deg"
    return f"shadows {'on' if renderer.shadows else 'off'}  {cone}"


def step_cone(renderer, sign: int) -> None:
    """[ / ]: the light-cone half-angle down / up by CONE_STEP_DEG, from the scene's first value."""
    if renderer.cone_deg is None:
        renderer.cone_deg = float(renderer.scene.shadows.cone_deg)
    lo, hi = CONE_RANGE_DEG
    renderer.cone_deg = float(np.clip(renderer.cone_deg + sign * CONE_STEP_DEG, lo, hi))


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
    if not renderer.tonemap.raw:
        return write_shot(linear, png, exposure)
    exr = png.with_suffix(".exr")
    write_exr(exr, linear)
    write_png(png, (np.clip(linear, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8))
    return png, exr


def walk(scene: Scene, bake: Bake, frames: int | None = None, screenshot: str | Path | None = None,
         size: tuple[int, int] | None = DEFAULT_SIZE, camera: str | None = None, vsync: bool = False,
         mode: str | None = None, panel: bool = True, aa: str = "none",
         driver: Callable[[WalkFrame], None] | None = None) -> None:
    """Open a window and walk through the lit scene until Esc (or after `frames` frames).

    size: window (width, height), None = DEFAULT_SIZE. camera: start at this scene camera
    (default: the first). screenshot: PNG path for the last frame as shown (the window's
    framebuffer, read back before the buffer swap, the panel included). mode: the shading mode to
    start in, a viewer.shading.VARIANTS name (None: the scene's default_variant). panel: show the
    panel (F1 toggles it). aa: "none" or "fxaa" (viewer/passes/fxaa.py). driver: called after each
    frame is drawn with a WalkFrame (tests click the panel and read frames back through it).
    """
    from PIL import Image

    from viewer.bench import pass_timer
    from viewer.passes.panel import PanelPass

    size = DEFAULT_SIZE if size is None else size
    fly = FlyCamera.from_view(start_view(scene, camera))
    lo, hi = scene.bounds()
    speed = max(MIN_SPEED, SPEED_PER_DIAGONAL * float(np.linalg.norm(hi - lo)))
    window, ctx = create_window(size, f"dirlight - {scene.name}", vsync)
    renderer = ui = None
    try:
        base, on = split_variant(mode or default_variant(scene, bake))
        renderer = Renderer(ctx, scene, bake, mode=base, sun_layer=on)
        renderer.set_aa(aa)
        overlay = TextOverlayPass(ctx)
        ui, ui_pass = Panel(), PanelPass(ctx)
        renderer.display_passes += [overlay, ui_pass]
        state = WalkState(exposure=scene.exposure, show_panel=panel)
        history, timer = TimingHistory(), pass_timer(ctx)
        drag = {"look": False}  # a left-button drag that began outside the panel turns the view

        def capture() -> None:
            glfw.set_input_mode(window, glfw.CURSOR, glfw.CURSOR_NORMAL if state.show_panel else glfw.CURSOR_DISABLED)

        def on_key(win, key, scancode, action, mods) -> None:
            if action != glfw.PRESS:
                return
            if state.show_panel and ui.io.want_text_input:  # typing into a slider (ctrl+click)
                return
            if key == glfw.KEY_ESCAPE:
                glfw.set_window_should_close(win, True)
            elif key == glfw.KEY_F1:
                state.show_panel = not state.show_panel
                capture()
            elif key == glfw.KEY_MINUS:
                state.exposure /= EXPOSURE_STEP
            elif key == glfw.KEY_EQUAL:
                state.exposure *= EXPOSURE_STEP
            elif key == glfw.KEY_M:
                renderer.set_mode(next_mode(renderer.mode))
            elif key == glfw.KEY_R:
                toggle_probes(renderer)
            elif key == glfw.KEY_L:
                toggle_sun_layer(renderer)
            elif key == glfw.KEY_K:
                renderer.set_seam_view(not renderer.seam_view)
            elif key == glfw.KEY_O:
                renderer.set_shadows(not renderer.shadows)
            elif key == glfw.KEY_LEFT_BRACKET:
                step_cone(renderer, -1)
            elif key == glfw.KEY_RIGHT_BRACKET:
                step_cone(renderer, +1)
            elif key == glfw.KEY_P:
                state.paused = not state.paused

        def on_button(win, button, action, mods) -> None:
            ui.mouse_button(button, action == glfw.PRESS)
            if button == glfw.MOUSE_BUTTON_LEFT:
                drag["look"] = action == glfw.PRESS and not ui.wants_mouse

        glfw.set_key_callback(window, on_key)
        glfw.set_cursor_pos_callback(window, lambda win, x, y: ui.mouse_move(x, y))
        glfw.set_mouse_button_callback(window, on_button)
        glfw.set_scroll_callback(window, lambda win, dx, dy: ui.scroll(dx, dy))
        capture()
        if glfw.raw_mouse_motion_supported():
            glfw.set_input_mode(window, glfw.RAW_MOUSE_MOTION, True)
        glfw.poll_events()
        cursor = glfw.get_cursor_pos(window)  # after disabling: that mode change may move it
        clock, count, last = FrameClock(), 0, None
        while not glfw.window_should_close(window):
            glfw.poll_events()
            dt = clock.tick()
            if not state.paused:
                state.time += min(dt, 0.1)
            x, y = glfw.get_cursor_pos(window)
            if not state.show_panel or drag["look"]:
                fly.look(x - cursor[0], y - cursor[1])
            cursor = (x, y)
            forward, right, up, fast = _movement(window)
            fly.move(forward, right, up, speed * (FAST_FACTOR if fast else 1.0) * min(dt, 0.1))
            w, h = glfw.get_framebuffer_size(window)
            if w == 0 or h == 0:  # minimised: nothing to draw into
                continue
            ctx.screen.viewport = (0, 0, w, h)
            timing = clock.text()
            overlay.text = "" if state.show_panel else overlay_text(renderer.variant, timing, shadow_text(renderer))
            if timing:
                glfw.set_window_title(window, f"dirlight - {scene.name} - {renderer.variant} - {timing}")
            ui_pass.draw_data = None
            if state.show_panel:
                ui.new_frame(glfw.get_window_size(window), dt)
                ui.build(state, renderer, history)
                ui_pass.draw_data = ui.end_frame()
            if state.camera is not None:
                fly = FlyCamera.from_view(View.from_camera(scene.camera(state.camera)))
                state.camera = None
            frame = renderer.frame(fly.view(), (w, h), output=ctx.screen, exposure=state.exposure, time=state.time)
            t0 = time.perf_counter()
            renderer.render(frame, hook=timer if state.show_panel else None)
            if state.show_panel:
                ctx.finish()
                history.push(timer.collect(), (time.perf_counter() - t0) * 1000.0)
            count += 1
            if state.screenshot:
                state.screenshot = False
                try:
                    png, _ = save_screenshot(renderer, state.exposure, next_screenshot(SCREENSHOT_DIR, scene.name))
                    state.message = f"wrote {png} + .exr"
                except (DirlightError, OSError) as e:  # the walk goes on; the panel says why
                    state.message = f"screenshot failed: {e}"
            if driver is not None:
                driver(WalkFrame(count, renderer, ui, state, frame, window,
                                 lambda key: on_key(window, key, 0, glfw.PRESS, 0)))
            if frames is not None and count >= frames:
                if screenshot is not None:
                    last = renderer.read_output(frame)
                break
            glfw.swap_buffers(window)
        if last is not None:
            Image.fromarray(last).save(str(screenshot))
    finally:
        if renderer is not None:
            renderer.release()
        if ui is not None:
            ui.destroy()
        glfw.destroy_window(window)
        glfw.terminate()
