"""lab.reflstudy's specular split (docs/reflections.md): its Monte Carlo estimator checked
against closed forms under uniform radiance, where the split sum is exact."""

import numpy as np
import pytest

from baker import brdf
from lab.reflstudy import specular_terms


def _sphere(m: int, seed: int = 0) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(m, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.slow
def test_uniform_radiance_gives_the_directional_albedo():
    """L = 1 everywhere: the specular layer reflects its directional albedo S(v) (the split-sum
    LUT's F0 A + B, itself checked against Monte Carlo in tests/test_brdf.py), and the prefiltered
    radiance is exactly 1."""
    d = _sphere(400_000)
    n = np.array([0.0, 1.0, 0.0])
    for nv, rough in ((0.9, 0.3), (0.4, 0.45), (0.2, 0.7)):
        v = np.array([np.sqrt(1 - nv * nv), nv, 0.0])
        exact, se, pref = specular_terms(d, np.ones(len(d)), n, v, rough)
        s_v = float(np.mean(brdf.specular_albedo(np.array([nv]), np.array([rough]))))
        assert abs(exact - s_v) <= 4 * se + 0.01 * s_v, (nv, rough, exact, s_v, se)
        assert abs(pref - 1.0) < 1e-9


def test_light_below_the_horizon_is_not_reflected():
    """Radiance only from below the surface: the exact term is 0 (n.l <= 0 there), while the split
    sum's prefilter around a grazing R still picks it up (the approximation the study measures)."""
    d = _sphere(200_000, 1)
    n = np.array([0.0, 1.0, 0.0])
    v = np.array([np.sqrt(1 - 0.15 ** 2), 0.15, 0.0])
    lum = (d[:, 1] < 0).astype(np.float64)
    exact, se, pref = specular_terms(d, lum, n, v, 0.5)
    assert exact == 0.0 and se == 0.0
    assert pref > 0.05
