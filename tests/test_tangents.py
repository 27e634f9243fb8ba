"""baker.tangents: analytic tangent frames on shapes with a known uv parametrisation."""

from __future__ import annotations

import numpy as np
from conftest import box, quad

from baker.scene import Mesh
from baker.tangents import compute_tangents, mesh_tangents


def _frame_ok(t4: np.ndarray, normals: np.ndarray) -> None:
    assert t4.shape == (len(normals), 4) and t4.dtype == np.float32
    assert np.isfinite(t4).all()
    np.testing.assert_allclose(np.linalg.norm(t4[:, :3], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(np.sum(t4[:, :3] * normals, 1), 0.0, atol=1e-5)
    assert set(np.unique(t4[:, 3])) <= {-1.0, 1.0}


def test_plane_tangent_is_dp_du_and_bitangent_dp_dv():
    # conftest.quad: corners c -+ u -+ v with uv (0,0) (1,0) (1,1) (0,1): dp/du = +u, dp/dv = +v.
    m = quad((0, 0, 0), (2, 0, 0), (0, 0, -3), 0)  # normal = u x v = +y
    t4 = compute_tangents(m.positions, m.normals, m.uv0, m.indices)
    _frame_ok(t4, m.normals)
    np.testing.assert_allclose(t4[:, :3], np.tile([1.0, 0, 0], (4, 1)), atol=1e-6)
    b = np.cross(m.normals, t4[:, :3]) * t4[:, 3:]
    np.testing.assert_allclose(b, np.tile([0, 0, -1.0], (4, 1)), atol=1e-6)


def test_mirrored_uv_gives_negative_handedness():
    m = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0)  # normal +z
    uv = m.uv0.copy()
    uv[:, 1] = 1 - uv[:, 1]  # v runs down: dp/dv = -y, while cross(N, T) = +y
    t4 = compute_tangents(m.positions, m.normals, uv, m.indices)
    _frame_ok(t4, m.normals)
    np.testing.assert_allclose(t4[:, :3], np.tile([1.0, 0, 0], (4, 1)), atol=1e-6)
    np.testing.assert_array_equal(t4[:, 3], -1.0)
    mirrored_u = m.uv0.copy()
    mirrored_u[:, 0] = 1 - mirrored_u[:, 0]
    t4 = compute_tangents(m.positions, m.normals, mirrored_u, m.indices)
    np.testing.assert_allclose(t4[:, :3], np.tile([-1.0, 0, 0], (4, 1)), atol=1e-6)
    np.testing.assert_array_equal(t4[:, 3], -1.0)


def test_box_faces_each_get_their_own_du_direction():
    m = box((0, 0, 0), (1, 2, 3), 0)
    t4 = compute_tangents(m.positions, m.normals, m.uv0, m.indices)
    _frame_ok(t4, m.normals)
    # Every face's uv follows (a, b) with a x b = normal: T = a, w = +1.
    for f in range(6):
        p = m.positions[4 * f : 4 * f + 4]
        a = (p[1] - p[0]) / np.linalg.norm(p[1] - p[0])
        np.testing.assert_allclose(t4[4 * f : 4 * f + 4, :3], np.tile(a, (4, 1)), atol=1e-6)
    np.testing.assert_array_equal(t4[:, 3], 1.0)


def test_cylinder_tangent_follows_the_circumference():
    # u = angle / 2 pi around +y, v = height: T = d p / d phi direction (-sin, 0, cos), B = +y.
    k, rings = 32, 3
    phi = np.linspace(0, 2 * np.pi, k + 1)  # seam duplicated, as a uv-mapped mesh has it
    y = np.linspace(0, 2, rings)
    P, Y = np.meshgrid(phi, y)
    pos = np.stack([np.cos(P), Y, np.sin(P)], -1).reshape(-1, 3)
    nrm = np.stack([np.cos(P), np.zeros_like(P), np.sin(P)], -1).reshape(-1, 3)
    uv = np.stack([P / (2 * np.pi), Y / 2], -1).reshape(-1, 2)
    idx = []
    for r in range(rings - 1):
        for i in range(k):
            a, b, c, d = r * (k + 1) + i, r * (k + 1) + i + 1, (r + 1) * (k + 1) + i + 1, (r + 1) * (k + 1) + i
            idx += [(a, c, b), (a, d, c)]  # winding does not matter to tangents
    t4 = compute_tangents(pos, nrm, uv, np.array(idx))
    _frame_ok(t4, nrm)
    want = np.stack([-np.sin(P), np.zeros_like(P), np.cos(P)], -1).reshape(-1, 3)
    assert np.sum(t4[:, :3] * want, 1).min() > 0.995  # faceted: within the half-facet angle
    b = np.cross(nrm, t4[:, :3]) * t4[:, 3:]
    assert b[:, 1].min() > 0.999


def test_degenerate_input_stays_finite():
    pos = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 5], [5, 5, 5], [5, 5, 5], [9, 9, 9]], np.float32)
    nrm = np.array([[0, 0, 1]] * 3 + [[0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 0, 1]], np.float32)
    uv = np.array([[0, 0], [0, 0], [0, 0], [0, 0], [1, 0], [0, 1], [0.5, 0.5]], np.float32)  # zero uv area
    idx = np.array([[0, 1, 2], [3, 4, 5], [0, 0, 1]])  # zero-area triangles too; vertex 6 unused
    t4 = compute_tangents(pos, nrm, uv, idx)
    assert np.isfinite(t4).all()
    np.testing.assert_allclose(np.linalg.norm(t4[:, :3], axis=1), 1.0, atol=1e-5)
    np.testing.assert_allclose(t4[:3, :3] @ [0, 0, 1.0], 0.0, atol=1e-6)  # still perpendicular to n
    empty = compute_tangents(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 3), int))
    assert empty.shape == (0, 4)


def test_mesh_tangents_prefers_the_loaders():
    m = quad((0, 0, 0), (1, 0, 0), (0, 1, 0), 0)
    given = np.tile([0.0, 1.0, 0.0, -1.0], (4, 1)).astype(np.float32)
    m2 = Mesh(m.name, m.positions, m.normals, m.indices, 0, m.uv0)
    m2.tangents = given
    np.testing.assert_array_equal(mesh_tangents(m2), given)
    np.testing.assert_allclose(mesh_tangents(m)[:, :3], np.tile([1.0, 0, 0], (4, 1)), atol=1e-6)
    no_uv = Mesh(m.name, m.positions, m.normals, m.indices, 0, None)
    assert np.isfinite(mesh_tangents(no_uv)).all()
