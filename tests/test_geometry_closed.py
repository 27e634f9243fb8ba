"""baker.solids.closed_meshes (and is_closed): a mesh is closed when, with vertices welded by
position within the mesh, every edge is used exactly twice, once each way. The expected answers
are the cases' own: a cube is closed, a cube less one face or with one face turned is not."""

from __future__ import annotations

import numpy as np

from baker.solids import closed_meshes, is_closed

# a unit cube: 8 corners, 12 outward triangles
CUBE_P = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
CUBE_T = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                   [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])


def _unshared(p, t):
    """The same triangles with a vertex of their own at every corner (welded back by position)."""
    return p[t.ravel()], np.arange(t.size).reshape(-1, 3)


def test_closed_and_open_cubes_each_answered_in_one_batch():
    flipped = CUBE_T.copy()
    flipped[0] = flipped[0, ::-1]
    cases = {
        "cube": (CUBE_P, CUBE_T, True),
        "cube, a vertex per corner": (*_unshared(CUBE_P, CUBE_T), True),
        "a face missing": (CUBE_P, CUBE_T[2:], False),
        "one triangle turned": (CUBE_P, flipped, False),
        "a triangle twice": (CUBE_P, np.concatenate([CUBE_T, CUBE_T[:1]]), False),
        "no triangles": (CUBE_P, CUBE_T[:0], False),
        "inside out": (CUBE_P, CUBE_T[:, ::-1], True),
        "moved far away": (CUBE_P + 1000.0, CUBE_T, True),
    }
    got = closed_meshes([(p, t) for p, t, _ in cases.values()])
    for (name, (p, t, want)), g in zip(cases.items(), got, strict=True):
        assert bool(g) is want, name
        assert is_closed(p, t) is want, name


def test_two_open_halves_at_the_same_place_are_not_welded_into_one_closed_mesh():
    halves = [(CUBE_P, CUBE_T[:6]), (CUBE_P, CUBE_T[6:])]
    assert closed_meshes(halves).tolist() == [False, False]
    assert closed_meshes([(CUBE_P, CUBE_T)] + halves + [(CUBE_P, CUBE_T)]).tolist() == [True, False, False, True]
    assert closed_meshes([]).shape == (0,)
