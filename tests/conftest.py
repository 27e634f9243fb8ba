"""Shared fixtures: ONE headless GL context for the session, a GL error check around every test
that uses it, and hand-built scenes + bakes (no baker run needed) for the viewer tests.

Hand-built bakes carry every map a real one does (baker.bakefolder.MAPS), made from their SH by
the baker's own directional functions (sh_maps), so the viewer sees them as it sees real bakes."""

from __future__ import annotations

from pathlib import Path

import moderngl
import numpy as np
import pytest

from baker import sh
from baker.bakefolder import PAIR_MAPS, AtlasMesh, Bake
from baker.directional import dominant_direction, fit_irradiance
from baker.scene import BakeSettings, Camera, Material, Mesh, Scene, Sky

SKY_SAMPLES = 4096  # Fibonacci-sphere points for projecting a synthetic sky onto SH
UP = (0.0, 1.0, 0.0)  # the hand-built scenes' up: the normal where a mesh has no mean normal
MEAN_NORMAL_EPS = 1e-3  # a mean normal shorter than this (a closed box) is no normal
XVFB_START_TIMEOUT = 10.0  # seconds


# ---------------------------------------------------------------- markers and selections (docs/tests.md)
# `slow`: left out of `make check` (the edit loop); `make test` runs it. These modules are slow as a
# whole (they bake, render Mitsuba references or run `python3 -m dirlight` in subprocesses in most
# of their tests, or share a module fixture that does): every test in them is marked here. Elsewhere
# a slow test carries @pytest.mark.slow itself.
SLOW_MODULES = frozenset({
    "conformance/test_gltf_images.py", "test_alpha_bake.py", "test_bad_input.py", "test_bad_input_suite.py",
    "test_bake.py", "test_bare_gltf.py", "test_cluster.py", "test_double_sided.py", "test_extras.py",
    "test_gather_estimator.py", "test_gl_backends.py", "test_leaks.py", "test_reference.py", "test_seams_bake.py",
    "test_shadow_stability.py", "test_soak.py", "test_dirstudy.py", "test_spherefit.py", "test_sun_layer.py", "test_tune.py",
    "test_viewer_panel.py",
})
TESTS = Path(__file__).resolve().parent
FAST = "not slow and not full"  # `pytest --fast`: what `make check` runs


def pytest_addoption(parser):
    parser.addoption("--fast", action="store_true",
                     help=f"the edit loop's selection (make check): -m '{FAST}', and the SLOW_MODULES of "
                          "tests/conftest.py not even imported")


def pytest_configure(config):
    if config.getoption("--fast"):
        config.option.markexpr = f"({config.option.markexpr}) and {FAST}" if config.option.markexpr else FAST


def pytest_ignore_collect(collection_path, config):
    if config.getoption("--fast") and collection_path.suffix == ".py":
        try:
            rel = collection_path.resolve().relative_to(TESTS).as_posix()
        except ValueError:
            return None
        if rel in SLOW_MODULES:
            return True
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        try:
            rel = item.path.resolve().relative_to(TESTS).as_posix()
        except ValueError:
            continue
        if rel in SLOW_MODULES:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def gl_session():
    """The process's one headless context (viewer.context.headless_context): EGL, or the backend
    DIRLIGHT_GL names (`make test` runs the renderer tests again with DIRLIGHT_GL=osmesa); a run
    that asks for a backend gets that one, never a fallback."""
    import os

    from viewer.context import ENV_BACKEND, current_backend, headless_context

    ctx = headless_context()
    asked = os.environ.get(ENV_BACKEND, "auto")
    assert asked == "auto" or current_backend() == asked, f"{ENV_BACKEND}={asked} but the context is {current_backend()}"
    return ctx


@pytest.fixture
def ctx(gl_session):
    """The session context with GL_NO_ERROR asserted before and after the test, state reset."""
    assert gl_session.error == "GL_NO_ERROR", "GL error left over from an earlier test"
    yield gl_session
    error = gl_session.error
    gl_session.enable_only(moderngl.NOTHING)  # passes set what they need; leave no test's state behind
    gl_session.depth_mask = True
    assert error == "GL_NO_ERROR"


# ---------------------------------------------------------------- a display for the window tests
@pytest.fixture
def xvfb_display():
    """Start an Xvfb on a display number of its own choosing -> ":N"; stopped after the test.
    `-displayfd` has the server take the first free number (its lock file is created atomically)
    and write it back once it accepts connections, so tests in parallel processes (pytest -n) and
    other X servers on the machine never race for one. Skipped where Xvfb is missing, except under
    CI, where that fails."""
    import os
    import select
    import shutil
    import subprocess
    import time

    if shutil.which("Xvfb") is None:
        if os.environ.get("CI"):  # CI installs xvfb (Makefile APT_PKGS): a missing one is a failure there
            pytest.fail("Xvfb is not installed (CI must run the window tests)")
        pytest.skip("Xvfb is not installed")
    read_end, write_end = os.pipe()
    try:
        proc = subprocess.Popen(["Xvfb", "-displayfd", str(write_end), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, pass_fds=(write_end,))
    finally:
        os.close(write_end)
    number = b""
    deadline = time.monotonic() + XVFB_START_TIMEOUT
    with os.fdopen(read_end, "rb", buffering=0) as pipe:
        while not number.endswith(b"\n"):
            left = deadline - time.monotonic()
            chunk = pipe.read(16) if left > 0 and select.select([pipe], [], [], left)[0] else b""
            if not chunk:  # closed (the server exited) or timed out
                proc.kill()
                proc.wait(timeout=10)
                pytest.fail(f"Xvfb did not start: {proc.stderr.read().decode(errors='replace')[-500:]}")
            number += chunk
    yield f":{int(number)}"
    proc.terminate()
    proc.wait(timeout=10)


# ---------------------------------------------------------------- hand-built scenes
def quad(center, u, v, material: int, name: str = "quad") -> Mesh:
    """Rectangle center +- u +- v, normal along u x v, uv0 over [0, 1]^2."""
    c, u, v = (np.asarray(a, np.float64) for a in (center, u, v))
    pos = np.array([c - u - v, c + u - v, c + u + v, c - u + v], np.float32)
    n = np.cross(u, v)
    n = np.tile(n / np.linalg.norm(n), (4, 1)).astype(np.float32)
    uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32)
    return Mesh(name, pos, n, np.array([[0, 1, 2], [0, 2, 3]], np.int32), material, uv)


def box(center, half, material: int, name: str = "box") -> Mesh:
    """Axis-aligned box with 24 vertices (flat normals per face)."""
    c, h = np.asarray(center, np.float64), np.asarray(half, np.float64)
    faces = []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            n = np.zeros(3)
            n[axis] = sign
            a, b = np.eye(3)[(axis + 1) % 3], np.eye(3)[(axis + 2) % 3]  # a x b = +axis
            if sign < 0:
                a, b = b, a
            faces.append(quad(c + n * h, a * h, b * h, material))
    pos = np.concatenate([f.positions for f in faces])
    nrm = np.concatenate([f.normals for f in faces])
    idx = np.concatenate([f.indices + 4 * i for i, f in enumerate(faces)]).astype(np.int32)
    uv = np.concatenate([f.uv0 for f in faces])
    return Mesh(name, pos, nrm, idx, material, uv)


def material(color, emission=(0, 0, 0), texture=None, name="mat") -> Material:
    return Material(name, np.asarray(color, np.float64), np.asarray(emission, np.float64),
                    base_color_texture=texture)


def make_scene(meshes: list[Mesh], materials: list[Material], cameras: list[Camera],
               sky: Sky | None = None, size=(64, 48), exposure=1.0) -> Scene:
    return Scene(path=Path("/synthetic/scene.toml"), meshes=meshes, materials=materials, lights=[],
                 sun=None, sky=sky, cameras=cameras, bake=BakeSettings(), occluders=[],
                 render_size=size, exposure=exposure)


def constant_sh(radiance) -> np.ndarray:
    """(9, 3) SH of a constant radiance L from every direction: only L_00 = L * 4 pi * Y_00."""
    out = np.zeros((9, 3), np.float32)
    out[0] = np.asarray(radiance, np.float64) * 4 * np.pi * 0.282095
    return out


def sky_sh(sky: Sky, sun_dir=None, sun_irradiance=None) -> np.ndarray:
    """(9, 3) SH projection of an unoccluded sky (+ a sun delta): an analytic stand-in for a bake."""
    i = np.arange(SKY_SAMPLES) + 0.5
    z = 1 - 2 * i / SKY_SAMPLES
    phi = np.pi * (1 + 5**0.5) * i
    r = np.sqrt(1 - z * z)
    dirs = np.stack([r * np.cos(phi), r * np.sin(phi), z], 1)
    out = sh.basis(dirs).T @ sky.radiance(dirs) * (4 * np.pi / SKY_SAMPLES)
    if sun_dir is not None:
        d = np.asarray(sun_dir, np.float64)
        out += sh.project_delta(d / np.linalg.norm(d), np.asarray(sun_irradiance, np.float64))
    return out.astype(np.float32)


def sh_maps(sh_map: np.ndarray, normals) -> dict[str, np.ndarray]:
    """(H, W, 9, 3) SH and texel normals (H, W, 3), or one (3,) for all -> Bake.maps (every MAPS
    name, (H, W, 3) float32) as the baker makes them per texel (baker/bake.py directional_maps):
    d = baker.directional.dominant_direction (falling back to the normal), the pair by
    fit_irradiance over the hemisphere around the normal, irradiance = max(0, E_SH(normal)).
    No low-pass filter: filtered = unfiltered, which is what the baker's filter gives on tiles
    of constant SH (make_bake's)."""
    h, w = sh_map.shape[:2]
    coeffs = np.asarray(sh_map, np.float64).reshape(-1, 9, 3)
    n = np.broadcast_to(np.asarray(normals, np.float64), (h, w, 3)).reshape(-1, 3)
    n = n / np.linalg.norm(n, axis=1, keepdims=True)
    d = dominant_direction(coeffs, n)
    a, c = fit_irradiance(coeffs, d, n)
    e = np.maximum(sh.irradiance(coeffs, n), 0.0)
    maps = {"irradiance": e, "ambient": a, "directional": c, "direction": d}
    maps.update({f"{k}_unfiltered": maps[k] for k in ("ambient", "directional", "direction")})
    assert set(maps) == set(PAIR_MAPS)  # hand-built bakes hold no sun layer
    return {k: v.reshape(h, w, 3).astype(np.float32) for k, v in maps.items()}


def mean_normal(mesh: Mesh, coeffs: np.ndarray) -> np.ndarray:
    """(3,) the mesh's area-weighted mean normal; where that vanishes (a closed box), the SH's
    dominant direction (UP where it has none), so the fit looks at the lit side."""
    tri = mesh.positions[mesh.indices].astype(np.float64)
    area_normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # 2 x area, outward
    total = area_normals.sum(0)
    area = np.linalg.norm(area_normals, axis=1).sum()
    if np.linalg.norm(total) > MEAN_NORMAL_EPS * max(area, 1e-30):
        return total / np.linalg.norm(total)
    return dominant_direction(np.asarray(coeffs, np.float64)[None], np.array([UP]))[0]


def make_bake(scene: Scene, per_mesh_sh: list[np.ndarray], block: int = 4) -> Bake:
    """A lightmap with one block x block tile of constant SH per mesh; each mesh's uv1 points at
    the centre of its tile, so bilinear filtering returns the tile value exactly. The maps come
    from each tile's SH at the mesh's mean normal (sh_maps, mean_normal)."""
    n = len(scene.meshes)
    w, h = block * n, block
    lm = np.zeros((h, w, 9, 3), np.float32)
    normals = np.zeros((h, w, 3))
    atlas = []
    for i, (mesh, coeffs) in enumerate(zip(scene.meshes, per_mesh_sh, strict=True)):
        lm[:, i * block : (i + 1) * block] = coeffs
        normals[:, i * block : (i + 1) * block] = mean_normal(mesh, coeffs)
        k = len(mesh.positions)
        uv1 = np.tile([(i * block + block / 2) / w, 0.5], (k, 1)).astype(np.float32)
        atlas.append(AtlasMesh(np.arange(k, dtype=np.int32), mesh.indices.copy(), uv1))
    return Bake(folder=Path("/synthetic/scene.bake"), manifest={}, sh=lm, atlas=atlas, maps=sh_maps(lm, normals))


def demo_scene() -> tuple[Scene, Bake]:
    """Floor, a red box on the left (-x), a blue box on the right, a green block up high, under a
    gradient sky and a sun from the upper right; camera on +z looking at the origin."""
    sky = Sky(zenith=np.array([0.25, 0.35, 0.6]), horizon=np.array([0.7, 0.7, 0.75]))
    mats = [material((0.6, 0.6, 0.6), name="floor"), material((0.8, 0.1, 0.1), name="red"),
            material((0.1, 0.2, 0.8), name="blue"), material((0.1, 0.7, 0.1), name="green"),
            material((0.2, 0.2, 0.2), emission=(4.0, 3.0, 1.5), name="lamp")]
    meshes = [quad((0, 0, 0), (4, 0, 0), (0, 0, -4), 0, "floor"),
              box((-1.6, 0.5, 0), (0.5, 0.5, 0.5), 1, "red"),
              box((1.6, 0.75, 0), (0.5, 0.75, 0.5), 2, "blue"),
              box((0, 2.6, -1), (1.2, 0.2, 0.2), 3, "green"),
              box((0, 0.15, 1.2), (0.15, 0.15, 0.15), 4, "lamp")]
    cams = [Camera("front", np.array([0.0, 1.6, 5.5]), np.array([0.0, 1.0, 0.0]), 55.0),
            Camera("side", np.array([5.0, 2.5, 3.0]), np.array([0.0, 0.8, 0.0]), 60.0)]
    scene = make_scene(meshes, mats, cams, sky=sky, size=(160, 120))
    coeffs = sky_sh(sky, sun_dir=(0.5, 0.8, 0.3), sun_irradiance=(2.5, 2.3, 2.0))
    return scene, make_bake(scene, [coeffs] * len(meshes))
