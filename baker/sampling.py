"""Sample patterns and frames (pure numpy, seeded)."""

from __future__ import annotations

import numpy as np


def frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents (t, b) for unit normals n (..., 3); Duff et al. 2017, branchless."""
    x, y, z = n[..., 0], n[..., 1], n[..., 2]
    s = np.where(z >= 0, 1.0, -1.0).astype(n.dtype)
    a = -1.0 / (s + z)
    b = x * y * a
    t = np.stack([1 + s * x * x * a, s * b, -s * x], -1)
    bt = np.stack([b, s + y * y * a, -y], -1)
    return t, bt


def stratified(rng: np.random.Generator, n: int, count: int) -> np.ndarray:
    """(n, count, 2) points in [0, 1)^2: a jittered grid per row of as many strata as fit,
    and plain random points for the remainder."""
    gx = int(np.sqrt(count))
    gy = count // gx
    grid = count - (count - gx * gy)
    ii = np.arange(grid)
    base = np.stack([ii % gx, ii // gx], -1).astype(np.float64) / [gx, gy]
    pts = np.empty((n, count, 2))
    pts[:, :grid] = base[None] + rng.random((n, grid, 2)) / [gx, gy]
    pts[:, grid:] = rng.random((n, count - grid, 2))
    return pts


def uniform_hemisphere(u: np.ndarray) -> np.ndarray:
    """u (..., 2) in [0,1)^2 -> (..., 3) directions, uniform in solid angle on z >= 0 (pdf 1/2pi)."""
    z = u[..., 0]
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = 2 * np.pi * u[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def uniform_cone(u: np.ndarray, cos_max: float) -> np.ndarray:
    """u (..., 2) -> (..., 3) directions uniform in solid angle within the cone cos(theta) >= cos_max around +z."""
    z = 1 - u[..., 0] * (1 - cos_max)
    r = np.sqrt(np.maximum(0.0, 1 - z * z))
    phi = 2 * np.pi * u[..., 1]
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], -1)


def to_world(local: np.ndarray, n: np.ndarray) -> np.ndarray:
    """local (n, k, 3) around +z -> world (n, k, 3) around the unit normals n (n, 3)."""
    t, b = frame(n)
    return local[..., 0:1] * t[:, None] + local[..., 1:2] * b[:, None] + local[..., 2:3] * n[:, None]
