"""baker/brdf.py on its own: the exact dielectric Fresnel, the (A, B, D) directional-albedo table
and the hemispherical albedo, each against an independent form (Snell + the Fresnel equations;
Monte Carlo over the hemisphere of random directions evaluated through brdf.specular).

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


def fresnel_snell(cos_i, eta: float) -> np.ndarray:
    """The Fresnel equations through Snell's law (Hecht, Optics, 4.42-4.43): (Rs + Rp) / 2."""
    ci = np.asarray(cos_i, np.float64)
    ct = np.sqrt(1.0 - (1.0 - ci * ci) / (eta * eta))
    rs = (ci - eta * ct) / (ci + eta * ct)
    rp = (eta * ci - ct) / (eta * ci + ct)
    return 0.5 * (rs * rs + rp * rp)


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
    return wi, 0.5 * np.maximum(wi[:, 2], 0.0) / np.pi + 0.5 * p_ggx


def assert_mc(mc: np.ndarray, want: float, what: str) -> None:
    mean, err = float(mc.mean()), float(mc.std() / np.sqrt(len(mc)))
    assert err < 0.01 * abs(want), f"{what}: standard error {err:.2e} too large for the test to mean anything"
    assert abs(mean - want) < 4 * err + 1e-3 * abs(want), f"{what}: MC {mean:.5f} +- {err:.1e}, table {want:.5f}"


# ---------------------------------------------------------------- Fresnel
def test_fresnel_dielectric_limits_and_the_fresnel_equations():
    assert brdf.fresnel_dielectric(1.0) == pytest.approx(brdf.DIELECTRIC_F0, rel=1e-12)
    assert brdf.DIELECTRIC_F0 == pytest.approx(0.04, rel=1e-12)
    assert brdf.fresnel_dielectric(0.0) == pytest.approx(1.0, rel=1e-12)
    c = np.linspace(1e-3, 1.0, 500)
    for eta in (1.33, 1.5, 2.4):
        np.testing.assert_allclose(brdf.fresnel_dielectric(c, eta), fresnel_snell(c, eta), rtol=1e-10)
    f = brdf.fresnel_dielectric(c)
    assert np.all(np.diff(f) < 0)  # unpolarised external reflection rises monotonically toward grazing
    assert brdf.fresnel_dielectric(0.5) == pytest.approx(0.0892, abs=1e-4)  # 60 degrees; Schlick gives 0.070
    np.testing.assert_array_equal(brdf.fresnel_dielectric([-0.5, 1.5]), brdf.fresnel_dielectric([0.0, 1.0]))


def test_fresnel_mixes_the_dielectric_and_the_metal():
    c = np.linspace(0, 1, 11)
    albedo = np.array([0.9, 0.6, 0.2])
    np.testing.assert_allclose(brdf.fresnel(c), brdf.fresnel_dielectric(c))
    np.testing.assert_allclose(brdf.fresnel(c, 1.0, albedo), brdf.fresnel_schlick(c[:, None], albedo))
    half = brdf.fresnel(c, 0.5, albedo)
    np.testing.assert_allclose(half, 0.5 * brdf.fresnel_dielectric(c)[:, None] + 0.5 * brdf.fresnel_schlick(c[:, None], albedo))
    with pytest.raises(ValueError, match="albedo"):
        brdf.fresnel(c, 0.5)


def test_specular_is_the_lobe_times_the_fresnel():
    rng = np.random.default_rng(1)
    n = np.tile([0.0, 0.0, 1.0], (200, 1))
    wi, v = cosine_directions(rng, 200), cosine_directions(rng, 200)
    h = (wi + v) / np.linalg.norm(wi + v, axis=-1, keepdims=True)
    vh = np.sum(v * h, -1)
    r, m, albedo = rng.uniform(0, 1, 200), rng.uniform(0, 1, 200), rng.uniform(0, 1, (200, 3))
    lobe = brdf.specular(n, wi, v, r) / brdf.fresnel_dielectric(vh)  # the Fresnel-free D G / (4 nl nv)
    np.testing.assert_allclose(brdf.specular(n, wi, v, r, m, albedo), lobe[:, None] * brdf.fresnel(vh, m, albedo),
                               rtol=1e-12)
    np.testing.assert_allclose(brdf.specular(n, wi, v, r, m, albedo), brdf.specular(n, v, wi, r, m, albedo), rtol=1e-12)


# ---------------------------------------------------------------- directional albedo table
@pytest.mark.parametrize("i_nv, i_r", [(4, 12), (16, 15), (28, 22), (20, 31)])
def test_lut_matches_monte_carlo_directional_albedo(i_nv, i_r):
    # Texel centres, where the bilinear lookup returns the stored quadrature exactly.
    lut = brdf.specular_lut()
    nv, r = (i_nv + 0.5) / brdf.SPEC_LUT_SIZE, (i_r + 0.5) / brdf.SPEC_LUT_SIZE
    a, b, d = brdf.lut_lookup(lut, nv, r)
    rng = np.random.default_rng(100 + i_nv)
    v = np.array([np.sqrt(1 - nv * nv), 0.0, nv])
    n = np.array([0.0, 0.0, 1.0])
    wi, pdf = mixture_directions(rng, v, float(brdf.alpha(r)), MC_SAMPLES)
    # estimator f nl / pdf, f from brdf.specular (not the table's quadrature)
    dielectric = brdf.specular(n, wi, v, r) * np.maximum(wi[:, 2], 0.0) / pdf
    assert_mc(dielectric, d, f"D at n.v {nv:.3f}, roughness {r:.3f}")
    h = (wi + v) / np.linalg.norm(wi + v, axis=-1, keepdims=True)
    fc = (1 - np.clip(h @ v, 0, 1)) ** 5
    unit_f = dielectric / brdf.fresnel_dielectric(h @ v)
    assert_mc(unit_f * (1 - fc), a, "A")
    assert_mc(unit_f * fc, b, "B")
    # and the combination the shaders use
    albedo = np.array([0.9, 0.5, 0.1])
    s = brdf.specular_albedo(nv, r, 0.4, albedo, lut)
    np.testing.assert_allclose(s, 0.6 * d + 0.4 * (albedo * a + b), rtol=1e-6)


def test_lut_layout_and_channels():
    lut = brdf.specular_lut()
    assert lut.shape == (brdf.SPEC_LUT_SIZE, brdf.SPEC_LUT_SIZE, brdf.LUT_CHANNELS) and lut.dtype == np.float32
    assert np.all(lut >= 0) and np.all(lut.sum(-1) < 2.0)
    # 0.04 <= F_dielectric <= 1, so D lies between 0.04 and 1 times the F = 1 albedo A + B
    unit_f = lut[..., 0] + lut[..., 1]
    assert np.all(lut[..., 2] >= brdf.DIELECTRIC_F0 * unit_f) and np.all(lut[..., 2] <= unit_f)
    # exact Fresnel lies above Schlick's at mid angles (0.089 vs 0.070 at 60 degrees), below it
    # toward grazing (cos < 0.27): the directional albedo follows, at grazing n.v only for smooth
    # lobes (roughness < 1/4), whose half vectors stay near v
    schlick = brdf.DIELECTRIC_F0 * lut[..., 0] + lut[..., 1]
    assert np.all(lut[:, 16:, 2] > schlick[:, 16:]) and np.all(lut[:8, :2, 2] < schlick[:8, :2])
    # rows are roughness, columns n.v
    j, i = 5, 20
    want = brdf.specular_albedo_terms([(i + 0.5) / brdf.SPEC_LUT_SIZE], [(j + 0.5) / brdf.SPEC_LUT_SIZE])[0]
    np.testing.assert_allclose(lut[j, i], want, rtol=1e-6)


# ---------------------------------------------------------------- hemispherical albedo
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


def test_hemispherical_albedo_shapes_and_the_lut():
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
    np.testing.assert_allclose(brdf.hemispherical_albedo(rs), direct[:, 2], rtol=2e-4)
    grey_metal = np.repeat(0.5 * direct[:, :1] + direct[:, 1:2], 3, -1)
    np.testing.assert_allclose(brdf.hemispherical_albedo(rs, 1.0, np.full(3, 0.5)), grey_metal, rtol=2e-4)
    # the same integral through the viewer's table: its clamped first column (n.v < 1 / 64) and
    # bilinear steps cost up to 4.5 % (roughness 1), so the baker integrates directly
    mu, w = np.polynomial.legendre.leggauss(64)
    mu, w = (mu + 1) / 2, w / 2
    lut = brdf.specular_lut()
    via_lut = [2 * np.sum(w * mu * brdf.specular_albedo(mu, np.full(64, x), lut=lut)) for x in r[1:]]
    np.testing.assert_allclose(via_lut, dielectric[1:], rtol=0.05)


# ---------------------------------------------------------------- KHR_materials_specular
def test_specular_factor_scales_the_dielectric_fresnel_only():
    rng = np.random.default_rng(31)
    c = rng.uniform(0, 1, 50)
    albedo, m, k = rng.uniform(0, 1, (50, 3)), rng.uniform(0, 1, 50), rng.uniform(0, 1, 50)
    np.testing.assert_allclose(brdf.fresnel(c, specular_factor=k), k * brdf.fresnel_dielectric(c), rtol=1e-12)
    want = (1 - m[:, None]) * k[:, None] * brdf.fresnel_dielectric(c)[:, None] + m[:, None] * brdf.fresnel_schlick(
        c[:, None], albedo)
    np.testing.assert_allclose(brdf.fresnel(c, m, albedo, k), want, rtol=1e-12)
    r = rng.uniform(0, 1, 50)
    def directional(r, m=0.0, a=None, k=1.0):
        return brdf.specular_albedo(c, r, m, a, specular_factor=k)

    for f in (brdf.hemispherical_albedo, directional):
        d, metal = f(r), f(r, 1.0, albedo)
        np.testing.assert_allclose(f(r, 0.0, None, k), k * d, rtol=1e-12)
        np.testing.assert_allclose(f(r, m, albedo, k), (1 - m[:, None]) * k[:, None] * d[:, None] + m[:, None] * metal,
                                   rtol=1e-12)
        np.testing.assert_array_equal(f(r, 1.0, albedo, 0.0), metal)  # metals ignore the factor


def test_bounce_albedo_of_a_specular_zero_material_is_its_albedo():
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
    np.testing.assert_array_equal(got[0], colour.astype(np.float32))  # exactly: no specular energy
    spec = brdf.hemispherical_albedo([0.3])[0]
    np.testing.assert_allclose(got[1], colour + 0.5 * spec, rtol=1e-6)
    np.testing.assert_allclose(got[2], colour + spec, rtol=1e-6)
    np.testing.assert_allclose(got[3], brdf.hemispherical_albedo([0.3], 1.0, colour)[0], rtol=1e-6)  # metal: unchanged
