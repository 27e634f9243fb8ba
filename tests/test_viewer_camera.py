"""Camera matrices and the fly camera (numpy only)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from baker.scene import Camera
from viewer.camera import FlyCamera, View, clip_range, look_at, perspective, pixel_rays


def project(m: np.ndarray, p) -> np.ndarray:
    q = m @ np.array([*p, 1.0])
    return q[:3] / q[3]


def test_look_at_puts_target_on_minus_z():
    v = look_at(np.array([1.0, 2.0, 3.0]), np.array([1.0, 2.0, -7.0]))
    np.testing.assert_allclose(v @ [1, 2, 3, 1], [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(v @ [1, 2, -7, 1], [0, 0, -10, 1], atol=1e-12)
    np.testing.assert_allclose(v @ [2, 2, 3, 1], [1, 0, 0, 1], atol=1e-12)  # +x is right
    np.testing.assert_allclose(v @ [1, 3, 3, 1], [0, 1, 0, 1], atol=1e-12)  # +y is up


def test_perspective_maps_frustum_to_ndc_cube():
    fov, aspect, near, far = 60.0, 2.0, 0.5, 50.0
    p = perspective(fov, aspect, near, far)
    t = math.tan(math.radians(fov / 2))
    np.testing.assert_allclose(project(p, (0, 0, -near)), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(project(p, (0, 0, -far)), [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(project(p, (aspect * t * 3, t * 3, -3)), [1, 1, project(p, (0, 0, -3))[2]], atol=1e-12)
    with pytest.raises(ValueError):
        perspective(60, 1, 1.0, 0.5)


def test_pixel_rays_centre_and_top_row():
    cam = Camera("c", np.array([0.0, 1.0, 0.0]), np.array([0.0, 1.0, -1.0]), 90.0)
    view = View.from_camera(cam)
    rays = pixel_rays(view, (3, 3))
    np.testing.assert_allclose(rays[1, 1], [0, 0, -1], atol=1e-12)
    assert rays[0, 1, 1] > 0 and rays[2, 1, 1] < 0  # row 0 looks up
    assert rays[1, 0, 0] < 0 and rays[1, 2, 0] > 0  # column 0 looks left
    # Pixel centre (row 0) at ndc y = 2/3 with tan(45 deg) = 1.
    np.testing.assert_allclose(rays[0, 1], np.array([0, 2 / 3, -1]) / np.linalg.norm([0, 2 / 3, -1]))


def test_straight_down_view_is_rejected():
    with pytest.raises(ValueError, match="straight up or down"):
        View(np.zeros(3), np.array([0.0, -1.0, 0.0])).view_matrix()


def test_clip_range_covers_the_scene_box():
    lo, hi = np.array([-5.0, 0.0, -5.0]), np.array([5.0, 3.0, 5.0])
    eye = np.array([0.0, 1.7, 4.0])
    near, far = clip_range(eye, (lo, hi))
    farthest = np.linalg.norm(np.array([-5.0, 0.0, -5.0]) - eye)
    assert 0 < near < 0.05 and farthest < far < 1.2 * farthest


def test_fly_camera_round_trip_and_controls():
    view = View.from_camera(Camera("c", np.array([0.0, 1.0, 5.0]), np.array([3.0, 2.0, 1.0]), 50.0))
    fly = FlyCamera.from_view(view)
    np.testing.assert_allclose(fly.forward, view.forward, atol=1e-12)
    assert fly.fov_y_deg == 50.0
    straight = FlyCamera(np.zeros(3))
    np.testing.assert_allclose(straight.forward, [0, 0, -1], atol=1e-12)
    straight.look(100, 0)  # mouse right -> turn right (towards +x from -z)
    assert straight.forward[0] > 0
    straight.look(0, 100)  # mouse down (screen y grows down) -> look down
    assert straight.forward[1] < 0
    straight.look(0, 1e6)
    assert straight.pitch == pytest.approx(-math.radians(89.0))
    walker = FlyCamera(np.zeros(3))
    walker.move(1, 0, 0, 2.0)
    np.testing.assert_allclose(walker.position, [0, 0, -2], atol=1e-12)
    walker.move(0, 1, 0, 1.0)
    np.testing.assert_allclose(walker.position, [1, 0, -2], atol=1e-12)
    walker.move(1, 1, 0, math.sqrt(2))  # diagonal input is not faster
    np.testing.assert_allclose(walker.position, [2, 0, -3], atol=1e-12)
    walker.move(0, 0, 0, 5.0)
    np.testing.assert_allclose(walker.position, [2, 0, -3], atol=1e-12)
