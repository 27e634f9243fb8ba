"""baker/brdf.py's tables on their own: the (A, B, C) split-sum table and the hemispherical means
the baker bounces, each against Monte Carlo over the hemisphere of random directions evaluated
through the pointwise model (brdf.specular, brdf.diffuse; tests/test_brdf_appendix_b.py holds
those to glTF 2.0 Appendix B).

The Monte Carlo draws light directions from an even mixture of the cosine distribution and the
GGX half-vector distribution (defensive sampling: the pdf is the mixture's, so the estimator is
unbiased for any lobe, while the GGX half keeps the variance low); seeded. Each check allows 4
standard errors of its own estimate (asserted to be below 1 % of the value, so that a pass means
something) plus 1e-3 relative for the table's quadrature error (measured below 7e-4 absolute at
the sharpest, most grazing corner, far less at these entries).
"""

from __future__ import annotations

import numpy as np
import pytest

from baker import brdf

MC_SAMPLES = 1 << 18  # per estimate


def cosine_directions(rng, n: int) -> np.ndarray:
    """(n, 3) unit vectors around +z with pdf cos / pi (Malley's method)."""
    u1, u2 = rng.uniform(size=n), rng.uniform(size=n)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    return np.stack([r * np.cos(phi), r * np.sin(phi), np.sqrt(np.maximum(1 - u1, 0.0))], -1)


def mixture_directions(rng, v, a: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) light directions around n = +z for views v (3,) or (n, 3), half from the cosine
    distribution and half reflected about GGX half vectors (alpha a), and their mixture pdf (n,)."""
    v = np.broadcast_to(np.asarray(v, np.float64), (n, 3))
    x, phi = rng.uniform(size=n), 2 * np.pi * rng.uniform(size=n)
    ct = np.sqrt((1 - x) / (1 + (a * a - 1) * x))
    st = np.sqrt(np.maximum(1 - ct * ct, 0.0))
    h = np.stack([st * np.cos(phi), st * np.sin(phi), ct], -1)
    reflected = 2 * np.sum(v * h, -1, keepdims=True) * h - v
    wi = np.where((rng.uniform(size=n) < 0.5)[:, None], cosine_directions(rng, n), reflected)
    hv = wi + v
    hv /= np.maximum(np.linalg.norm(hv, axis=-1, keepdims=True), 1e-12)
    vh = np.sum(v * hv, -1)
    p_ggx = np.where(vh > 0, brdf.ggx_d(hv[:, 2], a) * hv[:, 2] / (4 * np.maximum(vh, 1e-12)), 0.0)
    # a light direction below the surface (f = 0 there) may have pdf 0: keep 0 / pdf finite
    return wi, np.maximum(0.5 * np.maximum(wi[:, 2], 0.0) / np.pi + 0.5 * p_ggx, 1e-300)


def assert_mc(mc: np.ndarray, want: float, what: str) -> None:
    mean, err = float(mc.mean()), float(mc.std() / np.sqrt(len(mc)))
    assert err < 0.01 * abs(want), f"{what}: standard error {err:.2e} too large for the test to mean anything"
    assert abs(mean - want) < 4 * err + 1e-3 * abs(want), f"{what}: MC {mean:.5f} +- {err:.1e}, table {want:.5f}"


# ---------------------------------------------------------------- Fresnel
def test_fresnel_mixes_the_dielectric_and_the_metal():
    c = np.linspace(-1, 1, 21)
    albedo = np.array([0.9, 0.6, 0.2])
    w = (1 - np.abs(c)) ** 5
    np.testing.assert_allclose(brdf.fresnel(c), 0.04 + 0.96 * w, rtol=1e-12)
    np.testing.assert_allclose(brdf.fresnel(c, 1.0, albedo), albedo + (1 - albedo) * w[:, None], rtol=1e-12)
    half = brdf.fresnel(c, 0.5, albedo)
    np.testing.assert_allclose(half, 0.5 * (0.04 + 0.96 * w[:, None]) + 0.5 * (albedo + (1 - albedo) * w[:, None]))
    with pytest.raises(ValueError, match="albedo"):
        brdf.fresnel(c, 0.5)


def test_specular_is_the_lobe_times_the_fresnel():
    rng = np.random.default_rng(1)
    n = np.tile([0.0, 0.0, 1.0], (200, 1))
    wi, v = cosine_directions(rng, 200), cosine_directions(rng, 200)
    h = (wi + v) / np.linalg.norm(wi + v, axis=-1, keepdims=True)
    vh = np.sum(v * h, -1)
    r, m, albedo = rng.uniform(0, 1, 200), rng.uniform(0, 1, 200), rng.uniform(0, 1, (200, 3))
    lobe = brdf.specular_brdf(n, wi, v, r)
    np.testing.assert_allclose(brdf.specular(n, wi, v, r, m, albedo), lobe[:, None] * brdf.fresnel(vh, m, albedo),
                               rtol=1e-12)
    np.testing.assert_allclose(brdf.specular(n, wi, v, r, m, albedo), brdf.specular(n, v, wi, r, m, albedo), rtol=1e-12)


# ---------------------------------------------------------------- the split-sum table
@pytest.mark.parametrize("i_nv, i_r", [(4, 12), (16, 15), (28, 22), (20, 31), (1, 3)])
def test_lut_matches_monte_carlo_directional_albedo(i_nv, i_r):
    # Texel centres, where the bilinear lookup returns the stored quadrature exactly.
    lut = brdf.specular_lut()
    nv, r = (i_nv + 0.5) / brdf.SPEC_LUT_SIZE, (i_r + 0.5) / brdf.SPEC_LUT_SIZE
    a, b, c = brdf.lut_lookup(lut, nv, r)
    rng = np.random.default_rng(100 + i_nv)
    v = np.array([np.sqrt(1 - nv * nv), 0.0, nv])
    n = np.array([0.0, 0.0, 1.0])
    wi, pdf = mixture_directions(rng, v, float(brdf.alpha(r)), MC_SAMPLES)
    # estimator f nl / pdf, f from brdf.specular_brdf (not the table's quadrature)
    unit_f = brdf.specular_brdf(n, wi, v, r) * np.maximum(wi[:, 2], 0.0) / pdf
    h = (wi + v) / np.linalg.norm(wi + v, axis=-1, keepdims=True)
    w = (1 - np.clip(h @ v, 0, 1)) ** 5
    assert_mc(unit_f * (1 - w), a, f"A at n.v {nv:.3f}, roughness {r:.3f}")
    assert_mc(unit_f * w, b, "B")
    # C = 1/pi int w nl dl: cosine-distributed light directions, estimator w
    cos_l = cosine_directions(rng, MC_SAMPLES)
    h = (cos_l + v) / np.linalg.norm(cos_l + v, axis=-1, keepdims=True)
    assert_mc((1 - np.clip(h @ v, 0, 1)) ** 5, c, "C")
    # and the combinations the shaders use
    albedo = np.array([0.9, 0.5, 0.1])
    s = brdf.specular_albedo(nv, r, 0.4, albedo, lut)
    np.testing.assert_allclose(s, 0.6 * (0.04 * a + b) + 0.4 * (albedo * a + b), rtol=1e-6)
    np.testing.assert_allclose(brdf.diffuse_albedo_weight(nv, 0.4, lut), 0.6 * (1 - 0.04 * (1 - c) - c), rtol=1e-6)


def test_diffuse_fresnel_mean_closed_form_at_normal_incidence():
    # v = n: v.h = cos(theta / 2) = s, cos theta = 2 s^2 - 1, so C(1) = 2 int_{1/sqrt2}^1 (1 - s)^5
    # (2 s^2 - 1) 4 s ds, a polynomial integral (exact with numpy's polynomial class)
    p = np.polynomial.Polynomial
    poly = 8 * p([1, -1]) ** 5 * p([-1, 0, 2]) * p([0, 1])
    antider = poly.integ()
    want = antider(1.0) - antider(1 / np.sqrt(2))
    assert brdf.diffuse_fresnel_mean([1.0])[0] == pytest.approx(want, rel=1e-9)
    # and it falls from grazing (light from the far side, v.h -> 0) to normal incidence
    c = brdf.diffuse_fresnel_mean(np.linspace(0, 1, 33))
    assert np.all(np.diff(c) < 0) and c[0] < 0.03


def test_lut_layout_and_channels():
    lut = brdf.specular_lut()
    assert lut.shape == (brdf.SPEC_LUT_SIZE, brdf.SPEC_LUT_SIZE, brdf.LUT_CHANNELS) and lut.dtype == np.float32
    assert np.all(lut >= 0)
    assert np.all(lut[..., 0] + lut[..., 1] <= 1.0 + 1e-5)  # single scattering loses energy, never makes it
    np.testing.assert_array_equal(lut[..., 2], np.broadcast_to(lut[0, :, 2], lut.shape[:2]))  # C: rows equal
    # rows are roughness, columns n.v
    j, i = 5, 20
    want = brdf.specular_albedo_terms([(i + 0.5) / brdf.SPEC_LUT_SIZE], [(j + 0.5) / brdf.SPEC_LUT_SIZE])[0]
    np.testing.assert_allclose(lut[j, i], want, rtol=1e-6)


# ---------------------------------------------------------------- hemispherical means
@pytest.mark.parametrize("roughness, metallic", [(0.35, 0.0), (0.7, 0.0), (0.5, 0.6)])
def test_hemispherical_albedo_matches_monte_carlo(roughness, metallic):
    # 2 int S(mu) mu dmu = 1 / pi int int f nl nv dl dv: v cosine-weighted (pdf nv / pi), then l
    # from the mixture: estimator f nl / pdf(l)
    rng = np.random.default_rng(int(roughness * 100))
    v = cosine_directions(rng, MC_SAMPLES)
    wi, pdf = mixture_directions(rng, v, float(brdf.alpha(roughness)), MC_SAMPLES)
    n = np.array([0.0, 0.0, 1.0])
    albedo = np.array([0.95, 0.6, 0.25]) if metallic else None
    weight = np.maximum(wi[:, 2], 0.0) / pdf
    f = brdf.specular(n, wi, v, roughness, metallic, albedo)
    mc = f * (weight[:, None] if f.ndim == 2 else weight)
    got = brdf.hemispherical_albedo([roughness], metallic, albedo)
    if albedo is None:
        assert got.shape == (1,)
        assert_mc(mc, got[0], f"hemispherical albedo, roughness {roughness}")
    else:
        assert got.shape == (1, 3)
        for c in range(3):
            assert_mc(mc[:, c], got[0, c], f"hemispherical albedo, roughness {roughness}, channel {c}")
    # the diffuse base under the same incidence, through brdf.diffuse (albedo 1)
    base = brdf.diffuse(n, wi, v, np.ones(3), metallic)[:, 0] * weight
    assert_mc(base, float(brdf.hemispherical_diffuse(metallic)), "hemispherical diffuse")


def test_hemispherical_albedo_shapes():
    r = np.array([0.045, 0.3, 0.3, 1.0, 0.6])
    dielectric = brdf.hemispherical_albedo(r)
    assert dielectric.shape == (5,) and dielectric[1] == dielectric[2]
    # rougher lobes lose more to the Smith shadowing: the albedo falls with roughness
    assert dielectric[0] > dielectric[1] > dielectric[4] > dielectric[3] > 0
    metal = brdf.hemispherical_albedo(r, np.full(5, 1.0), np.ones(3))
    assert metal.shape == (5, 3) and np.all(metal <= 1.0) and metal[0, 0] > 0.98
    mixed = brdf.hemispherical_albedo(r, 0.25, np.tile([0.8, 0.4, 0.1], (5, 1)))
    want = 0.75 * dielectric[:, None] + 0.25 * brdf.hemispherical_albedo(r, 1.0, np.array([0.8, 0.4, 0.1]))
    np.testing.assert_allclose(mixed, want, rtol=1e-12)
    # the tabulated integral against the direct one (default quadratures) at untabulated roughnesses
    mu, w = np.polynomial.legendre.leggauss(brdf.HEMI_QUADRATURE)
    mu, w = (mu + 1) / 2, w / 2
    rs = np.array([0.05, 0.137, 0.52, 0.911])
    terms = brdf.specular_albedo_terms(np.tile(mu, 4), np.repeat(rs, len(mu))).reshape(4, len(mu), 3)
    direct = 2 * np.einsum("m,kmc->kc", w * mu, terms)
    np.testing.assert_allclose(brdf.hemispherical_albedo(rs), 0.04 * direct[:, 0] + direct[:, 1], rtol=2e-4)
    # energy: fresnel_mix weighs the base by 1 - F(v.h), which is not energy conserving (Appendix B,
    # "Coupling Diffuse and Specular Reflection" says so): a white smooth dielectric reflects ~4 %
    # more than it receives; the rough lobe's Smith loss brings it below 1
    total = brdf.hemispherical_diffuse() + dielectric
    assert 1.04 < total[0] < 1.045 and total[3] < 1.0 and np.all(total > 0.97)


# ---------------------------------------------------------------- KHR_materials_specular
def test_specular_factor_and_colour_set_the_dielectric_fresnel_only():
    rng = np.random.default_rng(31)
    c = rng.uniform(0, 1, 50)
    w = (1 - c) ** 5
    albedo, m, k = rng.uniform(0, 1, (50, 3)), rng.uniform(0, 1, 50), rng.uniform(0, 1, 50)
    colour = rng.uniform(0, 40, (50, 3))
    f0 = np.minimum(0.04 * colour, 1.0) * k[:, None]  # the extension's dielectric_f0, clamped before k
    f_d = f0 + (k[:, None] - f0) * w[:, None]
    np.testing.assert_allclose(brdf.fresnel(c, 0.0, np.ones((50, 3)), k, colour), f_d, rtol=1e-12)
    want = (1 - m[:, None]) * f_d + m[:, None] * (albedo + (1 - albedo) * w[:, None])
    np.testing.assert_allclose(brdf.fresnel(c, m, albedo, k, colour), want, rtol=1e-12)
    np.testing.assert_allclose(brdf.diffuse_weight(c, m, k, colour), (1 - m) * (1 - f_d.max(1)), rtol=1e-12)
    r = rng.uniform(0, 1, 50)

    def directional(r, m=0.0, a=None, k=1.0):
        return brdf.specular_albedo(c, r, m, a, specular_factor=k)

    for f in (brdf.hemispherical_albedo, directional):
        d, metal = f(r), f(r, 1.0, albedo)
        np.testing.assert_allclose(f(r, 0.0, None, k), k * d, rtol=1e-12)
        np.testing.assert_allclose(f(r, m, albedo, k), (1 - m[:, None]) * k[:, None] * d[:, None] + m[:, None] * metal,
                                   rtol=1e-12)
        np.testing.assert_array_equal(f(r, 1.0, albedo, 0.0), metal)  # metals ignore the factor


def test_bounce_albedo_follows_the_model():
    from baker.geometry import Triangles
    from baker.integrate import bounce_albedo
    from baker.scene import Material

    colour = np.array([0.8, 0.5, 0.2])
    mats = [Material("lambert", colour, np.zeros(3), roughness=0.3, specular=0.0),
            Material("half", colour, np.zeros(3), roughness=0.3, specular=0.5),
            Material("full", colour, np.zeros(3), roughness=0.3),
            Material("metal", colour, np.zeros(3), roughness=0.3, metallic=1.0, specular=0.0)]
    t = len(mats)
    zeros = np.zeros((t, 3, 2), np.float32)
    tris = Triangles(positions=np.tile(np.eye(3, dtype=np.float32), (t, 1, 1)), normals=np.ones((t, 3, 3), np.float32),
                     uv0=zeros, uv1=zeros, material=np.arange(t, dtype=np.int32),
                     face_normal=np.ones((t, 3), np.float32), area=np.ones(t, np.float32), closed=np.zeros(t, bool))
    got = bounce_albedo(tris, mats)
    np.testing.assert_array_equal(got[0], colour.astype(np.float32))  # exactly: no specular layer, weight 1
    spec = brdf.hemispherical_albedo([0.3])[0]
    base = float(brdf.hemispherical_diffuse())  # 1 - 0.04 (1 - C_h) - C_h
    c_h = (1 - 0.04 - base) / 0.96
    assert 0 < c_h < 0.01
    np.testing.assert_allclose(got[1], colour * (1 - 0.5 * (0.04 * (1 - c_h) + c_h)) + 0.5 * spec, rtol=1e-6)
    np.testing.assert_allclose(got[2], colour * base + spec, rtol=1e-6)
    np.testing.assert_allclose(got[3], brdf.hemispherical_albedo([0.3], 1.0, colour)[0], rtol=1e-6)  # metal: no base


def test_disk_cached_tables_are_computed_once_and_survive_a_damaged_or_unwritable_cache(tmp_path, monkeypatch):
    from baker import brdf as brdf_mod

    calls = []

    def compute():
        calls.append(1)
        return np.arange(12, dtype=np.float64).reshape(4, 3) / 7.0

    monkeypatch.setattr(brdf_mod, "TABLE_CACHE", tmp_path / "cache")
    first = brdf_mod.disk_cached("t", compute, (4, 3), np.float64)
    second = brdf_mod.disk_cached("t", compute, (4, 3), np.float64)
    want = np.arange(12, dtype=np.float64).reshape(4, 3) / 7.0
    assert len(calls) == 1 and first.tobytes() == want.tobytes() and second.tobytes() == want.tobytes()
    (stored,) = (tmp_path / "cache").glob("dirlight-t-*.npy")
    stored.write_bytes(b"not a table")  # damaged: computed again, and stored again
    again = brdf_mod.disk_cached("t", compute, (4, 3), np.float64)
    assert len(calls) == 2 and np.array_equal(again, want)
    np.save(stored, np.zeros((2, 2)))  # a table of another shape is not trusted
    assert np.array_equal(brdf_mod.disk_cached("t", compute, (4, 3), np.float64), want) and len(calls) == 3
    blocked = tmp_path / "a file"
    blocked.write_text("")
    monkeypatch.setattr(brdf_mod, "TABLE_CACHE", blocked)  # cannot be made a folder: computed, nothing left
    assert np.array_equal(brdf_mod.disk_cached("t", compute, (4, 3), np.float64), want) and len(calls) == 4
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a file", "cache"]
    assert [p.name for p in (tmp_path / "cache").iterdir()] == [stored.name]
