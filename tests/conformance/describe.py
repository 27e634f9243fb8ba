"""What a conformance case expects, computed from its own description with the glTF 2.0
specification's formulas written out here (never through baker/): node transforms (§3.5.3
TRS = T x R x S, quaternions (x, y, z, w)), normals through the inverse transpose, mirrored
winding, strip and fan triangulation (§3.7.2.1), flat normals, KHR_texture_transform, the
v flip to our v-up uv0, sRGB decoding (§3.9.2 / the sRGB EOTF) and normalized integers (§3.11)."""

from __future__ import annotations

import math

import numpy as np


# ---------------------------------------------------------------- transforms
def quat_matrix(q) -> np.ndarray:
    """Unit quaternion (x, y, z, w) -> 3x3 rotation (column vectors)."""
    x, y, z, w = (float(c) for c in q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def axis_angle(axis, angle: float) -> list[float]:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(angle / 2)
    return [float(a[0] * s), float(a[1] * s), float(a[2] * s), math.cos(angle / 2)]


def trs(t=(0, 0, 0), r=(0, 0, 0, 1), s=(1, 1, 1)) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = quat_matrix(r) @ np.diag(np.asarray(s, float))
    m[:3, 3] = t
    return m


def column_major(m: np.ndarray) -> list[float]:
    """4x4 -> glTF node.matrix (16 numbers, column-major)."""
    return [float(v) for v in np.asarray(m, float).T.ravel()]


# ---------------------------------------------------------------- triangles
def unit(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def face_normals(p: np.ndarray) -> np.ndarray:
    """(m, 3, 3) corners -> (m, 3, 3) the flat normal at each corner, (p1 - p0) x (p2 - p0)."""
    n = unit(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]))
    return np.repeat(n[:, None], 3, axis=1)


def strip(n: int) -> np.ndarray:
    """Triangle strip of n vertices -> (n - 2, 3): triangle i = (i, i + 1 + i % 2, i + 2 - i % 2)."""
    return np.array([[i, i + 1 + i % 2, i + 2 - i % 2] for i in range(n - 2)])


def fan(n: int) -> np.ndarray:
    """Triangle fan of n vertices -> (n - 2, 3): triangle i = (i + 1, i + 2, 0)."""
    return np.array([[i + 1, i + 2, 0] for i in range(n - 2)])


def place(matrix: np.ndarray, tri: np.ndarray, positions, normals=None, **attrs) -> dict:
    """Local vertex arrays + triangles (m, 3) under a world matrix -> the expected mesh: corners
    (m, 3, k) of positions, normals (inverse transpose, unit; flat where normals is None) and any
    other per-vertex attribute (uv0, uv1, colors, ... passed through, None kept). A mirroring
    matrix (det < 0) reverses each triangle's winding, so the front stays counter-clockwise."""
    m3 = np.asarray(matrix, float)[:3, :3]
    mirror = np.linalg.det(m3) < 0
    t = np.asarray(tri)[:, [0, 2, 1]] if mirror else np.asarray(tri)
    p = np.asarray(positions, float) @ m3.T + np.asarray(matrix, float)[:3, 3]
    out = {"positions": p[t]}
    if normals is None:
        out["normals"] = face_normals(out["positions"])
    else:
        out["normals"] = unit(np.asarray(normals, float) @ np.linalg.inv(m3))[t]
    for key, value in attrs.items():
        out[key] = None if value is None else np.asarray(value, float)[t]
    return out


def world_tangents(matrix: np.ndarray, tangents) -> np.ndarray:
    """TANGENT (n, 4) -> world: xyz through the linear part (tangents are surface directions),
    unit, w times the sign of the determinant (a mirror flips the bitangent)."""
    m3 = np.asarray(matrix, float)[:3, :3]
    t = np.asarray(tangents, float)
    return np.concatenate([unit(t[:, :3] @ m3.T), t[:, 3:] * np.sign(np.linalg.det(m3))], axis=1)


# ---------------------------------------------------------------- texture coordinates and colour
def v_up(uv) -> np.ndarray:
    """glTF uv (v down, origin top-left) -> our uv0/uv1 (u, 1 - v)."""
    uv = np.asarray(uv, float)
    return np.stack([uv[:, 0], 1.0 - uv[:, 1]], axis=1)


def texture_transform(uv, offset=(0, 0), rotation=0.0, scale=(1, 1)) -> np.ndarray:
    """KHR_texture_transform: uv' = T x R x S x uv, with R = [[cos, sin], [-sin, cos]] (rows).
    The extension's GLSL writes R as mat3(cos, sin, 0, -sin, cos, 0, ...), and its example ("only
    the lower left quadrant, rotated clockwise 90°": offset [0, 1], rotation pi/2, scale 0.5)
    holds for this reading: (u, v) in [0, 1]^2 -> u' = 0.5 v in [0, 0.5], v' = 1 - 0.5 u in [0.5, 1]."""
    uv = np.asarray(uv, float) * np.asarray(scale, float)
    c, s = math.cos(rotation), math.sin(rotation)
    return np.stack([c * uv[:, 0] + s * uv[:, 1], -s * uv[:, 0] + c * uv[:, 1]], axis=1) + np.asarray(offset, float)


def srgb_decode(c) -> np.ndarray:
    c = np.asarray(c, np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def unorm(c, bits: int) -> np.ndarray:
    return np.asarray(c, float) / (2**bits - 1)


def snorm(c, bits: int) -> np.ndarray:
    return np.maximum(np.asarray(c, float) / (2 ** (bits - 1) - 1), -1.0)


def image_rows_v_up(rgba8: np.ndarray) -> np.ndarray:
    """An image as written (row 0 at the top, glTF v = 0) -> row 0 at v_up = 0 (our textures)."""
    return np.ascontiguousarray(np.asarray(rgba8)[::-1])
