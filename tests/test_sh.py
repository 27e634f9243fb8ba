"""SH basis, projection and irradiance against Monte Carlo estimates."""

import numpy as np
import pytest

from baker import sh

N_MC = 2_000_000


def _sphere(n: int, seed: int = 1) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _project_mc(f, dirs: np.ndarray) -> np.ndarray:
    """Monte Carlo L_lm = integral f Y_lm over the sphere, uniform pdf 1/(4 pi)."""
    return 4 * np.pi * (sh.basis(dirs) * f(dirs)[:, None]).mean(0)


@pytest.mark.slow
def test_basis_is_orthonormal():
    d = _sphere(N_MC)
    y = sh.basis(d)
    gram = 4 * np.pi * (y.T @ y) / len(d)
    assert np.abs(gram - np.eye(9)).max() < 0.01


def test_light_from_plus_x_projects_onto_L11():
    # docs/design.md §3.1: Y11 = 0.488603 x, so a light from +x has a positive L11 and zero L1-1, L10
    c = sh.project_delta(np.array([1.0, 0, 0]), np.array([1.0]))[:, 0]
    assert c[3] > 0.48 and abs(c[1]) < 1e-9 and abs(c[2]) < 1e-9


@pytest.mark.slow
def test_irradiance_of_band_limited_radiance_matches_monte_carlo():
    # band-limited radiance: the A_hat convolution is exact, so only MC noise remains
    f = lambda d: 1.0 + 0.6 * d[:, 1] - 0.3 * d[:, 0] + 0.4 * (d[:, 0] ** 2 - d[:, 1] ** 2) + 0.2 * d[:, 1] * d[:, 2]
    d = _sphere(N_MC)
    coeffs = _project_mc(f, d)
    normals = _sphere(20, seed=7)
    e_sh = sh.irradiance(coeffs[:, None], normals)[:, 0]
    e_mc = np.array([(2 * np.pi * f(h) * (h @ n)).mean() for n, h in ((n, _hemisphere(n, 400_000)) for n in normals)])
    assert np.abs(e_sh / e_mc - 1).max() < 0.01


def test_irradiance_of_a_narrow_light_is_cosine_law():
    # a delta light of integral 1 from d gives E(n) ~= max(0, n.d) up to the L2 truncation (~10% at worst)
    d = np.array([0.0, 1.0, 0.0])
    c = sh.project_delta(d, np.array([1.0]))
    e = sh.irradiance(c, np.array([0.0, 1.0, 0.0]))[0]
    assert abs(e - 1.0) < 0.13  # L2 reconstructs a cosine lobe's peak as 0.886 + 0.2.. (exact value below)
    expected = np.pi * 0.282095 ** 2 + 2 * np.pi / 3 * 0.488603 ** 2 + np.pi / 4 * (0.315392 * 2) ** 2
    assert abs(e - expected) < 1e-5


def _hemisphere(n: np.ndarray, count: int) -> np.ndarray:
    d = _sphere(count, seed=3)
    return np.where((d @ n)[:, None] < 0, -d, d)
