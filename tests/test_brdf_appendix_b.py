"""glTF 2.0 Appendix B (+ KHR_materials_specular) in baker/brdf.py and in the Mitsuba plugin.

1. The oracle against the specification's own text: the "full code" listing of Appendix B
   ("Metal BRDF and Dielectric BRDF") and the extension's `fresnel_mix`, re-typed here line by line
   with G written as the specification's height-correlated Smith G (not brdf's Vis), plus the
   identities every microfacet model owes (D's projected area is 1, reciprocity).
2. The reference's BSDF plugin (viewer/gltf_bsdf.py) against the oracle: eval on random directions
   (float32 exact), and by Monte Carlo through its own sample(): the directional albedo (the
   white-furnace number) against baker.brdf's quadrature, the pdf integrating to 1 and agreeing
   with sample()'s. Then COLOR_0 through a render.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from baker import brdf

RNG_SEED = 5


def hemisphere(rng, n: int) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = np.abs(v[:, 2]) + 1e-3
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def spec_text(n, wl, v, base, roughness, metallic, specular=1.0, specular_color=(1.0, 1.0, 1.0)):
    """Appendix B's listing, with the KHR_materials_specular changes, as written (N = +z here):

        fresnel_w = (1 - abs(VdotH))^5
        diffuse_brdf = (1 / pi) * baseColor.rgb
        specular_brdf = D(roughness^2) * G(roughness^2) / (4 * abs(VdotN) * abs(LdotN))
        dielectric_f0 = min(0.04 * specularColor, 1) * specular;  dielectric_f90 = specular
        dielectric_fresnel = mix(dielectric_f0, dielectric_f90, fresnel_w)
        dielectric_brdf = dielectric_fresnel * specular_brdf + (1 - max3(dielectric_fresnel)) * diffuse_brdf
        metal_fresnel = baseColor.rgb + (1 - baseColor.rgb) * fresnel_w
        metal_brdf = metal_fresnel * specular_brdf
        material = mix(dielectric_brdf, metal_brdf, metallic)
    """
    alpha = max(roughness, brdf.MIN_ROUGHNESS) ** 2
    h = (wl + v) / np.linalg.norm(wl + v, axis=-1, keepdims=True)
    nl, nv, nh, vh, hl = (np.sum(a * b, -1) for a, b in ((n, wl), (n, v), (n, h), (v, h), (h, wl)))
    chi = lambda x: (x > 0).astype(np.float64)  # noqa: E731
    d = alpha**2 * chi(nh) / (np.pi * (nh**2 * (alpha**2 - 1) + 1) ** 2)
    g = (2 * abs(nl) * abs(nv) * chi(hl) * chi(vh)
         / (abs(nv) * np.sqrt(alpha**2 + (1 - alpha**2) * nl**2) + abs(nl) * np.sqrt(alpha**2 + (1 - alpha**2) * nv**2)))
    fresnel_w = ((1 - abs(vh)) ** 5)[:, None]
    diffuse_brdf = base / np.pi
    specular_brdf = (d * g / (4 * abs(nv) * abs(nl)))[:, None]
    f0 = np.minimum(0.04 * np.asarray(specular_color), 1.0) * specular
    dielectric_fresnel = f0 + (specular - f0) * fresnel_w
    dielectric = dielectric_fresnel * specular_brdf + (1 - dielectric_fresnel.max(-1, keepdims=True)) * diffuse_brdf
    metal = (base + (1 - base) * fresnel_w) * specular_brdf
    return (1 - metallic) * dielectric + metallic * metal


@pytest.mark.parametrize("roughness, metallic, specular, colour", [
    (0.5, 0.0, 1.0, (1.0, 1.0, 1.0)), (0.1, 0.0, 1.0, (1.0, 1.0, 1.0)), (0.8, 1.0, 1.0, (1.0, 1.0, 1.0)),
    (0.3, 0.4, 1.0, (1.0, 1.0, 1.0)), (0.6, 0.2, 0.3, (2.0, 0.5, 30.0)), (0.02, 0.0, 0.0, (1.0, 1.0, 1.0))])
def test_oracle_is_the_specification_text(roughness, metallic, specular, colour):
    rng = np.random.default_rng(RNG_SEED)
    n = np.array([0.0, 0.0, 1.0])
    wl, v = hemisphere(rng, 4000), hemisphere(rng, 4000)
    base = rng.uniform(0, 1, (4000, 3))
    want = spec_text(n, wl, v, base, roughness, metallic, specular, colour)
    got = brdf.evaluate(n, wl, v, base, roughness, metallic, specular, np.asarray(colour))
    np.testing.assert_allclose(got, want, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(brdf.evaluate(n, v, wl, base, roughness, metallic, specular, np.asarray(colour)), got,
                               rtol=1e-10, atol=1e-12)  # reciprocal
    below = wl * [1, 1, -1]
    assert not brdf.evaluate(n, below, v, base, roughness, metallic).any()  # one-sided


@pytest.mark.parametrize("roughness", [0.05, 0.3, 1.0])
def test_ggx_projected_area_is_one(roughness):
    # int D(h) (n.h) dh = 1 over the hemisphere (theta Gauss-Legendre in cos^2 substitution);
    # 500 nodes a piece leave 1e-11 of quadrature error at all three roughnesses (4000 no less,
    # at 200 times leggauss's cost)
    a = float(brdf.alpha(roughness))
    x, w = np.polynomial.legendre.leggauss(500)
    mu = (x + 1) / 2  # mu = cos theta_h
    # dh = 2 pi d(mu); the peak is of width a^2 in mu^2 near 1: split at 1 - 50 a^2
    total = 0.0
    for lo, hi in ((0.0, max(1 - 50 * a * a, 0.0)), (max(1 - 50 * a * a, 0.0), 1.0)):
        m = lo + (hi - lo) * mu
        total += float(np.sum(w / 2 * (hi - lo) * brdf.ggx_d(m, a) * m * 2 * np.pi))
    assert total == pytest.approx(1.0, rel=1e-6)


def old_model_albedo(nv, roughness):
    """The model before this change, for the record: Lambert + separable-Smith GGX with the exact
    dielectric Fresnel of IOR 1.5, no weighting (directional albedo of a white dielectric)."""
    c = float(nv)
    a = float(brdf.alpha(roughness))
    x, wx = np.polynomial.legendre.leggauss(96)
    x, wx = (x + 1) / 2, wx / 2
    p, wp = np.polynomial.legendre.leggauss(192)
    p, wp = (p + 1) * np.pi, wp * np.pi
    ct = np.sqrt((1 - x) / (1 + (a * a - 1) * x))[:, None]
    st = np.sqrt(1 - ct * ct)
    vh = st * np.cos(p) * math.sqrt(1 - c * c) + ct * c
    nl = 2 * vh * ct - c

    def g1(z):
        z = np.maximum(z, 1e-8)
        return 2 * z / (z + np.sqrt(a * a + (1 - a * a) * z * z))

    g = np.sqrt(1.5**2 - 1 + vh**2)
    fres = 0.5 * ((g - vh) / (g + vh)) ** 2 * (1 + ((vh * (g + vh) - 1) / (vh * (g - vh) + 1)) ** 2)
    val = np.where((nl > 0) & (vh > 0), g1(nl) * g1(c) * vh / (c * ct) / (2 * np.pi) * fres, 0.0)
    return 1.0 + float(np.sum(wx[:, None] * wp[None, :] * val))


def test_old_model_against_appendix_b_for_the_record():
    # printed (-s): how far the unweighted Lambert + exact-Fresnel GGX was from Appendix B, as the
    # directional albedo of a white dielectric; asserted only where it must differ
    rows = []
    for r in (0.2, 0.5, 1.0):
        for nv in (0.2, 0.5, 0.9):
            t = brdf.specular_albedo_terms([nv], [r])[0]
            new = (1 - 0.04 * (1 - t[2]) - t[2]) + 0.04 * t[0] + t[1]
            rows.append((r, nv, old_model_albedo(nv, r), new))
    print("\nroughness n.v  old    AppendixB  old/new-1")
    for r, nv, old, new in rows:
        print(f"  {r:.1f}     {nv:.1f}  {old:.4f}  {new:.4f}    {old / new - 1:+.4f}")
    assert all(old > new for _, _, old, new in rows)  # the unweighted base was always brighter


# ---------------------------------------------------------------- the Mitsuba plugin
@pytest.fixture(scope="module")
def mi():
    pytest.importorskip("mitsuba")
    from viewer import reference

    m = reference._mitsuba()
    if reference.variant() == "scalar_rgb":
        pytest.skip("the plugin's vectorised checks need llvm_ad_rgb")
    return m


def plugin(mi, base, roughness, metallic, specular=1.0, colour=(1.0, 1.0, 1.0)):
    from baker.scene import Material
    from viewer import reference

    mat = Material("m", np.asarray(base, np.float64), np.zeros(3), roughness=roughness, metallic=metallic,
                   specular=specular)
    mat.specular_color = np.asarray(colour, np.float64)  # read with getattr, as the loader may add it
    b = reference._bsdf(mi, mat, True)
    assert "GltfAppendixB" in str(b)
    return b


def interactions(mi, wi: np.ndarray, uv=(0.5, 0.5)):
    import drjit as dr

    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(np.ascontiguousarray(wi.T, np.float32))
    si.uv = mi.Point2f(*uv)
    si.sh_frame = mi.Frame3f(mi.Vector3f(0.0, 0.0, 1.0))
    return si


MATERIALS = [((0.8, 0.5, 0.2), 0.4, 0.3, 1.0, (1.0, 1.0, 1.0)), ((0.9, 0.9, 0.9), 0.1, 0.0, 1.0, (1.0, 1.0, 1.0)),
             ((0.3, 0.6, 0.9), 0.7, 1.0, 1.0, (1.0, 1.0, 1.0)), ((0.5, 0.2, 0.7), 0.25, 0.0, 0.6, (3.0, 1.0, 40.0))]


@pytest.mark.parametrize("material", MATERIALS)
def test_plugin_eval_is_the_oracle(mi, material):
    base, r, m, k, c = material
    b = plugin(mi, base, r, m, k, c)
    rng = np.random.default_rng(7)
    wi, wo = hemisphere(rng, 2000), hemisphere(rng, 2000)
    wi32, wo32 = (a.astype(np.float32).astype(np.float64) for a in (wi, wo))
    got = np.array(b.eval(mi.BSDFContext(), interactions(mi, wi), mi.Vector3f(np.ascontiguousarray(wo.T, np.float32)))).T
    want = brdf.evaluate(np.array([0.0, 0.0, 1.0]), wo32, wi32, np.asarray(base), r, m, k, np.asarray(c))
    want = want * wo32[:, 2:3]  # Mitsuba's eval includes the cosine
    rel = np.abs(got - want) / np.maximum(np.abs(want), 1e-3)
    assert rel.max() < 1e-4, f"max relative error {rel.max():.2e}"
    # below the surface: nothing, either way
    below = mi.Vector3f(np.ascontiguousarray((wo * [1, 1, -1]).T, np.float32))
    assert not np.array(b.eval(mi.BSDFContext(), interactions(mi, wi), below)).any()


MC = 1 << 20  # samples per Monte Carlo estimate


@pytest.mark.slow
@pytest.mark.parametrize("material", MATERIALS)
@pytest.mark.parametrize("nv", [0.15, 0.6, 0.98])
def test_plugin_sampling_gives_the_oracles_directional_albedo(mi, material, nv):
    """E[weight] of sample() = int f cos dl, against baker.brdf's quadrature (A, B, C) (the white
    furnace, per colour channel), within 4 standard errors + 1e-3; and pdf() equals sample()'s."""
    import drjit as dr

    base, r, m, k, c = material
    b = plugin(mi, base, r, m, k, c)
    wi = np.tile([math.sqrt(1 - nv * nv), 0.0, nv], (MC, 1))
    si = interactions(mi, wi)
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(int(nv * 100) + int(r * 10), MC)
    bs, weight = b.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
    w = np.array(weight).T
    terms = brdf.specular_albedo_terms([nv], [r], n=128)
    want = (brdf.combine_terms(terms, m, np.asarray(base)[None], k, np.asarray(c)[None])[0]
            + brdf.combine_diffuse(terms, m, k, np.asarray(c))[0] * np.asarray(base))
    mean, err = w.mean(0), w.std(0) / math.sqrt(MC)
    print(f"\nplugin albedo n.v {nv} {material}: MC {np.round(mean, 5)} +- {np.round(err, 5)}, quadrature {np.round(want, 5)}")
    assert np.all(err < 0.01 * want)
    assert np.all(np.abs(mean - want) < 4 * err + 1e-3 * want), (mean, err, want)
    pdf = np.array(b.pdf(mi.BSDFContext(), si, bs.wo))
    ok = np.array(bs.pdf) > 0
    np.testing.assert_allclose(pdf[ok], np.array(bs.pdf)[ok], rtol=1e-4)
    dr.eval()


@pytest.mark.parametrize("material", MATERIALS[:3])
def test_plugin_pdf_integrates_to_its_share_above(mi, material):
    """pdf() over the upper hemisphere (uniform directions, estimator 2 pi pdf) integrates to the
    share of sample()'s draws that land above the surface (reflected visible normals can point
    below, where f = 0): the sampled density is a density of exactly what sample() draws."""
    base, r, m, k, c = material
    b = plugin(mi, base, r, m, k, c)
    rng = np.random.default_rng(11)
    for nv in (0.3, 0.9):
        u1, u2 = rng.random(MC), rng.random(MC)
        s = np.sqrt(1 - u1 * u1)
        wo = np.stack([s * np.cos(2 * np.pi * u2), s * np.sin(2 * np.pi * u2), u1], 1)
        si = interactions(mi, np.tile([math.sqrt(1 - nv * nv), 0.0, nv], (MC, 1)))
        pdf = np.array(b.pdf(mi.BSDFContext(), si, mi.Vector3f(np.ascontiguousarray(wo.T, np.float32))))
        est = pdf * 2 * np.pi
        mean, err = est.mean(), est.std() / math.sqrt(MC)
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(3, MC)
        bs, _ = b.sample(mi.BSDFContext(), si, sampler.next_1d(), sampler.next_2d())
        above = float(np.mean(np.array(bs.wo)[2] > 0))
        err_above = math.sqrt(above * (1 - above) / MC)
        print(f"\npdf integral n.v {nv} {material}: {mean:.4f} +- {err:.4f}, share of draws above {above:.4f}")
        assert abs(mean - above) < 4 * math.hypot(err, err_above) + 1e-3, (nv, mean, err, above)


def test_vertex_colours_multiply_the_base_colour(mi, tmp_path):
    """COLOR_0: a Lambert quad (specularFactor 0) with vertex colours under a uniform white sky
    shows base colour x the interpolated vertex colour; without colours it is the plain diffuse."""
    from baker.scene import BakeSettings, Camera, Material, Mesh, Scene, Sky
    from viewer import reference

    p = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    colors = np.array([[1, 0, 0, 1], [1, 0, 0, 1], [0, 0, 1, 1], [0, 0, 1, 1]], np.float32)  # red bottom, blue top
    mesh = Mesh("q", p, np.tile([0, 0, 1.0], (4, 1)).astype(np.float32), np.array([[0, 1, 2], [0, 2, 3]], np.int32), 0,
                np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32), colors=colors)
    mat = Material("m", np.array([0.5, 0.8, 0.6]), np.zeros(3), specular=0.0)
    one = np.ones(3)
    scene = Scene(path=tmp_path / "scene.toml", meshes=[mesh], materials=[mat], lights=[], sun=None,
                  sky=Sky(one, one.copy()), cameras=[], bake=BakeSettings(), occluders=[], render_size=(16, 16),
                  content_hash="t")
    cam = Camera("front", np.array([0.0, 0.0, 4.0]), np.zeros(3), 2 * math.degrees(math.atan(1.0 / 4.0)))
    img = reference.render_reference_timed(scene, cam, (16, 16), 64, 0, use_cache=False, verbose=False).image
    t = (15.5 - np.arange(16)) / 16  # v of each row's centre (row 0 = top = v 1)
    want = np.array([0.5, 0.8, 0.6]) * ((1 - t)[:, None] * [1, 0, 0] + t[:, None] * [0, 0, 1])
    np.testing.assert_allclose(img.mean(axis=1), want, atol=0.01)
    mesh.colors = None
    key_without = reference.cache_key(scene, cam, (16, 16), 64, 0)
    mesh.colors = colors
    assert reference.cache_key(scene, cam, (16, 16), 64, 0) != key_without  # COLOR_0 is in the key


def test_render_passes_split_large_wavefronts():
    from viewer import reference

    assert reference.render_passes((64, 48), 256) == 1
    w, h, spp = 320, 240, 1024
    p = reference.render_passes((w, h), spp)
    assert spp % p == 0 and w * h * spp // p <= reference.MAX_LANES and p > 1
