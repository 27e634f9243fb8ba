"""The baker against closed forms: sky, sun, occlusion, leaks; and its bake folder contract."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenegen import add_point_light, box, quad, write_scene

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.query import irradiance_at
from baker.scene import load_scene

CAMERA = '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'


def _bake(path, **kw):
    scene = load_scene(path)
    cfg = resolve_config(scene, **kw)
    return scene, read_bake(bake(scene, cfg, log=lambda m: None))


def _grid(y=0.0, half=1.5, n=7):
    t = np.linspace(-half, half, n)
    x, z = np.meshgrid(t, t)
    return np.stack([x.ravel(), np.full(x.size, y), z.ravel()], 1)


def test_plane_under_uniform_sky_bakes_pi_L(tmp_path):
    L = np.array([0.3, 0.4, 0.6])
    p = write_scene(tmp_path / "sky", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")},
                    f"[sky]\nradiance = {L.tolist()}\n[bake]\ntexel_density = 4\nsamples = 256\nbounces = 0\n" + CAMERA)
    scene, b = _bake(p, workers=1)
    e = irradiance_at(scene, b, 0, _grid(), [0, 1, 0])
    assert np.abs(e / (np.pi * L) - 1).max() < 0.01


@pytest.mark.parametrize("theta_deg", [0.0, 40.0, 70.0])
def test_plane_facing_the_sun_bakes_cosine_law(tmp_path, theta_deg):
    th = math.radians(theta_deg)
    e_sun = np.array([3.0, 2.8, 2.5])
    toml = (f"[sun]\ndirection = [{math.sin(th)}, {math.cos(th)}, 0]\nirradiance = {e_sun.tolist()}\n"
            "angular_diameter_deg = 2.0\n[bake]\ntexel_density = 4\nsamples = 16\nbounces = 0\n"
            "light_samples = 32\n" + CAMERA)
    scene, b = _bake(write_scene(tmp_path / "sun", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")}, toml), workers=1)
    e = irradiance_at(scene, b, 0, _grid(), [0, 1, 0])
    assert np.abs(e / (e_sun * math.cos(th)) - 1).max() < 0.01


def test_sh_of_the_sun_without_the_normal_constraint_is_the_projected_disk(tmp_path):
    # the raw L2 projection of a (nearly) delta sun: its irradiance at the normal is the L2
    # truncation of the cosine law (6.25% high at normal incidence), which the constraint removes
    from baker import sh

    e_sun = np.array([3.0, 2.8, 2.5])
    toml = ("[sun]\ndirection = [0, 1, 0]\nirradiance = [3.0, 2.8, 2.5]\nangular_diameter_deg = 0.5\n"
            "[bake]\ntexel_density = 4\nsamples = 16\nbounces = 0\n" + CAMERA)
    scene, b = _bake(write_scene(tmp_path / "raw", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")}, toml),
                     workers=1, exact_normal=False)
    e = irradiance_at(scene, b, 0, _grid(), [0, 1, 0])
    expected = sh.irradiance(sh.project_delta(np.array([0.0, 1, 0]), e_sun), np.array([0.0, 1, 0]))
    assert np.abs(e / expected - 1).max() < 0.01
    assert np.abs(e / e_sun - 1.0625).max() < 0.01


def test_fully_occluded_texel_gets_no_sun(tmp_path):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground"), "roof": box([0, 1.0, 0], [12, 0.2, 12], "roof")}
    toml = ("[sun]\ndirection = [0.2, 1, 0.1]\nirradiance = [3, 3, 3]\n[bake]\ntexel_density = 4\n"
            "samples = 16\nbounces = 0\n" + CAMERA)
    scene, b = _bake(write_scene(tmp_path / "occ", meshes, toml), workers=1)
    e = irradiance_at(scene, b, 0, _grid(), [0, 1, 0])
    assert np.abs(e).max() < 1e-6


def test_point_light_over_a_plane_bakes_inverse_square_cosine(tmp_path):
    # glTF KHR_lights_punctual point light of intensity I (W/sr) at height h: E(x) = I h / d^3
    p = write_scene(tmp_path / "point", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")},
                    "[bake]\ntexel_density = 8\nsamples = 16\nbounces = 0\n" + CAMERA)
    add_point_light(p.parent / "scene.glb", [0.5, 1.5, -0.25], 10.0, color=(1.0, 0.5, 0.25))
    scene, b = _bake(p, workers=1)
    assert len(scene.lights) == 1
    pts = _grid(half=1.5, n=7)
    e = irradiance_at(scene, b, 0, pts, [0, 1, 0])
    d = np.array([0.5, 1.5, -0.25]) - pts
    dist = np.linalg.norm(d, axis=1)
    expected = 10.0 * np.array([1.0, 0.5, 0.25])[None] * (d[:, 1] / dist ** 3)[:, None]
    assert np.abs(e / expected - 1).max() < 0.01


def test_same_seed_same_bake_whatever_the_worker_count(tmp_path):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground"), "block": box([0, 0.5, 0], [1, 1, 1], "block")}
    toml = ("[sun]\ndirection = [0.3, 1, 0.2]\nirradiance = [3, 3, 3]\n[sky]\nradiance = [0.4, 0.4, 0.5]\n"
            "[bake]\ntexel_density = 6\nsamples = 32\nbounces = 2\n" + CAMERA)
    scene = load_scene(write_scene(tmp_path / "seed", meshes, toml))
    maps = []
    for i, (workers, seed) in enumerate([(1, 7), (2, 7), (2, 8)]):
        folder = bake(scene, resolve_config(scene, workers=workers, seed=seed), out=tmp_path / f"{i}.bake", log=lambda m: None)
        maps.append(read_bake(folder).sh)
    assert np.array_equal(maps[0], maps[1])
    assert not np.array_equal(maps[1], maps[2])
