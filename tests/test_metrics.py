"""Sanity of the image metrics (viewer/metrics.py): zero on identical images, exact values on
known perturbations, one tonemap for both images, and the comparison files."""

from __future__ import annotations

import numpy as np
import pytest

from viewer import metrics
from viewer.metrics import (
    box_downsample,
    compare_images,
    flip,
    flip_with_map,
    heat_image,
    luminance,
    noise_floor,
    relative_mae,
    relative_mse,
    relative_mse_debiased,
    signed_difference_image,
    write_comparison,
)


def image(seed: int = 0, shape=(48, 64)) -> np.ndarray:
    """A smooth HDR test image with an edge, values up to ~4."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0 : shape[0], 0 : shape[1]] / max(shape)
    base = 0.2 + 2.0 * x[..., None] * np.array([1.0, 0.8, 0.5]) + (y > 0.4)[..., None] * 1.5
    return (base * (1 + 0.05 * rng.standard_normal(shape + (1,)))).astype(np.float32)


def test_luminance_weights():
    assert luminance(np.ones((1, 1, 3)))[0, 0] == pytest.approx(1.0)
    np.testing.assert_allclose(luminance(np.eye(3)[None]), [[0.2126, 0.7152, 0.0722]])


def test_identical_images_score_zero():
    ref = image()
    r = compare_images(ref, ref.copy())
    assert r["rel_mae"] == 0.0 and r["rel_mse"] == 0.0 and r["flip_mean"] == 0.0
    assert r["flip_map"].shape == ref.shape[:2] and r["flip_map"].max() == 0.0


def test_known_scaling():
    ref = image()
    assert relative_mae(1.1 * ref, ref) == pytest.approx(0.1, rel=1e-6)
    assert relative_mae(0.9 * ref, ref) == pytest.approx(0.1, rel=1e-6)
    assert relative_mse(1.1 * ref, ref) == pytest.approx(0.01, rel=1e-6)


def test_relative_mae_is_luminance_weighted_sum():
    ref = np.ones((2, 2, 3), np.float32)
    ours = ref.copy()
    ours[0, 0] = 3.0  # one pixel 2 too bright out of a total luminance of 4
    assert relative_mae(ours, ref) == pytest.approx(0.5)
    assert relative_mse(ours, ref) == pytest.approx(1.0)


def test_flip_grows_with_error_and_uses_one_tonemap():
    ref = image()
    small = compare_images(1.05 * ref, ref)["flip_mean"]
    large = compare_images(1.5 * ref, ref)["flip_mean"]
    assert 0.0 < small < large < 1.0
    seen = []

    def tm(img):
        seen.append(img)
        return np.clip(img / 4.0, 0, 1)

    compare_images(1.5 * ref, ref, tonemap=tm)
    assert len(seen) == 2  # both images through the same callable


def test_flip_direct_and_shape_checks():
    a = np.full((16, 16, 3), 0.5, np.float32)
    mean, err = flip_with_map(a, a)
    assert mean == 0.0 and err.shape == (16, 16)
    assert flip(a * 0.5, a) == pytest.approx(flip_with_map(a * 0.5, a)[0]) and flip(a * 0.5, a) > 0
    with pytest.raises(ValueError, match="must both be"):
        relative_mae(a, a[:8])
    with pytest.raises(ValueError, match="NaN"):
        compare_images(np.full_like(a, np.nan), a)


def test_default_tonemap_is_aces_srgb():
    tm = metrics.default_tonemap(1.0)
    out = tm(np.array([[[0.0, 0.18, 100.0]]]))
    assert out.dtype == np.float32 and out.min() >= 0.0 and out.max() <= 1.0
    assert out[0, 0, 0] == 0.0 and out[0, 0, 2] == pytest.approx(1.0, abs=2e-3)
    # mid grey 0.18 -> ACES fit 0.2666 -> sRGB 0.5548 (Narkowicz 2015 curve)
    assert out[0, 0, 1] == pytest.approx(0.5548, abs=2e-3)
    assert metrics.default_tonemap(2.0)(np.full((1, 1, 3), 0.09))[0, 0, 0] == pytest.approx(out[0, 0, 1], abs=1e-6)


def test_default_tonemap_matches_the_png_tonemap():
    from viewer.tonemap import tonemap

    x = image() * 1.7
    png = tonemap(x, 0.8).astype(np.float64) / 255.0
    np.testing.assert_allclose(metrics.default_tonemap(0.8)(x), png, atol=0.5 / 255 + 1e-6)


def test_noise_floor_between_noisy_copies():
    rng = np.random.default_rng(3)
    truth = image()
    a = truth * (1 + 0.02 * rng.standard_normal(truth.shape[:2] + (1,)))
    b = truth * (1 + 0.02 * rng.standard_normal(truth.shape[:2] + (1,)))
    nf = noise_floor(a.astype(np.float32), b.astype(np.float32))
    # |N(0, s) - N(0, s)| has mean 2 s / sqrt(pi): 0.0226 for s = 0.02
    assert nf["rel_mae"] == pytest.approx(2 * 0.02 / np.sqrt(np.pi), rel=0.1)
    assert nf["flip_mean"] < 0.1


def test_heat_and_difference_images():
    err = np.linspace(0, 1, 12).reshape(3, 4)
    heat = heat_image(err)
    assert heat.shape == (3, 4, 3) and heat.dtype == np.uint8
    assert heat[0, 0].sum() < heat[-1, -1].sum()  # magma: dark at 0, bright at 1
    ref = np.ones((2, 2, 3))
    ours = ref.copy()
    ours[0, 0] = 2.0
    ours[1, 1] = 0.0
    diff, scale = signed_difference_image(ours, ref, scale=1.0)
    assert scale == 1.0
    assert diff[0, 0, 0] > diff[0, 0, 2]  # brighter -> red
    assert diff[1, 1, 2] > diff[1, 1, 0]  # darker -> blue
    assert abs(int(diff[0, 1, 0]) - int(diff[0, 1, 2])) < 8  # equal -> near white


def test_write_comparison(tmp_path):
    ref = image()
    ours = 1.1 * ref
    result = compare_images(ours, ref)
    paths = write_comparison(tmp_path / "out", "cornell_front", ours, ref, result)
    assert set(paths) == {"ref_png", "ref_exr", "ours_png", "flip_png", "diff_png"}
    for p in paths.values():
        assert p.is_file() and p.stat().st_size > 0
    assert not list((tmp_path / "out").glob(".*"))  # no temporary files left behind
    from PIL import Image

    assert Image.open(paths["flip_png"]).size == (64, 48)
    from viewer.imageio import read_exr

    back, _ = read_exr(paths["ref_exr"])
    np.testing.assert_array_equal(back, ref)


def test_debiased_mse_removes_reference_noise():
    rng = np.random.default_rng(5)
    truth = image(shape=(96, 128))
    ours = truth * 1.03  # a 3 % bias: relative MSE 9e-4 against the truth
    noisy = [truth * (1 + 0.1 * rng.standard_normal(truth.shape[:2] + (1,))) for _ in range(2)]
    assert relative_mse(ours, noisy[0]) > 5 * 9e-4  # the noise (1e-2) swamps the bias
    assert relative_mse_debiased(ours, *noisy) == pytest.approx(9e-4, rel=0.3)


def test_block_metrics_average_noise_away():
    rng = np.random.default_rng(6)
    truth = image(shape=(96, 128))
    a, b = (truth * (1 + 0.08 * rng.standard_normal(truth.shape[:2] + (1,))) for _ in range(2))
    full = noise_floor(a, b)["rel_mae"]
    blocked = noise_floor(a, b, block=4)
    assert blocked["block"] == 4 and blocked["rel_mae"] == pytest.approx(full / 4, rel=0.15)
    assert compare_images(1.1 * truth, truth, block=4)["rel_mae"] == pytest.approx(0.1, rel=1e-6)
    assert box_downsample(np.ones((5, 6, 3)), 2).shape == (2, 3, 3)
