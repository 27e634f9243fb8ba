"""Object placement matrices: right-handed rotations about an axis (as Mitsuba's rotate()) or
about +Y, and the 4x4 affine translate(T) * R * scale(S) that MeshBuilder and the Cornell box's
to_world transforms use."""

from __future__ import annotations

import math

import numpy as np


def rot_axis(axis, deg):
    """Right-handed rotation matrix (counter-clockwise about axis), like Mitsuba's rotate()."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    x, y, z = a
    return np.array(
        [
            [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
        ]
    )


def rot_y(deg):
    return rot_axis([0, 1, 0], deg)


def affine(R=None, T=(0, 0, 0), S=(1, 1, 1)):
    """4x4 matrix translate(T) * R * scale(S)."""
    M = np.eye(4)
    M[:3, :3] = (np.eye(3) if R is None else np.asarray(R)) @ np.diag(np.broadcast_to(np.asarray(S, float), 3))
    M[:3, 3] = T
    return M
