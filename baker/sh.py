"""Real spherical harmonics, bands 0..2, in the order and constants of docs/design.md §3.1.

Order: (0,0), (1,-1), (1,0), (1,1), (2,-2), (2,-1), (2,0), (2,1), (2,2); no Condon-Shortley sign.
Irradiance convolution: Ramamoorthi & Hanrahan 2001, A_hat = (pi, 2pi/3, pi/4) per band.
"""

from __future__ import annotations

import numpy as np

N_COEFFS = 9
BAND = np.array([0, 1, 1, 1, 2, 2, 2, 2, 2])
A_HAT = np.array([np.pi, 2 * np.pi / 3, np.pi / 4])[BAND]  # (9,) cosine-lobe convolution
# the basis' normalisation constants, the one table of them (the numba kernels read them as
# compile-time constants: baker/kernels.py shade_gather, baker/directional.py _hemisphere_moments;
# numba's cache does not see an edit here, so one would need their caches cleared):
# Y00 = K00; Y1-1, Y10, Y11 = K1 (y, z, x); Y2-2, Y2-1, Y21 = K2 (xy, yz, xz); Y20 = K20 (3z^2 - 1);
# Y22 = K22 (x^2 - y^2)
BASIS_CONSTANTS = (0.282095, 0.488603, 1.092548, 0.315392, 0.546274)
K00, K1, K2, K20, K22 = BASIS_CONSTANTS


def basis(dirs: np.ndarray) -> np.ndarray:
    """dirs (..., 3) unit vectors -> (..., 9) real SH basis values Y_lm."""
    x, y, z = dirs[..., 0], dirs[..., 1], dirs[..., 2]
    return np.stack([
        np.full_like(x, K00),
        K1 * y,
        K1 * z,
        K1 * x,
        K2 * x * y,
        K2 * y * z,
        K20 * (3 * z * z - 1),
        K2 * x * z,
        K22 * (x * x - y * y),
    ], axis=-1)


def irradiance(sh: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """sh (..., 9, C) radiance coefficients, normals (..., 3) unit -> (..., C) irradiance E(n)."""
    y = basis(normals) * A_HAT
    return np.einsum("...k,...kc->...c", y, sh)


def project_delta(direction: np.ndarray, value: np.ndarray) -> np.ndarray:
    """Radiance that is a delta of integral `value` (C,) from `direction` (3,) -> (9, C)."""
    return basis(direction)[:, None] * value[None, :]


# The 12 icosahedron vertices form a spherical 5-design: their mean of any polynomial of degree
# <= 5 is its mean over the sphere, and products Y_i Y_j of bands <= 2 have degree 4.
_PHI = (1 + 5 ** 0.5) / 2
_ICO = np.array([[0, a, b * _PHI] for a in (-1, 1) for b in (-1, 1)]
                + [[a, b * _PHI, 0] for a in (-1, 1) for b in (-1, 1)]
                + [[b * _PHI, 0, a] for a in (-1, 1) for b in (-1, 1)], float)
_ICO /= np.linalg.norm(_ICO, axis=1, keepdims=True)
_ICO_Y = basis(_ICO)  # (12, 9)


def rotation_matrices(frames: np.ndarray) -> np.ndarray:
    """frames (n, 3, 3), rows (t, b, n): world = local @ frame -> (n, 9, 9) M with
    c_world = M c_local, i.e. f_world(w) = f_local(frame w).

    M_ij = integral Y_i(w) Y_j(frame w) dw, exact with the icosahedron design (4 pi / 12 weights).
    """
    local_dirs = np.matmul(_ICO.astype(frames.dtype), frames.transpose(0, 2, 1))  # (n, 12, 3) = frame @ w_p
    return np.matmul((_ICO_Y.T * (4 * np.pi / 12)).astype(np.float32), basis(local_dirs).astype(np.float32))
