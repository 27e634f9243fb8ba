"""Real spherical harmonics, bands 0..2, in the order and constants of DESIGN.md section 4.

Order: (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2); no Condon-Shortley sign.
Irradiance convolution: Ramamoorthi & Hanrahan 2001, A_hat = (pi, 2pi/3, pi/4) per band.
"""

from __future__ import annotations

import numpy as np

N_COEFFS = 9
BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
A_HAT = np.array([np.pi, 2 * np.pi / 3, np.pi / 4])[BAND]  # (9,) cosine-lobe convolution
LUMA = np.array([0.2126, 0.7152, 0.0722])  # Rec. 709 luminance weights


def basis(dirs: np.ndarray) -> np.ndarray:
    """dirs (..., 3) unit vectors -> (..., 9) real SH basis values Y_lm."""
    x, y, z = dirs[..., 0], dirs[..., 1], dirs[..., 2]
    return np.stack([
        np.full_like(x, 0.282095),
        0.488603 * y,
        0.488603 * z,
        0.488603 * x,
        1.092548 * x * y,
        1.092548 * y * z,
        0.315392 * (3 * z * z - 1),
        1.092548 * x * z,
        0.546274 * (x * x - y * y),
    ], axis=-1)


def irradiance(sh: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """sh (..., 9, C) radiance coefficients, normals (..., 3) unit -> (..., C) irradiance E(n)."""
    y = basis(normals) * A_HAT
    return np.einsum("...k,...kc->...c", y, sh)


def project_delta(direction: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Radiance that is a delta of integral `value` (C,) from `direction` (3,) -> (9, C)."""
    return basis(direction)[:, None] * value[None, :]


# Directions where a band-limited (l <= 2) function is sampled to rotate it: any 9 directions
# with a well-conditioned basis matrix do (cond ~ 3 for these).
_ROT_DIRS = np.array([
    [0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.7071, 0.7071, 0.0],
    [0.7071, 0.0, 0.7071], [0.0, 0.7071, 0.7071], [-0.7071, 0.0, 0.7071], [0.0, -0.7071, 0.7071],
])
_ROT_DIRS /= np.linalg.norm(_ROT_DIRS, axis=1, keepdims=True)
_ROT_B = basis(_ROT_DIRS)  # (9, 9)


def rotate(coeffs: np.ndarray, frames: np.ndarray) -> np.ndarray:
    """SH given in local frames -> world. coeffs (n, 9, C) of f_local; frames (n, 3, 3) with rows
    (t, b, n), world = local @ frame. Returns (n, 9, C) of f_world(w) = f_local(frame w).

    f_world(frame^T d) = f_local(d) at the 9 directions d: solve Y(frame^T D) c = Y(D) c_local.
    """
    world_dirs = np.einsum("dj,njc->ndc", _ROT_DIRS, frames)  # (n, 9, 3) = D @ frame
    values = np.einsum("dk,nkc->ndc", _ROT_B, coeffs.astype(np.float64))
    return np.linalg.solve(basis(world_dirs), values).astype(np.float32)
