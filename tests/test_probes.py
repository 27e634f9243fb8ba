"""The SH probe grid (baker/probes.py): closed forms under open skies and suns, a lit floor seen
from above against an independent Monte Carlo estimate, probes inside a box, trilinear lookups,
the bake folder round trip, and finite output where there is nothing to see."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from conftest import constant_sh, sky_sh
from scenegen import box, quad, write_scene

from baker import integrate, probes, sh
from baker.bake import bake, resolve_config
from baker.bakefolder import FORMAT_VERSION, AtlasMesh, read_bake, write_bake
from baker.errors import DirlightError
from baker.geometry import Triangles, flatten
from baker.scene import Sky, Sun, load_scene

CAMERA = '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'
REFERENCE_RAYS = 400_000  # Fibonacci directions of the independent estimates


def _empty_work(sky=None, sun=None, samples=1024, seed=0) -> probes.ProbeWork:
    """A probe context with no triangles at all: every ray escapes."""
    z = np.zeros
    tris = Triangles(positions=z((0, 3, 3), np.float32), normals=z((0, 3, 3), np.float32), uv0=z((0, 3, 2), np.float32),
                     uv1=z((0, 3, 2), np.float32), material=z(0, np.int32), face_normal=z((0, 3), np.float32),
                     area=z(0, np.float32), closed=z(0, bool))
    return probes.ProbeWork(tris=tris, sh_map=z((1, 1, 9, 3), np.float32), albedo=z((0, 3), np.float32),
                            emission=z((0, 3), np.float32), sky=sky, sun=sun, lights=[], samples=samples,
                            light_samples=32, seed=seed)


def _points(n=5, seed=1):
    return np.random.default_rng(seed).uniform(-3, 3, (n, 3))


def _plane_view_sh(p, height, half, plane_radiance, background) -> np.ndarray:
    """(9, 3) SH seen from p (3,) of a horizontal rectangle |x|, |z| <= half at y = height of
    constant radiance (3,), the background (3,) elsewhere: plain ray-plane tests, no tracer."""
    dirs = probes.fibonacci_sphere(REFERENCE_RAYS)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (height - p[1]) / dirs[:, 1]
    q = p + t[:, None] * dirs
    on = (t > 0) & (np.abs(q[:, 0]) <= half) & (np.abs(q[:, 2]) <= half)
    rad = np.where(on[:, None], plane_radiance, background)
    return sh.basis(dirs).T @ rad * (4 * np.pi / len(dirs))


def _probe_sh(scene, b, points, samples=1024) -> tuple[np.ndarray, np.ndarray]:
    """Probes at points (n, 3) of a read bake, as the bake traces them."""
    tris = flatten(scene, b.atlas)
    albedo = integrate.bounce_albedo(tris, scene.materials)
    out, back, _ = probes.trace(probes.make_work(scene, tris, b.sh, albedo, samples, 32), points)
    return out, back


# ---------------------------------------------------------------- closed forms
def test_probe_under_an_open_uniform_sky_is_the_sky_sh():
    L = np.array([0.3, 0.4, 0.6])
    out, back, rays = probes.trace(_empty_work(Sky(L, L.copy())), _points())
    expected = constant_sh(L)  # only L00 = L 4 pi Y00 = L 2 sqrt(pi)
    assert np.allclose(expected[0], L * 2 * math.sqrt(math.pi), rtol=1e-5)
    assert np.abs(out - expected).max() < 1e-3 * expected[0].max()
    assert np.all(back == 0) and rays == 5 * 1024


def test_probe_under_a_gradient_sky_matches_its_projection():
    sky = Sky(zenith=np.array([0.2, 0.3, 0.7]), horizon=np.array([0.8, 0.7, 0.6]))
    out, _, _ = probes.trace(_empty_work(sky), _points())
    assert np.abs(out - sky_sh(sky)).max() < 1e-3 * sky_sh(sky)[0].max()


def test_probe_in_the_open_sees_the_sun_as_a_projected_delta():
    d = np.array([0.3, 0.8, -0.4])
    d /= np.linalg.norm(d)
    e_sun = np.array([3.0, 2.8, 2.5])
    out, _, rays = probes.trace(_empty_work(sun=Sun(d, e_sun, 0.5)), _points(3))
    # a 0.5 degree disk: band-2 values vary by ~(l(l+1)/4) theta^2 ~ 1e-4 over it
    assert np.abs(out - sh.project_delta(d, e_sun)).max() < 1e-3 * e_sun.max()
    assert rays == 3 * (1024 + 32)
    grid = probes.ProbeGrid(np.zeros(3), np.ones(3), out[:1].reshape(1, 1, 1, 9, 3), np.ones((1, 1, 1), bool))
    # a surface facing the sun: the L2 lobe reads 1.0625 x the cosine law at normal incidence (bake tests)
    assert np.allclose(grid.irradiance(np.zeros((1, 3)), d[None]), e_sun * 1.0625, rtol=0.01)


def test_nothing_to_see_is_zero_and_finite():
    out, back, _ = probes.trace(_empty_work(), _points())
    assert np.all(out == 0) and np.all(np.isfinite(back))


# ---------------------------------------------------------------- a lit floor against Monte Carlo
@pytest.fixture(scope="module")
def lit_floor(tmp_path_factory):
    """An 8 x 8 m grey floor at y = 0 under a uniform sky and a sun, baked (bounces = 0: nothing
    but the sky and the sun reach an open floor)."""
    th = math.radians(35.0)
    toml = (f"[sun]\ndirection = [{math.sin(th)}, {math.cos(th)}, 0]\nirradiance = [3.0, 2.8, 2.5]\n"
            "angular_diameter_deg = 1.0\n[sky]\nradiance = [0.3, 0.4, 0.6]\n"
            "[bake]\ntexel_density = 2\nsamples = 256\nbounces = 0\n" + CAMERA)
    path = write_scene(tmp_path_factory.mktemp("floor"), {"ground": quad([0, 0, 0], [8, 8], 1, "ground", (0.5, 0.5, 0.5))},
                       toml)
    scene = load_scene(path)
    return scene, read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))


@pytest.mark.slow
def test_probe_above_a_lit_floor_sees_its_radiance_from_below(lit_floor):
    scene, b = lit_floor
    points = np.array([[0.0, 1.0, 0.0], [1.5, 0.4, -2.0], [-3.0, 2.5, 2.5]])
    out, back = _probe_sh(scene, b, points)
    albedo = integrate.bounce_albedo(flatten(scene, b.atlas), scene.materials)[0].astype(np.float64)
    sky_l = scene.sky.zenith
    e_floor = np.pi * sky_l + scene.sun.irradiance * scene.sun.direction[1]  # open floor: the whole sky + sun
    sun_sh = sh.project_delta(scene.sun.direction, scene.sun.irradiance)
    for p, got in zip(points, out, strict=True):
        expected = _plane_view_sh(p, 0.0, 4.0, albedo / np.pi * e_floor, sky_l) + sun_sh
        scale = expected[0].max()
        assert np.abs(got - expected).max() < 0.005 * scale, (p, got - expected)  # measured 0.07-0.14%
        # L1-1 ~ y: the floor below against the sky and sun above (a floor read as sky is 25% off)
        assert np.allclose(got[1], expected[1], rtol=0.01)
    assert np.all(back == 0)


def test_probe_below_an_emissive_ceiling_sees_its_emission(tmp_path):
    le = np.array([2.0, 1.5, 1.0])
    ceiling = quad([0, 2, 0], [6, 6], 1, "lamp", (0.2, 0.2, 0.2), sign=-1.0, emission=le)
    path = write_scene(tmp_path / "lamp", {"lamp": ceiling},
                       "[bake]\ntexel_density = 2\nsamples = 16\nbounces = 0\n" + CAMERA)
    scene = load_scene(path)
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    p = np.array([0.3, 0.5, -0.2])
    out, _ = _probe_sh(scene, b, p[None])
    expected = _plane_view_sh(p, 2.0, 3.0, le, np.zeros(3))  # nothing lights the lamp: albedo x E = 0
    assert np.abs(out[0] - expected).max() < 0.02 * expected[0].max()
    assert np.all(np.isfinite(b.probes.sh))


# ---------------------------------------------------------------- the baked grid
@pytest.fixture(scope="module")
def boxed(tmp_path_factory):
    """A closed 2 m box on a 6 x 6 m floor, baked with 0.5 m probes: 12 x 4 x 12 of them."""
    meshes = {"ground": quad([0, 0, 0], [6, 6], 1, "ground"), "block": box([0, 1, 0], [2, 2, 2], "block")}
    toml = ("[sun]\ndirection = [0.4, 1, 0.3]\nirradiance = [3, 3, 3]\n[sky]\nradiance = [0.4, 0.4, 0.5]\n"
            "[bake]\ntexel_density = 2\nsamples = 16\nbounces = 1\nprobe_spacing = 0.5\n" + CAMERA)
    scene = load_scene(write_scene(tmp_path_factory.mktemp("boxed"), meshes, toml))
    lines = []
    folder = bake(scene, resolve_config(scene, workers=2, probe_samples=256), log=lines.append)
    return scene, read_bake(folder), lines


@pytest.mark.slow
def test_probes_inside_a_box_are_invalid_and_filled(boxed):
    scene, b, lines = boxed
    grid = b.probes
    assert grid.shape == (12, 4, 12) and np.allclose(grid.spacing, 0.5)
    pos = grid.positions()
    inside = (np.abs(pos[..., 0]) < 1) & (np.abs(pos[..., 2]) < 1) & (pos[..., 1] < 2)
    assert inside.sum() == 64
    assert np.array_equal(~grid.valid, inside)
    stats = b.manifest["stats"]["probes"]
    assert stats["count"] == 576 and stats["invalid"] == 64 and stats["seconds"] >= 0
    assert any(line.startswith("probes: 576 (12x4x12") and "64 inside geometry" in line for line in lines)
    assert np.all(np.isfinite(grid.sh))
    l00 = grid.sh[..., 0, :].max(-1)
    assert l00[inside].min() > 0.5 * l00[~inside].min()  # filled, not black
    # halfway between a filled probe inside the wall and a valid one outside: no dark band
    mid = grid.sample(np.array([[1.0, 0.75, 0.0]]))[0, 0].max()
    out = grid.sample(np.array([[1.25, 0.75, 0.0]]))[0, 0].max()
    assert mid > 0.7 * out


def test_fill_takes_the_mean_of_known_neighbours_layer_by_layer():
    values = np.zeros((1, 1, 4, 2))
    values[0, 0, 0] = [1.0, 2.0]
    values[0, 0, 3] = [9.0, 9.0]  # invalid: its traced value is ignored
    valid = np.array([[[True, False, False, False]]])
    out = probes.fill_invalid(values, valid)
    assert np.allclose(out[0, 0], [[1, 2]] * 4)
    both = np.array([[[True, False, True, False]]])
    values[0, 0, 2] = [3.0, 4.0]
    assert np.allclose(probes.fill_invalid(values, both)[0, 0], [[1, 2], [2, 3], [3, 4], [3, 4]])
    assert np.all(probes.fill_invalid(values, np.zeros_like(valid)) == 0)


def test_same_probes_whatever_the_worker_count(lit_floor):
    scene, b = lit_floor
    tris = flatten(scene, b.atlas)
    work = probes.make_work(scene, tris, b.sh, integrate.bounce_albedo(tris, scene.materials), 64, 8, seed=3)
    points = np.random.default_rng(0).uniform([-4, 0.1, -4], [4, 3, 4], (3 * probes.CHUNK_PROBES + 5, 3))
    one = probes.trace_all(work, points, workers=1)
    work.tracer = None
    two = probes.trace_all(work, points, workers=2, parallel_rays=0)
    assert np.array_equal(one[0], two[0]) and one[2] == two[2]


# ---------------------------------------------------------------- placement and lookups
def test_layout_fits_the_bounds_with_cell_centred_probes():
    origin, step, dims = probes.grid_layout(np.array([-11, -0.2, -11]), np.array([11, 4.05, 11]), 1.0)
    assert dims == (22, 5, 22)
    assert np.allclose(step, [1.0, 0.85, 1.0]) and np.allclose(origin, [-10.5, 0.225, -10.5])
    origin, step, dims = probes.grid_layout(np.zeros(3), np.full(3, 100.0), 1.0)
    assert np.prod(dims) <= probes.MAX_PROBES and len(set(dims)) == 1 and np.allclose(step * dims, 100)
    origin, step, dims = probes.grid_layout(np.array([-2, 0, -2]), np.array([2, 0, 2]), 1.0)  # a flat scene
    assert dims == (4, 1, 4) and origin[1] == 0 and step[1] > 0
    with pytest.raises(ValueError):
        probes.grid_layout(np.zeros(3), np.ones(3), 0.0)


def test_trilinear_sample_matches_a_hand_computation_and_clamps():
    rng = np.random.default_rng(5)
    values = rng.normal(size=(2, 2, 3, 9, 3)).astype(np.float32)  # (nz, ny, nx)
    grid = probes.ProbeGrid(np.array([1.0, 2.0, 3.0]), np.array([0.5, 1.0, 2.0]), values, np.ones((2, 2, 3), bool))
    assert grid.shape == (3, 2, 2)
    p = np.array([[1.0 + 0.5 * 1.25, 2.0 + 0.4, 3.0 + 2.0 * 0.7]])  # cell x 1..2 at 0.25, y 0.4, z 0.7
    fx, fy, fz = 0.25, 0.4, 0.7
    v = values.astype(np.float64)
    expected = ((1 - fz) * ((1 - fy) * ((1 - fx) * v[0, 0, 1] + fx * v[0, 0, 2]) + fy * ((1 - fx) * v[0, 1, 1] + fx * v[0, 1, 2]))
                + fz * ((1 - fy) * ((1 - fx) * v[1, 0, 1] + fx * v[1, 0, 2]) + fy * ((1 - fx) * v[1, 1, 1] + fx * v[1, 1, 2])))
    assert np.allclose(grid.sample(p)[0], expected, atol=1e-5)
    assert np.allclose(grid.sample(grid.positions().reshape(-1, 3)), values.reshape(-1, 9, 3), atol=1e-6)
    far = np.array([[-10.0, 50.0, 2.0], [100.0, 2.5, 100.0]])
    clamped = np.array([[1.0, 3.0, 3.0], [2.0, 2.5, 5.0]])  # the nearest points of the grid's box
    assert np.allclose(grid.sample(far), grid.sample(clamped), atol=1e-6)
    n = rng.normal(size=(2, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    assert np.allclose(grid.irradiance(far, n), sh.irradiance(grid.sample(far).astype(np.float64), n), atol=1e-5)
    one = probes.ProbeGrid(np.zeros(3), np.ones(3), np.broadcast_to(constant_sh([1.0, 2.0, 3.0]), (1, 1, 1, 9, 3)),
                           np.ones((1, 1, 1), bool))
    assert np.allclose(one.irradiance(far, n), np.pi * np.array([[1.0, 2.0, 3.0]] * 2), rtol=1e-5)  # E = pi L
    with pytest.raises(ValueError):
        grid.sample(np.zeros(3))


# ---------------------------------------------------------------- bake folder
def _tiny_bake(folder, grid):
    sh_map = np.ones((2, 2, 9, 3), np.float32)
    atlas = [AtlasMesh(np.arange(3, dtype=np.int32), np.array([[0, 1, 2]], np.int32), np.zeros((3, 2), np.float32))]
    write_bake(folder, sh_map, atlas, {"stats": {}}, probe_grid=grid)


def test_bake_folder_round_trips_the_grid_and_reads_old_bakes_without_it(tmp_path):
    rng = np.random.default_rng(2)
    grid = probes.ProbeGrid(np.array([-1.5, 0.2, 3.0]), np.array([0.5, 0.25, 1.0]),
                            rng.normal(size=(3, 2, 4, 9, 3)).astype(np.float32), rng.random((3, 2, 4)) > 0.3)
    _tiny_bake(tmp_path / "new.bake", grid)
    b = read_bake(tmp_path / "new.bake")
    assert "probes.npz" in b.manifest["files"] and b.manifest["format_version"] == FORMAT_VERSION
    for name in ("origin", "spacing", "sh", "valid"):
        assert np.array_equal(getattr(b.probes, name), getattr(grid, name))
    with np.load(tmp_path / "new.bake" / "probes.npz") as z:
        assert z["shape"].tolist() == [4, 2, 3] and z["sh"].dtype == np.float32
    # format 2: no probes.npz
    _tiny_bake(tmp_path / "old.bake", None)
    m = json.loads((tmp_path / "old.bake" / "manifest.json").read_text())
    (tmp_path / "old.bake" / "manifest.json").write_text(json.dumps(dict(m, format_version=2)))
    assert read_bake(tmp_path / "old.bake").probes is None
    # a changed grid no longer matches the manifest
    probes.write(tmp_path / "new.bake" / "probes.npz", probes.ProbeGrid(grid.origin + 1, grid.spacing, grid.sh, grid.valid))
    with pytest.raises(DirlightError, match="probes.npz"):
        read_bake(tmp_path / "new.bake")


def test_probe_spacing_is_a_validated_scene_setting(tmp_path):
    floor = {"ground": quad([0, 0, 0], [4, 4], 1, "ground")}
    scene = load_scene(write_scene(tmp_path / "ok", floor, "[bake]\nprobe_spacing = 2.5\n" + CAMERA))
    assert scene.bake.probe_spacing == 2.5 and resolve_config(scene).probe_spacing == 2.5
    assert resolve_config(scene, samples=16).probe_samples == 64
    with pytest.raises(DirlightError, match="probe_spacing"):
        load_scene(write_scene(tmp_path / "bad", floor, "[bake]\nprobe_spacing = 0\n" + CAMERA))
