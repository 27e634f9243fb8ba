"""The compiled chart filter and dilation (baker/postkernels.py) against the numpy versions they
replaced (baker.post.chart_filter_reference, dilate_reference)."""

from __future__ import annotations

import numpy as np
import pytest

from baker import post


def _charts(seed: int, h: int = 37, w: int = 53, c: int = 30, dtype=np.float32):
    """A map of rectangular charts (some 1-2 texels wide, where the quadratic fit is ill-posed),
    with rejected texels inside them, a crease (two normals) in some charts, and random values."""
    rng = np.random.default_rng(seed)
    labels = np.zeros((h, w), np.int32)
    normals = np.zeros((h, w, 3), np.float32)
    lab = 0
    y = 1
    while y < h - 2:
        x = 1
        ch = int(rng.integers(1, 12))
        while x < w - 2:
            cw = int(rng.integers(1, 15))
            lab += 1
            labels[y:y + ch, x:x + cw] = lab
            n = rng.normal(size=3)
            normals[y:y + ch, x:x + cw] = n / np.linalg.norm(n)
            if cw > 4 and rng.random() < 0.5:  # a crease down the chart: its right part turned
                m = n + rng.normal(size=3) * 0.8
                normals[y:y + ch, x + cw // 2:x + cw] = m / np.linalg.norm(m)
            x += cw + 2
        y += ch + 2
    normals += rng.normal(size=normals.shape).astype(np.float32) * 0.05 * (labels > 0)[..., None]
    norm = np.linalg.norm(normals, axis=2, keepdims=True)
    normals = np.where(norm > 0, normals / np.maximum(norm, 1e-30), 0).astype(np.float32)
    valid = (labels > 0) & (rng.random((h, w)) > 0.1)
    img = (rng.random((h, w, c)) * (labels > 0)[..., None]).astype(dtype)
    return img, valid, labels, normals


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("order", [0, 2])
@pytest.mark.parametrize("sigma", [0.7, 1.5, 2.5])
def test_chart_filter_matches_reference(seed, order, sigma):
    img, valid, labels, normals = _charts(seed)
    post._QUADRATIC_CACHE.clear()
    want = post.chart_filter_reference(img, valid, labels, normals, sigma, order=order)
    got = post.chart_filter(img, valid, labels, normals, sigma, order=order)
    assert got.dtype == want.dtype and got.shape == want.shape
    assert np.array_equal(got[~valid], img[~valid])  # only valid texels change
    assert not np.array_equal(got[valid], img[valid])  # the filter did something
    # float32 rounding: both accumulate in float64 and round to float32 once; the weights are the
    # same float32 powers of float32 cosines, summed in another order: 2 float32 ulps (2^-23
    # relative) of the values (in [0, 1]). Measured: equal to the bit on these cases.
    np.testing.assert_allclose(got, want, rtol=2.0**-22, atol=2.0**-23)


def test_chart_filter_order2_cached_weights_match():
    """A second call on the same charts uses the cached regression weights: the same result."""
    img, valid, labels, normals = _charts(3)
    post._QUADRATIC_CACHE.clear()
    first = post.chart_filter(img, valid, labels, normals, 1.5, order=2)
    again = post.chart_filter(img * 2, valid, labels, normals, 1.5, order=2)
    np.testing.assert_allclose(again, 2 * first, rtol=1e-6, atol=1e-7)


def test_chart_filter_preserves_quadratics():
    """Order 2 reproduces a quadratic ramp inside a wide flat chart exactly (the fit's purpose)."""
    h, w = 20, 24
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float64)
    img = (1 + 0.1 * xx + 0.05 * yy + 0.01 * xx * yy - 0.02 * yy * yy)[..., None].astype(np.float32)
    labels = np.ones((h, w), np.int32)
    normals = np.zeros((h, w, 3), np.float32)
    normals[..., 2] = 1
    valid = np.ones((h, w), bool)
    got = post.chart_filter(img, valid, labels, normals, 1.5, order=2)
    np.testing.assert_allclose(got, img, rtol=2e-5, atol=1e-6)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(), (3,), (9, 3)])
def test_dilate_matches_reference_exactly(dtype, shape):
    img, valid, labels, _ = _charts(4, c=1, dtype=dtype)
    rng = np.random.default_rng(5)
    img = rng.random((*valid.shape, *shape)).astype(dtype) * np.reshape(valid, valid.shape + (1,) * len(shape))
    for rings in (1, 3, post.DILATE_RINGS, 40):
        want, want_valid = post.dilate_reference(img, valid, rings)
        got, got_valid = post.dilate(img, valid, rings)
        assert got.dtype == want.dtype and got.shape == want.shape
        assert np.array_equal(got_valid, want_valid)
        assert np.array_equal(got, want)  # same neighbours, same order, same precision
    assert got_valid.all() and not valid.all()  # 40 rings filled the whole map


def test_dilate_leaves_inputs_and_valid_texels():
    img, valid, _, _ = _charts(6, c=3)
    before, vb = img.copy(), valid.copy()
    out, grown = post.dilate(img, valid)
    assert np.array_equal(img, before) and np.array_equal(valid, vb)
    assert np.array_equal(out[valid], img[valid])
    assert grown.sum() > valid.sum()


def test_directional_moments_of_a_subset_are_its_rows():
    """directional_texels computes the hemisphere moments once and hands the valid texels' rows to
    hemisphere_error: the same error as the moments computed on those texels alone."""
    from baker import directional, sh

    rng = np.random.default_rng(7)
    n = 300
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    coeffs = rng.normal(size=(n, 9, 3)) * 0.2
    coeffs[:, 0] += 1.0
    d = directional.dominant_direction(coeffs, normals)
    e0 = np.maximum(sh.irradiance(coeffs, normals), 0.0)
    g, e = directional._moments(coeffs, d, normals)
    a, c = directional.fit(coeffs, d, normals, "irradiance", e0, moments=(g, e))
    a2, c2 = directional.fit(coeffs, d, normals, "irradiance", e0)
    assert np.array_equal(a, a2) and np.array_equal(c, c2)
    ok = rng.random(n) > 0.3
    want = directional.hemisphere_error(coeffs[ok], normals[ok], a[ok], c[ok], d[ok])
    got = directional.hemisphere_error(coeffs[ok], normals[ok], a[ok], c[ok], d[ok], moments=(g[ok], e[ok]))
    assert got == want and want > 0
