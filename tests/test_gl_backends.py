"""The headless GL backends (viewer/context.py): EGL and OSMesa render the same images, `auto`
falls back from a broken EGL to OSMesa with one note line, both broken is one error line and exit
2, and the flags are checked. Each case runs `python -m dirlight` in a subprocess: a process has
one headless context, and the backend is chosen before it exists."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from baker.bake import bake, resolve_config
from baker.scene import load_scene

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).parent))
from scenegen import box, quad, write_scene  # noqa: E402

BOGUS_EGL = {"GLCONTEXT_LINUX_LIBEGL": "/nonexistent/libEGL.so.1"}  # glcontext's EGL library override
BOGUS_OSMESA = {"DIRLIGHT_OSMESA_LIBRARY": "/nonexistent/libOSMesa.so.8"}
# EGL and OSMesa both come from Mesa's llvmpipe here: measured identical (max |difference| 0); the
# bound allows another driver build's float rounding in the shading, 1e-4 of the image's maximum
TOLERANCE = 1e-4


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory) -> Path:
    """A sunlit floor and a block (a sun layer, shadows, normal-less flat shading), baked once."""
    folder = tmp_path_factory.mktemp("gl")
    path = write_scene(folder, {"floor": quad([0, 0, 0], [4, 4], 1, "floor", (0.6, 0.5, 0.4)),
                                "block": box([0.3, 0.5, -0.2], [1, 1, 1], "block", (0.3, 0.5, 0.7))},
                       "[sun]\ndirection = [0.6, 0.7, 0.3]\nirradiance = [2.0, 2.0, 2.0]\n"
                       "[sky]\nradiance = [0.2, 0.25, 0.3]\n"
                       "[bake]\ntexel_density = 4.0\nsamples = 16\nbounces = 1\n"
                       "[[camera]]\nname = \"a\"\nposition = [3.0, 2.5, 3.0]\ntarget = [0.0, 0.2, 0.0]\n")
    scene = load_scene(path)
    bake(scene, resolve_config(scene, workers=1), log=lambda m: None)
    return path


def _run(*args: str, env: dict | None = None) -> subprocess.CompletedProcess:
    full = {**os.environ, **(env or {})}
    full.pop("DIRLIGHT_GL", None)  # each case says what it wants
    full.update(env or {})
    return subprocess.run([sys.executable, "-m", "dirlight", *args], capture_output=True, text=True, cwd=REPO,
                          env=full, timeout=300)


def _shot(scene_path: Path, out: Path, *flags: str, env: dict | None = None) -> subprocess.CompletedProcess:
    return _run("shot", str(scene_path), "--camera", "a", "--out", str(out), "--size", "64x48", "--ssaa", "2",
                *flags, env=env)


def _exr(path: Path) -> np.ndarray:
    from viewer.imageio import read_exr

    return read_exr(path)[0]


@pytest.mark.parametrize("mode", ["ad", "ad+sun"])
def test_egl_and_osmesa_draw_the_same_image(scene_path, tmp_path, mode):
    runs = {gl: _shot(scene_path, tmp_path / f"{gl}.png", "--gl", gl, "--mode", mode) for gl in ("egl", "osmesa")}
    for gl, r in runs.items():
        assert r.returncode == 0, f"{gl}: {r.stderr}"
        assert "note" not in r.stderr  # no fallback was taken
    a, b = _exr(tmp_path / "egl.exr"), _exr(tmp_path / "osmesa.exr")
    diff = np.abs(a - b).max() / max(float(a.max()), 1e-12)
    print(f"\n{mode}: max |EGL - OSMesa| / max = {diff:.2e} (tolerance {TOLERANCE:g})")
    assert a.max() > 0 and diff <= TOLERANCE


def test_auto_falls_back_to_osmesa_with_one_note(scene_path, tmp_path):
    r = _shot(scene_path, tmp_path / "auto.png", env=BOGUS_EGL)
    notes = [line for line in r.stderr.splitlines() if line.startswith("dirlight:")]
    assert r.returncode == 0, r.stderr
    assert len(notes) == 1 and notes[0].startswith("dirlight: note: EGL:") and "OSMesa" in notes[0], r.stderr
    assert (tmp_path / "auto.png").is_file()
    np.testing.assert_array_equal(_exr(tmp_path / "auto.exr"), _exr(_plain_shot(scene_path, tmp_path)))


def _plain_shot(scene_path: Path, tmp_path: Path) -> Path:
    r = _shot(scene_path, tmp_path / "plain.png", "--gl", "egl")
    assert r.returncode == 0, r.stderr
    return tmp_path / "plain.exr"


@pytest.mark.parametrize("flags, env, causes", [
    ((), {**BOGUS_EGL, **BOGUS_OSMESA}, ("EGL:", "OSMesa:")),  # auto: both named
    (("--gl", "egl"), BOGUS_EGL, ("EGL:",)),
    (("--gl", "osmesa"), BOGUS_OSMESA, ("OSMesa:",)),
    (("--gpu", "99"), {}, ("requested device index 99",)),  # EGL_EXT_device_enumeration's count
    (("--gl", "osmesa", "--gpu", "0"), {}, ("--gpu picks an EGL device",)),
    ((), {"DIRLIGHT_GL": "vulkan"}, ("DIRLIGHT_GL must be one of auto, egl, osmesa",)),
])
def test_a_backend_that_cannot_render_is_one_error_line(scene_path, tmp_path, flags, env, causes):
    out = tmp_path / "x.png"
    r = _shot(scene_path, out, *flags, env=env)
    lines = [line for line in r.stderr.splitlines() if line.startswith("dirlight:")]
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(lines) == 1 and lines[0].startswith("dirlight: error:") and lines[0] == r.stderr.splitlines()[-1]
    assert all(c in lines[0] for c in causes), lines[0]
    assert not out.exists() and not out.with_suffix(".exr").exists()


def test_bench_says_which_backend_and_clock(scene_path):
    for gl in ("egl", "osmesa"):
        r = _run("bench", str(scene_path), "--gl", gl, "--frames", "2", "--size", "64x48")
        assert r.returncode == 0, r.stderr
        head = [line for line in r.stdout.splitlines() if line.startswith("renderer:")]
        assert head and f"backend: {gl}" in head[0] and "clock:" in head[0], r.stdout
