"""The directional stage (baker/directional.py): dominant direction, filter, ambient + directional
fit, against closed forms and Monte Carlo, and where the method fails."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from baker import directional as D
from baker import sh
from baker.color import LUMINANCE

UP = np.array([[0.0, 0.0, 1.0]])


def _unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _random_texels(rng, n: int, l00: float):
    """n texels of random SH with a positive constant term l00 and random unit normals ->
    (coeffs (n, 9, 3), normals (n, 3))."""
    coeffs = rng.normal(0, 1, (n, 9, 3))
    coeffs[:, 0] += l00
    return coeffs, _unit(rng.normal(size=(n, 3)))


def _delta(direction, value=(1.0, 1.0, 1.0)):
    return sh.project_delta(_unit(direction), np.asarray(value, float))[None]  # (1, 9, 3)


def _constant(radiance):
    c = np.zeros((1, 9, 3))
    c[0, 0] = D.SQRT_4PI * np.asarray(radiance, float)
    return c


def test_light_from_plus_x_gives_plus_x():
    """docs/design.md §3.1: check the sign numerically (code in the Condon-Shortley convention negates x, y)."""
    for axis in np.eye(3):
        d = D.dominant_direction(_delta(axis), UP)
        assert np.allclose(d[0], axis, atol=1e-6)
    d = D.dominant_direction(_delta([0.3, -0.5, 0.8]), UP)
    assert np.allclose(d[0], _unit([0.3, -0.5, 0.8]), atol=1e-6)


def test_luminance_weighting_prefers_the_bright_green_light():
    coeffs = _delta([1, 0, 0], (0.0, 1.0, 0.0)) + _delta([0, 1, 0], (1.0, 0.0, 0.0))
    d = D.dominant_direction(coeffs, UP)[0]
    assert d[0] > 0.9 and d[1] > 0  # green (0.7152) outweighs red (0.2126): mostly +x


def test_sh_fit_recovers_a_delta_plus_constant_exactly():
    d = _unit([[0.2, 0.3, 0.9]])
    coeffs = 2.5 * _delta(d[0]) + _constant([0.4, 0.5, 0.6])
    a, c = D.fit_sh(coeffs, d)
    assert np.allclose(a, [[0.4, 0.5, 0.6]], atol=1e-9)
    assert np.allclose(c, 2.5, atol=1e-9)


@pytest.mark.parametrize("measure", D.FITS)
def test_uniform_light_is_all_ambient(measure):
    coeffs = _constant([0.3, 0.4, 0.5])
    d = D.dominant_direction(coeffs, UP)
    assert np.allclose(d, UP)  # band 1 is zero: the fallback
    a, c = D.fit(coeffs, d, UP, measure)
    assert np.allclose(a, [[0.3, 0.4, 0.5]], rtol=1e-3) and np.allclose(c, 0, atol=1e-6)


@pytest.mark.slow
def test_irradiance_fit_matches_monte_carlo_nnls():
    """The 2 x 2 normal equations with the quadrature moments against a brute-force NNLS over
    400k uniformly sampled hemisphere normals."""
    rng = np.random.default_rng(3)
    coeffs, normals = _random_texels(rng, 6, 5)
    d = D.dominant_direction(coeffs, normals)
    a, c = D.fit_irradiance(coeffs, d, normals)
    for i in range(len(d)):
        v = _unit(rng.normal(size=(400_000, 3)))
        v[v @ normals[i] < 0] *= -1
        target = np.maximum(sh.irradiance(coeffs[i], v), 0)
        design = np.stack([np.full(len(v), np.pi), np.maximum(v @ d[i], 0)], 1)
        for ch in range(3):
            x, _ = nnls(design, target[:, ch])
            scale = x[0] + x[1] / np.pi  # the texel's light level, so a near-zero part is not judged alone
            assert abs(a[i, ch] - x[0]) < 0.005 * scale
            assert abs(c[i, ch] - x[1]) < 0.005 * scale * np.pi


@pytest.mark.slow
def test_exact_irradiance_fit_preserves_the_normal_and_matches_a_brute_force_search():
    """The constrained fit: pi a + c max(0, n0.d) = E(n0) exactly; its c is the best c on that line
    (a dense grid search over the Monte Carlo objective agrees)."""
    rng = np.random.default_rng(9)
    coeffs, normals = _random_texels(rng, 5, 5)
    d = D.dominant_direction(coeffs, normals)
    e0 = np.maximum(sh.irradiance(coeffs, normals), 0) * rng.uniform(0.9, 1.1, (5, 3))
    a, c = D.fit_irradiance_exact(coeffs, d, normals, e0)
    k = np.maximum(np.sum(normals * d, 1), 0)[:, None]
    assert np.allclose(np.pi * a + c * k, e0, rtol=1e-9) and (a >= 0).all() and (c >= 0).all()
    for i in range(len(d)):
        v = _unit(rng.normal(size=(100_000, 3)))
        v[v @ normals[i] < 0] *= -1
        target = np.maximum(sh.irradiance(coeffs[i], v), 0)[:, 0]
        cos = np.maximum(v @ d[i], 0)
        grid = np.linspace(0, e0[i, 0] / max(k[i, 0], 1e-9), 401)
        cost = [np.mean(((e0[i, 0] - g * k[i, 0]) + g * cos - target) ** 2) for g in grid]
        best = grid[int(np.argmin(cost))]
        assert abs(c[i, 0] - best) < 0.01 * grid[-1] + 2 * (grid[1] - grid[0])


def test_hemisphere_error_matches_monte_carlo():
    rng = np.random.default_rng(4)
    coeffs = rng.normal(0, 1, (1, 9, 3))
    coeffs[:, 0] += 4
    n = UP
    d = D.dominant_direction(coeffs, n)
    a, c = D.fit_irradiance(coeffs, d, n)
    err = D.hemisphere_error(coeffs, n, a, c, d)
    v = _unit(rng.normal(size=(400_000, 3)))
    v[:, 2] = np.abs(v[:, 2])
    target = np.maximum(sh.irradiance(coeffs[0], v), 0)
    model = np.pi * a[0] + c[0] * np.maximum(v @ d[0], 0)[:, None]
    mc = np.sqrt(np.mean((model - target) ** 2)) / np.mean(target)
    assert abs(err - mc) < 0.01 * mc + 1e-4


def test_irradiance_fit_beats_sh_fit_on_its_own_measure():
    rng = np.random.default_rng(5)
    coeffs, normals = _random_texels(rng, 200, 4)
    d = D.dominant_direction(coeffs, normals)
    e_irr = D.hemisphere_error(coeffs, normals, *D.fit_irradiance(coeffs, d, normals), d)
    e_sh = D.hemisphere_error(coeffs, normals, *D.fit_sh(coeffs, d), d)
    assert e_irr < e_sh


# --- where the method fails: finite, bounded, sensible ------------------------------------------

def _check(a, c, d):
    assert np.isfinite(a).all() and np.isfinite(c).all() and np.isfinite(d).all()
    assert (a >= 0).all() and (c >= 0).all()
    assert np.allclose(np.linalg.norm(d, axis=1), 1, atol=1e-6)


@pytest.mark.parametrize("measure", D.FITS)
def test_light_only_from_below_the_horizon(measure):
    coeffs = _delta([0.2, 0.1, -0.97], (3.0, 3.0, 3.0))
    d = D.dominant_direction(coeffs, UP)
    a, c = D.fit(coeffs, d, UP, measure)
    _check(a, c, d)
    assert d[0, 2] < -0.9  # the direction is still the light's
    flat = np.pi * a + c * max(0.0, float(d[0] @ UP[0]))
    e_sh = np.maximum(sh.irradiance(coeffs[0], UP[0]), 0)  # L2 ringing: ~0 but not exactly
    assert (flat <= 3.0 * 0.2).all()  # dark, like the truth (no light above the surface)
    assert np.abs(flat - e_sh).max() < 0.35


@pytest.mark.parametrize("measure", D.FITS)
def test_two_opposite_lights_cancel_band_1(measure):
    coeffs = _delta([1, 0, 0], (2.0, 2.0, 2.0)) + _delta([-1, 0, 0], (2.0, 2.0, 2.0))
    d = D.dominant_direction(coeffs, UP)
    assert np.allclose(d, UP)  # band 1 is exactly zero: falls back to the normal
    a, c = D.fit(coeffs, d, UP, measure)
    _check(a, c, d)


@pytest.mark.parametrize("scale", [1e-30, 1e-12, 1.0, 1e12])
def test_dim_and_bright_texels_scale(scale):
    rng = np.random.default_rng(6)
    coeffs, normals = _random_texels(rng, 50, 4)
    d1 = D.dominant_direction(coeffs, normals)
    a1, c1 = D.fit_irradiance(coeffs, d1, normals)
    d = D.dominant_direction(coeffs * scale, normals)
    a, c = D.fit_irradiance(coeffs * scale, d, normals)
    _check(a, c, d)
    assert np.allclose(d, d1, atol=1e-9)
    assert np.allclose(a, a1 * scale, rtol=1e-6, atol=1e-300) and np.allclose(c, c1 * scale, rtol=1e-6, atol=1e-300)


def test_zero_light_is_finite_and_zero():
    coeffs = np.zeros((3, 9, 3))
    normals = np.eye(3)
    d = D.dominant_direction(coeffs, normals)
    assert np.allclose(d, normals)
    for m in D.FITS:
        a, c = D.fit(coeffs, d, normals, m)
        assert np.all(a == 0) and np.all(c == 0)


def _maps(coeffs_map, labels, sigma):
    """Run directional_texels over every labelled texel of an (H, W, 9, 3) map."""
    h, w = labels.shape
    index = np.flatnonzero(labels.ravel() > 0)
    normals = np.tile(UP, (len(index), 1))
    normal_map = np.zeros((h, w, 3))
    normal_map[..., 2] = 1
    return D.directional_texels(coeffs_map.reshape(-1, 9, 3)[index], normals, index, (w, h), labels > 0,
                                labels, normal_map, sigma)[0], index


def test_filter_blends_within_a_chart_but_not_across_charts():
    h, w = 8, 12
    labels = np.zeros((h, w), np.int32)
    labels[1:7, 1:6] = 1  # chart 1: left half light from +x, right half from +y
    labels[1:7, 7:11] = 2  # chart 2 beside it: light from -x
    coeffs = np.zeros((h, w, 9, 3))
    coeffs[:, :4] = _delta([1, 0, 1])[0]
    coeffs[:, 4:6] = _delta([0, 1, 1])[0]
    coeffs[:, 6:] = _delta([-1, 0, 1])[0]
    out, index = _maps(coeffs, labels, 1.5)
    raw, _ = _maps(coeffs, labels, 0.0)
    dmap = np.zeros((h * w, 3))
    dmap[index] = out["direction"]
    dmap = dmap.reshape(h, w, 3)
    assert np.allclose(np.linalg.norm(out["direction"], axis=1), 1)
    assert dmap[3, 4, 1] > 0.05 and dmap[3, 3, 1] > 0.05  # the chart-1 boundary is blended
    assert np.allclose(dmap[3, 8], _unit([-1, 0, 1]), atol=1e-6)  # chart 2 untouched by chart 1
    assert np.allclose(raw["direction"], raw["direction_unfiltered"])


def test_a_chart_one_texel_wide():
    h, w = 5, 7
    labels = np.zeros((h, w), np.int32)
    labels[2, 1:6] = 1  # a 1 x 5 chart
    labels[0, 3] = 2  # and a single texel chart
    rng = np.random.default_rng(7)
    coeffs = rng.normal(0, 1, (h, w, 9, 3))
    coeffs[..., 0, :] += 4
    out, index = _maps(coeffs, labels, 2.0)
    for name in ("direction", "ambient", "directional"):
        assert np.isfinite(out[name]).all()
    single = list(index).index(3)
    assert np.allclose(out["direction"][single], out["direction_unfiltered"][single])
    _check(out["ambient"], out["directional"], out["direction"])


def test_frames_are_orthonormal_with_n_as_third_column():
    n = _unit(np.random.default_rng(8).normal(size=(100, 3)))
    n[0] = [0, 0, -1]
    n[1] = [0, 0, 1]
    r = D.tangent_frames(n)
    assert np.allclose(np.einsum("nji,njk->nik", r, r), np.eye(3), atol=1e-9)
    assert np.allclose(r[:, :, 2], n)


# --- in the bake ------------------------------------------------------------------------------

@pytest.mark.slow
def test_bake_writes_the_maps_and_a_sunlit_plane_gets_the_sun(tmp_path):
    """A plane under a 40-degree sun and a dim sky: the direction map points at the sun, the pair
    reproduces the irradiance map at the geometric normal, and the maps round-trip through the folder."""
    import math

    from scenegen import quad, write_scene

    from baker.bake import bake, resolve_config
    from baker.bakefolder import MAPS, read_bake
    from baker.scene import load_scene

    th = math.radians(40)
    sun = _unit([math.sin(th), math.cos(th), 0.0])
    toml = (f"[sun]\ndirection = {sun.tolist()}\nirradiance = [3.0, 2.8, 2.5]\nangular_diameter_deg = 1.0\n"
            "[sky]\nradiance = [0.05, 0.06, 0.08]\n[bake]\ntexel_density = 4\nsamples = 64\nbounces = 0\n"
            "light_samples = 16\n"
            '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
    scene = load_scene(write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [4, 4], 1, "ground")}, toml))
    # without the exact-normal constraint, which moves band 1 along the normal (by 0.45 degrees here)
    raw = read_bake(bake(scene, resolve_config(scene, workers=1, exact_normal=False), out=tmp_path / "raw.bake",
                         log=lambda m: None))
    d = _unit(raw.maps["direction"][raw.valid])  # stored as 8 bits a component (bake format 6)
    # band 1 of a delta sun is E Y1(sun); of the upper-hemisphere sky pi L Y1-weight along +y
    lum = LUMINANCE
    expected = _unit(np.array([3.0, 2.8, 2.5]) @ lum * sun + np.pi * np.array([0.05, 0.06, 0.08]) @ lum * np.array([0, 1.0, 0]))
    # 0.1 degrees for the bake, + what 8 bits a component can hold: each rounded by <= 1/255 of
    # the unit range, |error| <= sqrt(3) / 255, at most asin(sqrt(3) / 255) = 0.39 degrees
    assert np.degrees(np.arccos(np.clip(d @ expected, -1, 1))).max() < 0.1 + np.degrees(np.arcsin(np.sqrt(3) / 255))
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    assert set(b.maps) == set(MAPS) and b.valid is not None
    inside = b.valid
    d = _unit(b.maps["direction"][inside])
    flat = np.pi * b.maps["ambient"][inside] + b.maps["directional"][inside] * (d @ np.array([0, 1.0, 0]))[:, None]
    e = b.maps["irradiance"][inside]
    # the default fit preserves the irradiance at the normal: to 2e-3 (half floats), + the stored
    # direction's 8 bits a component: |d.n error| <= |d error| <= sqrt(3) / 255, times c / E <= 1
    assert np.abs(flat / e - 1).max() < 2e-3 + np.sqrt(3) / 255
    assert np.allclose(e, np.array([3.0, 2.8, 2.5]) * math.cos(th) + np.pi * np.array([0.05, 0.06, 0.08]), rtol=0.02)
    stats = b.manifest["stats"]["directional"]
    assert stats["fit"] == "irradiance" and 0 <= stats["hemisphere_rms"] < 0.2


def test_the_stored_direction_uploads_as_the_baked_one(tmp_path):
    """Bake format 6 stores direction maps as 8 bits a component (direction.png), the bytes the
    viewer uploads: a map written and read back uploads bit for bit as the float map it came from
    (so the 3 bytes a texel the storage tables count cost nothing in the image)."""
    from baker.bakefolder import AtlasMesh, read_bake, write_bake
    from viewer.resources import lightmap_upload

    rng = np.random.default_rng(3)
    h, w = 7, 9
    d = _unit(rng.normal(size=(h * w, 3))).reshape(h, w, 3).astype(np.float32)
    sh_map = rng.random((h, w, 9, 3)).astype(np.float32)
    atlas = [AtlasMesh(np.arange(3, dtype=np.int32), np.array([[0, 1, 2]], np.int32),
                       np.array([[0, 0], [1, 0], [0, 1]], np.float32))]
    write_bake(tmp_path / "d.bake", sh_map, atlas, {}, maps={"direction": d, "direction_unfiltered": -d})
    back = read_bake(tmp_path / "d.bake")
    assert (tmp_path / "d.bake" / "direction.png").is_file() and not (tmp_path / "d.bake" / "direction.exr").exists()
    for name, img in (("direction", d), ("direction_unfiltered", -d)):
        assert lightmap_upload(name, back.maps[name])[0] == lightmap_upload(name, img)[0]
        assert np.abs(back.maps[name] - img).max() <= 1 / 255 + 1e-6  # half a step of 2/255
