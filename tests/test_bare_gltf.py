"""A user's own glTF without a scene.toml: every command takes it (baker/gltfscene.py), and
`dirlight init` writes the scene.toml it stands for."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scenegen import add_directional_light, box, quad, write_scene

from baker.errors import DirlightError
from baker.gltfscene import DEFAULT_SUN_DIRECTION, TEXEL_BUDGET, framing_camera, texel_density, write_init
from baker.scene import load_scene
from dirlight.cli import main

REPO = Path(__file__).resolve().parent.parent
QUICK = ["--samples", "8", "--bounces", "0"]  # a bake of a few seconds
WALK_TIMEOUT = 180  # seconds (a bake, then the window, on llvmpipe)


def bare_glb(folder: Path, name: str = "thing") -> Path:
    """A floor and a red block as FOLDER/NAME.glb, with no scene.toml beside it."""
    write_scene(folder, {"floor": quad([0, 0, 0], [6, 6], 1, "floor"),
                         "block": box([0, 0.75, 0], [1.5, 1.5, 1.5], "block", (0.8, 0.2, 0.1))}, "")
    (folder / "scene.toml").unlink()
    return (folder / "scene.glb").rename(folder / f"{name}.glb")


def test_bare_glb_loads_with_defaults(tmp_path):
    glb = bare_glb(tmp_path)
    scene = load_scene(glb)
    assert scene.name == "thing" and scene.path == glb.resolve()
    want = np.asarray(DEFAULT_SUN_DIRECTION) / np.linalg.norm(DEFAULT_SUN_DIRECTION)
    np.testing.assert_allclose(scene.sun.direction, want, atol=1e-3)  # written with 4 digits
    assert scene.sky is not None and not scene.occluders
    assert [c.name for c in scene.cameras] == ["overview"]
    # the camera frames the bounds: every box corner inside its vertical and horizontal field of view
    cam = scene.cameras[0]
    lo, hi = scene.bounds()
    f = (cam.target - cam.position) / np.linalg.norm(cam.target - cam.position)
    for corner in np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])]):
        d = (corner - cam.position) / np.linalg.norm(corner - cam.position)
        assert math.degrees(math.acos(np.clip(d @ f, -1, 1))) < cam.fov_y_deg / 2
    assert scene.bake.texel_density == 8.0  # 49.5 m2 of surface: far below the budget


def test_directional_light_becomes_the_sun(tmp_path):
    glb = bare_glb(tmp_path)
    # a light turned -60 degrees about +X: its +Z axis goes to (0, sin 60, cos 60), so it shines along
    # -(that), down and towards -z, and the sun is up that axis
    a = math.radians(60.0)
    add_directional_light(glb, (math.sin(-a / 2), 0.0, 0.0, math.cos(a / 2)), intensity=2.5, color=(1.0, 0.8, 0.6))
    scene = load_scene(glb)
    np.testing.assert_allclose(scene.sun.direction, [0.0, math.sin(a), math.cos(a)], atol=1e-3)
    np.testing.assert_allclose(scene.sun.irradiance, [2.5, 2.0, 1.5], atol=1e-3)
    assert not scene.lights  # it is the sun, not a punctual light


def test_framing_and_density_helpers():
    pos, tgt = framing_camera(np.array([-1.0, 0, -1]), np.array([1.0, 2, 1]), fov_deg=50.0)
    np.testing.assert_allclose(tgt, [0, 1, 0])
    radius = math.sqrt(3.0)
    assert np.linalg.norm(pos - tgt) * math.sin(math.radians(25.0)) > radius  # the bounding sphere fits
    assert texel_density(10.0) == 8.0
    big = texel_density(1e6)  # 1 km2: the budget rules
    assert big <= 1.0 and 1e6 * big ** 2 <= TEXEL_BUDGET * 1.0001 and 1e6 * (big * 1.1) ** 2 > TEXEL_BUDGET


def test_init_writes_a_scene_toml_that_loads(tmp_path, capsys):
    glb = bare_glb(tmp_path)
    assert main(["init", str(glb)]) == 0
    toml = tmp_path / "thing.toml"
    text = toml.read_text()
    assert text.count("#") > 10 and 'geometry = "thing.glb"' in text  # commented
    a, b = load_scene(toml), load_scene(glb)
    assert a.name == b.name == "thing"  # the same bake folder, thing.bake
    np.testing.assert_array_equal(a.sun.direction, b.sun.direction)
    assert [c.name for c in a.cameras] == [c.name for c in b.cameras]
    np.testing.assert_array_equal(a.cameras[0].position, b.cameras[0].position)
    assert a.bake == b.bake
    # an existing one is kept without --force
    toml.write_text(text + "# my edit\n")
    assert main(["init", str(glb)]) == 2
    assert "exists; pass --force" in capsys.readouterr().err
    assert toml.read_text().endswith("# my edit\n")
    assert main(["init", str(glb), "--force"]) == 0 and toml.read_text() == text
    # elsewhere: the geometry path is made relative to the TOML's folder
    (tmp_path / "sub").mkdir()
    out = write_init(glb, tmp_path / "sub" / "scene.toml")
    assert 'geometry = "../thing.glb"' in out.read_text()
    assert load_scene(out).name == "sub"
    with pytest.raises(DirlightError, match="takes a .glb or .gltf"):
        write_init(toml)
    assert main(["init", str(tmp_path / "missing.glb")]) == 2


def test_shot_of_a_bare_glb(tmp_path):
    glb = bare_glb(tmp_path)
    png = tmp_path / "out" / "shot.png"
    (tmp_path / "out").mkdir()
    assert main(["shot", str(glb), "--out", str(png), "--size", "96x54", "--ssaa", "1", *QUICK]) == 0
    assert (tmp_path / "thing.bake").is_dir()  # beside the file
    img = np.asarray(Image.open(png)).astype(int)
    assert img.shape == (54, 96, 3) and png.with_suffix(".exr").is_file()
    # the framing camera looks at the block's middle: red in the image centre, sky grey at the top
    r, g, b = img[27, 48]
    assert r > g + 40 and r > b + 40
    assert abs(int(img[1, 1, 0]) - int(img[1, 1, 2])) < 60 and img[1, 1].mean() > 100


def test_walk_of_a_bare_glb(tmp_path, xvfb_display):
    glb = bare_glb(tmp_path)
    shot = tmp_path / "walk.png"
    env = dict(os.environ, DISPLAY=xvfb_display, PYTHONPATH=str(REPO))
    run = subprocess.run([sys.executable, "-m", "dirlight", "walk", str(glb), "--frames", "3", "--size", "320x200",
                          "--screenshot", str(shot), *QUICK], env=env, cwd=tmp_path, capture_output=True, text=True,
                         timeout=WALK_TIMEOUT)
    assert run.returncode == 0, run.stderr[-2000:]
    img = np.asarray(Image.open(shot).convert("RGB")).astype(int)
    assert img.shape == (200, 320, 3) and img.std() > 10
    assert (tmp_path / "thing.bake").is_dir()
