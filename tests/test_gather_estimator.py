"""The gather's Monte Carlo estimator at few samples: unbiased, with independent per-texel errors.

A plane under a sky that is symmetric about its normal (uniform, or the zenith-horizon gradient
on a floor) has a closed-form irradiance. The baked E(n) of each texel is the estimator
(2 pi / k) sum_s L(mu_s) mu_s over its k stratified uniform-hemisphere rays (mu = cos theta), so
its variance is known from the sampler's layout (baker.sampling.stratified: a jittered grid of
gx = floor(sqrt k) columns in the u coordinate that sets mu, gy = k // gx rows, and k - gx gy
plain random points). The mean over N independent texels is then within 4 sigma / sqrt(N) of
the closed form. A chunk that shares one pattern between its texels fails this by far: every
texel carries the same error (8 samples, seed 0: 0.825 pi L on every texel, -17 sigma).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scenegen import quad, write_scene

from baker import sh
from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.color import LUMINANCE
from baker.scene import load_scene

CAMERA = '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'
UP = np.array([0.0, 1.0, 0.0])


def _stratified_sd(f, k: int, m: int = 4000) -> float:
    """Standard deviation of (1/k) sum_s f(mu_s) for the jittered layout above, mu = u."""
    gx = int(math.isqrt(k))
    gy = k // gx
    var = 0.0
    for c in range(gx):  # the gy samples of column c are uniform in [c, c + 1) / gx
        mu = (c + (np.arange(m) + 0.5) / m) / gx
        var += gy * f(mu).var()
    mu = (np.arange(m * gx) + 0.5) / (m * gx)
    var += (k - gx * gy) * f(mu).var()
    return math.sqrt(var) / k


def _plane(tmp_path, sky: str, samples: int, seed: int, **kw):
    p = write_scene(tmp_path / f"s{samples}_{seed}", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")},
                    f"{sky}[bake]\ntexel_density = 4\nbounces = 0\n" + CAMERA)
    scene = load_scene(p)
    b = read_bake(bake(scene, resolve_config(scene, workers=1, samples=samples, seed=seed, stitch=False, **kw),
                       log=lambda m: None))
    coeffs = b.sh[b.valid]  # (N, 9, 3) the baked texels
    return sh.irradiance(coeffs, np.broadcast_to(UP, (len(coeffs), 3)))


@pytest.mark.parametrize("samples", [8, 32])
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plane_under_uniform_sky_is_unbiased_at_few_samples(tmp_path, samples, seed):
    L = np.array([0.3, 0.4, 0.6])
    e = _plane(tmp_path, f"[sky]\nradiance = {L.tolist()}\n", samples, seed, filter_sigma=0) / (np.pi * L)
    r = e @ LUMINANCE
    sd = _stratified_sd(lambda mu: 2 * mu, samples)  # E / (pi L) = 2 mean(mu): 0.102 at 8, 0.032 at 32
    assert abs(r.mean() - 1) < 4 * sd / math.sqrt(len(r)), (r.mean(), sd, len(r))
    # the texels' errors are independent draws of the estimator, not one shared draw
    assert 0.8 * sd < r.std() < 1.2 * sd, (r.std(), sd)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plane_under_uniform_sky_filtered_at_8_samples(tmp_path, seed):
    # the default gather filter (local quadratic, sigma 1.5) keeps the mean: its weights sum to 1
    L = np.array([0.3, 0.4, 0.6])
    r = (_plane(tmp_path, f"[sky]\nradiance = {L.tolist()}\n", 8, seed) / (np.pi * L)) @ LUMINANCE
    sd = _stratified_sd(lambda mu: 2 * mu, 8)
    assert abs(r.mean() - 1) < 4 * sd / math.sqrt(len(r)), (r.mean(), sd, len(r))
    assert r.std() < 0.6 * sd  # and it does average independent errors


@pytest.mark.parametrize("seed", [0, 1])
def test_floor_under_a_sky_gradient_is_unbiased_at_8_samples(tmp_path, seed):
    # L(mu) = h + (z - h) mu on a floor: E = 2 pi int (h + (z - h) mu) mu dmu = pi (h + 2 z) / 3
    zen, hor = np.array([0.2, 0.3, 0.9]), np.array([0.6, 0.5, 0.4])
    e = _plane(tmp_path, f"[sky]\nzenith = {zen.tolist()}\nhorizon = {hor.tolist()}\n", 8, seed, filter_sigma=0)
    exact = np.pi * (hor + 2 * zen) / 3
    for c in range(3):
        h, z, ex = hor[c], zen[c], exact[c]
        sd = _stratified_sd(lambda mu, h=h, z=z, ex=ex: 2 * np.pi * (h + (z - h) * mu) * mu / ex, 8)
        ratio = e[:, c] / exact[c]
        assert abs(ratio.mean() - 1) < 4 * sd / math.sqrt(len(ratio)), (c, ratio.mean(), sd, len(ratio))
