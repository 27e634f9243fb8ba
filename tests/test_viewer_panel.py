"""walk's panel under Xvfb, driven through its UI layer (ImGui's own input queue), and what it
switches: the debug views, FXAA and bench's display arms, headless."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import demo_scene
from PIL import Image
from scenegen import _join_glb, _split_glb, quad, write_scene

from baker.bakefolder import default_folder, read_bake
from baker.errors import DirlightError
from baker.variant import Base, Variant
from viewer.camera import View
from viewer.options import FrameOptions
from viewer.panel import PANEL_MARGIN, PANEL_WIDTH
from viewer.renderer import LINEAR, Renderer

REPO = Path(__file__).resolve().parent.parent
SIZE = (640, 400)  # the walk window in these tests
PANEL_COLUMNS = PANEL_MARGIN + PANEL_WIDTH + 2  # the panel covers x < this (ImGui units = pixels here)
GLOSSY_ROUGHNESS = 0.3
OVERLAY_ROWS = 40  # walk's one-line text readout (drawn when the panel is hidden) lies above this
WALK_TIMEOUT = 240  # seconds for a walk subprocess (llvmpipe, 2 cores)
# the window against the same frame headless, outside the panel (test_viewer_walk's tolerance)
MEAN_TOL, NEAR_TOL, NEAR_SHARE = 0.5, 2, 0.99
SCENE_TOML = """
[sun]
direction = [0.2, 0.6, -0.75]
irradiance = [1.5, 1.5, 1.5]
[sky]
radiance = [0.3, 0.35, 0.45]
[bake]
texel_density = 4.0
samples = 16
bounces = 0
[shadows]
cone_deg = 10.0
influence = 2.0
[[occluder]]
kind = "sphere"
center = [1.2, 0.6, 0.0]
radius = 0.5
[[camera]]
name = "side"
position = [-1.8, 3.6, 3.6]
target = [-0.1, 0.0, 0.6]
fov_y_deg = 60.0
"""


@pytest.fixture(scope="module")
def sphere_scene(tmp_path_factory):
    """A floor with a static sphere occluder over it, baked quickly -> scene.toml path."""
    from baker.bake import bake, resolve_config
    from baker.scene import load_scene

    folder = tmp_path_factory.mktemp("panel")
    path = write_scene(folder, {"floor": quad([0, 0, 0], [8, 8], 1, "floor", (0.35, 0.35, 0.35))}, SCENE_TOML)
    doc, rest = _split_glb((folder / "scene.glb").read_bytes())
    for m in doc["materials"]:  # glossy: the modes differ in the sun's highlight (flat has none)
        m["pbrMetallicRoughness"]["roughnessFactor"] = GLOSSY_ROUGHNESS
    (folder / "scene.glb").write_bytes(_join_glb(doc, rest))
    scene = load_scene(path)
    bake(scene, resolve_config(scene, workers=1), log=lambda m: None)
    return path


def _run(args: list[str], display: str, cwd: Path) -> subprocess.CompletedProcess:
    env = dict(os.environ, DISPLAY=display, PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True, text=True, timeout=WALK_TIMEOUT)
    assert run.returncode == 0, run.stderr[-3000:]
    return run


DRIVER = """
import json, sys
import numpy as np
from baker.bakefolder import default_folder, read_bake
from baker.scene import load_scene
from baker.variant import Variant
from viewer.options import FrameOptions
from viewer.walk import walk

scene = load_scene(sys.argv[1])
frames, log = {}, []

def driver(wf):
    # frame 2: read, click the cone slider near its right end; frame 6: read, click "flat"; frame 10:
    # read, click the screenshot button; frame 14: read
    if wf.count in (2, 6, 10, 14):
        frames[f"f{wf.count}"] = wf.read()
        log.append({"count": wf.count, "mode": str(wf.renderer.variant.with_sun(False)),
                    "cone": wf.renderer.options.shadows.cone_deg})
    if wf.count == 2:
        wf.panel.click("cone, deg ([ ])", fx=0.9)
    if wf.count == 6:
        wf.panel.click("flat")
    if wf.count == 10:
        wf.panel.click("screenshot (PNG + EXR)")

walk(scene, read_bake(default_folder(scene.path)), frames=14, size=(640, 400), driver=driver,
     options=FrameOptions.for_scene(scene, Variant.parse("ad")))  # mode "ad": the talk's pair, no sun layer
np.savez(sys.argv[2], **frames)
print(json.dumps(log))
"""


def test_panel_clicks_change_the_mode_and_the_cone(xvfb_display, sphere_scene, tmp_path, ctx):
    from baker.scene import load_scene

    (tmp_path / "driver.py").write_text(DRIVER)
    run = _run([str(tmp_path / "driver.py"), str(sphere_scene), str(tmp_path / "frames.npz")], xvfb_display, tmp_path)
    log = json.loads(run.stdout.strip().splitlines()[-1])
    frames = np.load(tmp_path / "frames.npz")
    assert [e["mode"] for e in log] == ["ad", "ad", "flat", "flat"]
    cone = log[1]["cone"]
    assert log[0]["cone"] is None and log[2]["cone"] == cone
    assert 70.0 < cone < 90.0, cone  # 0.9 of the slider's frame, 0..90 degrees, less the grab's half width

    scene = load_scene(sphere_scene)
    bake = read_bake(default_folder(scene.path))
    r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, Variant.parse("ad")))  # walk's mode "ad": the talk's pair
    try:
        want = {}
        for key, mode, c in (("f2", "ad", None), ("f6", "ad", cone), ("f10", "flat", cone)):
            r.update(variant=r.variant.with_base(Base(mode)))
            r.configure(r.options.with_shadows(cone_deg=c))
            frame = r.frame(View.from_camera(scene.cameras[0]), SIZE)
            r.render(frame)
            want[key] = r.read_output(frame).astype(int)[:, PANEL_COLUMNS:]
    finally:
        r.release()
    got = {k: frames[k].astype(int)[:, PANEL_COLUMNS:] for k in want}
    for k in want:  # each window frame is the headless frame of what the panel set
        diff = np.abs(got[k] - want[k])
        assert diff.mean() < MEAN_TOL and (diff <= NEAR_TOL).mean() > NEAR_SHARE, f"{k}: mean diff {diff.mean():.2f}"
    # the screenshot button: out/walk/NAME_000.png + .exr, as shot writes them (PNG = tonemap(EXR)),
    # the frame without the panel
    from test_viewer_shot import read_exr_rgb

    from viewer.tonemap import tonemap

    pngs = sorted((tmp_path / "out" / "walk").glob("*.png"))
    assert [p.name for p in pngs] == [f"{scene.name}_000.png"]
    linear = read_exr_rgb(pngs[0].with_suffix(".exr"))
    shot = np.asarray(Image.open(pngs[0])).astype(int)
    assert shot.shape == (SIZE[1], SIZE[0], 3) and np.array_equal(shot, tonemap(linear, scene.exposure).astype(int))
    diff = np.abs(shot[:, PANEL_COLUMNS:] - frames["f14"].astype(int)[:, PANEL_COLUMNS:])
    assert diff.mean() < MEAN_TOL and (diff <= NEAR_TOL).mean() > NEAR_SHARE
    assert np.abs(shot[60:300, 20:300] - frames["f14"].astype(int)[60:300, 20:300]).mean() > 10  # no panel in it
    # each click changed the frame, by far more than the window's own noise: the wider cone washes the
    # sphere's directional shadow out (2% of these pixels), flat loses the sun's highlight (7%)
    assert (np.abs(got["f2"] - got["f6"]).max(-1) > 8).mean() > 0.01
    assert (np.abs(got["f6"] - got["f10"]).max(-1) > 8).mean() > 0.03


KEYS_DRIVER = """
import json, sys
import glfw
from baker.bakefolder import default_folder, read_bake
from baker.scene import load_scene
from baker.variant import Variant
from viewer.options import FrameOptions
from viewer.walk import walk

scene = load_scene(sys.argv[1])
log = []
keys = {2: glfw.KEY_F1, 4: glfw.KEY_M, 5: glfw.KEY_O, 6: glfw.KEY_RIGHT_BRACKET, 7: glfw.KEY_P, 8: glfw.KEY_EQUAL,
        9: glfw.KEY_F1}

def driver(wf):
    log.append({"count": wf.count, "panel": wf.state.show_panel, "drawn": wf.panel is not None and
                any(p.name == "panel" and p.draw_data is not None for p in wf.renderer.passes),
                "cursor": glfw.get_input_mode(wf.window, glfw.CURSOR) == glfw.CURSOR_DISABLED,
                "mode": str(wf.renderer.variant.with_sun(False)),
                "shadows": wf.renderer.deferred and wf.renderer.options.shadows.enabled,
                "cone": wf.renderer.options.shadows.cone_deg,
                "paused": wf.state.paused, "exposure": wf.state.exposure})
    if wf.count in keys:
        wf.press(keys[wf.count])

walk(scene, read_bake(default_folder(scene.path)), frames=10, size=(640, 400), driver=driver,
     options=FrameOptions.for_scene(scene, Variant.parse("ad")))
print(json.dumps(log))
"""


def test_keys_still_work_with_the_panel_and_f1_toggles_it(xvfb_display, sphere_scene, tmp_path):
    """Each key through walk's own key handler: F1 hides the panel (and captures the mouse), the
    old keys do what they did, F1 shows it again."""
    (tmp_path / "keys.py").write_text(KEYS_DRIVER)
    run = _run([str(tmp_path / "keys.py"), str(sphere_scene)], xvfb_display, tmp_path)
    log = {e["count"]: e for e in json.loads(run.stdout.strip().splitlines()[-1])}
    assert log[2]["panel"] and log[2]["drawn"] and not log[2]["cursor"]
    assert not log[3]["panel"] and not log[3]["drawn"] and log[3]["cursor"]  # F1: hidden, the mouse captured
    assert log[4]["mode"] == "ad" and log[5]["mode"] == "ad-unfiltered"  # M: the next mode
    assert log[5]["shadows"] and not log[6]["shadows"]  # O
    assert log[6]["cone"] is None and log[7]["cone"] == pytest.approx(12.0)  # ]: the scene's 10 + 2 degrees
    assert not log[7]["paused"] and log[8]["paused"]  # P
    assert log[9]["exposure"] == pytest.approx(log[8]["exposure"] * 2 ** 0.5)  # =: half a stop up
    assert log[10]["panel"] and log[10]["drawn"] and not log[10]["cursor"]  # F1 again


def test_walk_screenshot_draws_the_panel_and_no_panel_does_not(xvfb_display, sphere_scene, tmp_path):
    shots = {}
    for name, extra in (("panel", []), ("bare", ["--no-panel"])):
        shots[name] = tmp_path / f"{name}.png"
        _run(["-m", "dirlight", "walk", str(sphere_scene), "--frames", "4", "--size", f"{SIZE[0]}x{SIZE[1]}",
              "--screenshot", str(shots[name]), *extra], xvfb_display, tmp_path)
    a, b = (np.asarray(Image.open(shots[k]).convert("RGB")).astype(int) for k in ("panel", "bare"))
    region = np.abs(a - b)[PANEL_MARGIN:-PANEL_MARGIN, PANEL_MARGIN:PANEL_COLUMNS - 2]
    outside = np.abs(a - b)[OVERLAY_ROWS:, PANEL_COLUMNS:]  # the hidden panel's text readout runs wider
    assert (region.max(-1) > 24).mean() > 0.5, "the panel is not drawn in its region"
    assert outside.mean() < MEAN_TOL and (outside <= NEAR_TOL).mean() > NEAR_SHARE  # the same frame around it
    # ImGui's window background (dark grey, alpha 0.8) darkens the panel's region
    assert a[60:300, 20:300].mean() < b[60:300, 20:300].mean()


def test_debug_parts_add_up_to_the_frame(ctx):
    """ambient alone + directional alone = the lit frame (the demo scene without its emission), on both paths;
    the texel checker shows two greys; the visibility view needs the deferred path."""
    import dataclasses

    scene, bake = demo_scene()
    scene.materials = [dataclasses.replace(m, emission=np.zeros(3)) for m in scene.materials]  # the views share it
    view = View.from_camera(scene.cameras[0])
    for shadows in (False, True):
        r = Renderer(ctx, scene, bake, FrameOptions.for_scene(scene, deferred=shadows))
        try:
            parts = {}
            for name in ("off", "ambient", "directional"):
                r.update(debug_view=name)
                frame = r.frame(view, (64, 48))
                r.render(frame, outputs=LINEAR)
                parts[name] = r.read_radiance()
            depth = np.frombuffer(r.targets.depth.read(), np.float32).reshape(48, 64)[::-1]
            surface = depth < 1.0  # the sky is drawn in every view
            assert surface.mean() > 0.3
            np.testing.assert_allclose((parts["ambient"] + parts["directional"])[surface], parts["off"][surface],
                                       rtol=2e-3, atol=1e-5)
            assert parts["ambient"].mean() > 0.05 * parts["off"].mean() and parts["directional"].mean() > 0
            r.update(debug_view="texels")
            frame = r.frame(view, (64, 48))
            r.render(frame)
            shown = r.read_output(frame)
            greys = {tuple(p) for p in shown.reshape(-1, 3)}
            assert (217, 217, 217) in greys and (64, 64, 64) in greys  # 0.85 and 0.25 as they are (raw)
            if shadows:
                r.update(debug_view="visibility")
                frame = r.frame(view, (64, 48))
                r.render(frame)
                assert (r.read_output(frame) == 255).all(-1)[surface].all()  # no occluder: white on every surface
            else:
                with pytest.raises(DirlightError, match="needs the deferred path"):
                    r.update(debug_view="visibility")
            r.update(debug_view="off")
            assert not r.part("tonemap").raw
        finally:
            r.release()


def test_fxaa_keeps_flat_areas_and_softens_an_edge(ctx):
    from viewer.context import release_framebuffer
    from viewer.frame import Frame, Targets
    from viewer.passes.fxaa import FxaaPass

    w, h = 32, 32
    y, x = np.mgrid[0:h, 0:w]
    image = np.where(x > y + 0.5, 230, 20).astype(np.uint8)  # a hard diagonal edge
    rgba = np.dstack([image, image, image, np.full_like(image, 255)])
    targets = Targets(ctx)
    targets.ensure((w, h))
    targets.ldr.write(rgba.tobytes())
    rb = ctx.renderbuffer((w, h), 4)
    out = ctx.framebuffer([rb])
    fx = FxaaPass(ctx)
    try:
        fx.render(Frame(view=None, size=(w, h), near=0.1, far=10.0, exposure=1.0, targets=targets, output=out))
        got = np.frombuffer(out.read(components=3), np.uint8).reshape(h, w, 3)[..., 0].astype(int)
    finally:
        fx.release()
        release_framebuffer(out)  # bound: moderngl would re-bind a deleted one
        rb.release()
        targets.release()
    far = np.abs(x - y) > 3  # well away from the edge: unchanged
    assert np.array_equal(got[far], image[far].astype(int))
    edge = np.abs(x - y) <= 1
    assert ((got[edge] > 30) & (got[edge] < 220)).mean() > 0.5  # intermediate values along the edge
    assert abs(got.mean() - image.mean()) < 2.0


def test_bench_display_arms(ctx):
    from viewer.bench import bench_display, format_display_report

    scene, bake = demo_scene()
    report = bench_display(scene, bake, ["panel", "fxaa"], frames=2, size=(160, 120), ctx=ctx, warmup=1)
    assert list(report["arms"]) == ["plain", "panel", "fxaa"] and report["arms"]["plain"]["ratio"] == 1.0
    assert "panel" in report["arms"]["panel"]["passes"] and "panel" not in report["arms"]["plain"]["passes"]
    assert report["arms"]["panel"]["passes"]["panel_layout"]["median_ms"] > 0  # the CPU layout, timed
    assert "fxaa" in report["arms"]["fxaa"]["passes"] and "fxaa" not in report["arms"]["panel"]["passes"]
    assert all(len(a["passes"]["tonemap"]) for a in report["arms"].values())
    text = format_display_report(report)
    assert "goal: the panel under 5% of the frame" in text


def test_prop_box_lines_and_pass(ctx):
    """box_lines: 12 edges of the box, placed by the matrix; PropBoxPass draws them in BOX_COLOUR
    where they are in front of the scene."""
    from baker.props import PropVolume
    from viewer.passes.debug import BOX_COLOUR, PropBoxPass, box_lines
    from viewer.passes.props import PropPlacement

    lo, hi = np.array([-1.0, 0.0, -0.5]), np.array([1.0, 2.0, 0.5])
    m = np.eye(4)
    m[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]  # 90 degrees about +y
    m[:3, 3] = [3.0, 0.0, 0.0]
    lines = box_lines(lo, hi, m).astype(np.float64).reshape(12, 2, 3)
    lengths = sorted(np.round(np.linalg.norm(lines[:, 1] - lines[:, 0], axis=1), 6))
    assert lengths == [1.0] * 4 + [2.0] * 8  # 4 edges along x (2 m), 4 along y (2 m), 4 along z (1 m)
    corners = np.unique(np.round(lines.reshape(-1, 3), 6), axis=0)
    assert len(corners) == 8
    np.testing.assert_allclose(corners.min(0), [2.5, 0.0, -1.0], atol=1e-6)
    np.testing.assert_allclose(corners.max(0), [3.5, 2.0, 1.0], atol=1e-6)

    scene, bake = demo_scene()
    vol = PropVolume(owner=0, origin=np.zeros(3), spacing=0.5, cone=np.zeros((2, 2, 2, 4), np.float32),
                     inside=np.zeros((2, 2, 2), bool), box=np.array([[-0.4, 0.2, -0.4], [0.4, 1.0, 0.4]]), margin=0.1)
    r = Renderer(ctx, scene, bake)
    boxes = PropBoxPass(ctx, [vol])
    try:
        frame = r.frame(View.from_camera(scene.cameras[0]), (96, 72))
        r.render(frame, outputs=LINEAR)
        before = r.read_radiance()
        boxes.placements = [PropPlacement(owner=0, matrix=np.eye(4), cone_rad=0.1)]
        boxes.render(frame)
        after = r.read_radiance()
    finally:
        boxes.release()
        r.release()
    drawn = np.all(np.isclose(after, BOX_COLOUR, atol=1e-4), -1)
    assert drawn.sum() > 50 and np.array_equal(after[~drawn], before[~drawn])  # lines, and nothing else
