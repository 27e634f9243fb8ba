"""Occlusion cones of rigid props (baker/propcones.py) against exact answers, by Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from baker import propcones as pc

RAYS = 2048


def _sphere(center, radius, subdivisions=4) -> np.ndarray:
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    return (m.vertices[m.faces] + np.asarray(center)).astype(np.float64)


def test_a_sphere_prop_gives_the_sphere_cap():
    c, r = np.array([0.0, 1.0, 0.0]), 0.5
    d = np.array([0.6, 0.8, 1.2, 2.0, 3.5])
    points = c + d[:, None] * np.array([[0.6, 0.0, 0.8]])
    got = pc.prop_cones(_sphere(c, r), points, rays=RAYS)
    axis, cos = pc.sphere_cone(c, r, points)
    f_true = (1 - cos) / 2
    sigma = np.sqrt(f_true * (1 - f_true) / RAYS)  # binomial; the lattice is stratified, so less
    assert not got["inside"].any()
    assert np.all(np.abs(got["fraction"] - f_true) < 4 * sigma + 2e-3), (got["fraction"], f_true)
    angle = np.degrees(np.arccos(np.clip(np.sum(got["axis"] * axis, 1), -1, 1)))
    assert angle.max() < 1.0, angle  # the mean hidden direction points at the centre
    np.testing.assert_allclose(got["cos_aperture"], 1 - 2 * got["fraction"])


def test_a_plate_hides_its_solid_angle_below_and_points_down():
    a, b, h = 1.0, 0.5, 0.4  # half sizes, height of the point above the plate's centre
    quad = np.array([[[-a, 0, -b], [a, 0, -b], [a, 0, b]], [[-a, 0, -b], [a, 0, b], [-a, 0, b]]], np.float64)
    got = pc.prop_cones(quad, np.array([[0.0, h, 0.0]]), rays=RAYS)  # faces down: its back is seen
    omega = 4 * np.arcsin(a * b / np.sqrt((a * a + h * h) * (b * b + h * h)))  # the rectangle's solid angle
    f_true = omega / (4 * np.pi)
    assert abs(got["fraction"][0] - f_true) < 4 * np.sqrt(f_true * (1 - f_true) / RAYS) + 2e-3
    assert np.degrees(np.arccos(-got["axis"][0, 1])) < 1.0 and not got["inside"][0]


def test_points_inside_are_fully_occluded_and_an_empty_cone_is_defined():
    box = trimesh.creation.box(extents=(1, 1, 1))
    tris = box.vertices[box.faces].astype(np.float64)
    got = pc.prop_cones(tris, np.array([[0.0, 0.0, 0.0], [0.1, 0.2, -0.3], [3.0, 0.0, 0.0]]), rays=256)
    assert got["inside"].tolist() == [True, True, False]
    assert np.all(got["fraction"][:2] == 1.0) and np.all(got["cos_aperture"][:2] == -1.0)
    far = pc.prop_cones(tris, np.array([[0.0, 50.0, 0.0]]), rays=256, max_dist=10.0)
    assert far["fraction"][0] == 0.0 and far["cos_aperture"][0] == 1.0 and np.allclose(far["axis"][0], pc.DEFAULT_AXIS)
    assert np.isfinite(pc.prop_cones(np.zeros((0, 3, 3)), np.zeros((2, 3)))["axis"]).all()


@pytest.mark.slow
def test_the_volume_matches_the_cap_outside_and_does_not_bleed_the_inside():
    from baker import props

    c, r = np.array([0.0, 0.0, 0.0]), 0.5
    tris = _sphere(c, r, 3)
    v = tris.reshape(-1, 3).astype(np.float32)
    mesh = props.PropMesh(v, v / np.linalg.norm(v, axis=1, keepdims=True), np.arange(len(v), dtype=np.int32).reshape(-1, 3),
                          np.ones_like(v))
    vol, _ = props.bake_volume(mesh, margin=0.7, resolution=12, rays=1024)
    n = 12
    assert vol.shape == (n, n, n) and vol.cone.shape == (n, n, n, 4)
    centres = props.cell_centres(vol.origin, vol.spacing, vol.shape).reshape(n, n, n, 3)
    d = np.linalg.norm(centres - c, axis=-1)
    assert vol.inside[d < 0.9 * r].all() and not vol.inside[d > 1.1 * r].any()
    out = d > 1.15 * r
    _, cos = pc.sphere_cone(c, r, centres[out])
    f_true = (1 - cos) / 2
    assert np.abs(vol.cone[..., 3][out] - f_true).max() < 4 * np.sqrt(0.25 / 1024) + 3e-3
    # inside cells hold a neighbouring outside cone, never "fully occluded"
    assert (vol.cone[..., 3][vol.inside] < 0.6).all()
