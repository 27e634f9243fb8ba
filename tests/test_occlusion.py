"""Sphere and capsule occlusion (baker/occlusion.py) against Monte Carlo ray casting, its failure
modes, and its GLSL twin (shaders/include/occlusion.glsl) in a micro-render.

The Monte Carlo references here are this file's own (ray-sphere quadratics, ray-cylinder slabs),
not the module's study helpers. Tolerances: a reference fraction f from N stratified rays has a
standard error of at most sqrt(f (1 - f) / N) (the binomial one; stratifying only lowers it); an
exact formula must land within MC_SIGMAS of those, floored at 1 / N (f = 0 or 1 has no spread but
the estimate is quantised). With MC_SIGMAS = 5 and a few thousand comparisons the chance that
noise alone fails the test is ~1e-3 for plain sampling, far less for stratified, and the seeds are
fixed, so the test is deterministic. Approximations are held to their measured error (stated
at each bound, measured on these same grids; dirlight/occlusionstudy.py prints them).
"""

from __future__ import annotations

import numpy as np
import pytest
from glprobe import MicroRender

from baker import occlusion as occ

RAYS = 1 << 14  # stratified rays per configuration (standard error <= 0.5 / 128 = 0.0039)
MC_SIGMAS = 5.0  # allowed Monte Carlo standard errors (module docstring)
SIZE = 32  # micro-render target side: one sample per pixel
N = SIZE * SIZE
INPUTS = 5  # RGBA32F input textures of the probe
DEG = np.pi / 180.0


# ---------------------------------------------------------------- this file's Monte Carlo
def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t = _unit(np.cross(helper, axis))
    return t, np.cross(axis, t)


def rays(axis: np.ndarray, seed: int, cos_max: np.ndarray | None = None, count: int = RAYS) -> np.ndarray:
    """(m, count, 3) stratified directions around unit axes (m, 3): cosine-weighted over the
    hemisphere (cos_max None), else uniform in solid angle within cos >= cos_max (m,)."""
    rng = np.random.default_rng(seed)
    g = int(np.sqrt(count))
    cell = np.stack(np.meshgrid(np.arange(g), np.arange(g), indexing="ij"), -1).reshape(-1, 2)
    u = (cell[None] + rng.random((len(axis), g * g, 2))) / g
    z = np.sqrt(1.0 - u[..., 0]) if cos_max is None else 1.0 - u[..., 0] * (1.0 - cos_max[:, None])
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * np.pi * u[..., 1]
    t, b = _basis(axis)
    return (s * np.cos(phi))[..., None] * t[:, None] + (s * np.sin(phi))[..., None] * b[:, None] + z[..., None] * axis[:, None]


def hit_sphere(p, dirs, c, r) -> np.ndarray:
    """Rays p (m, 3) + t dirs (m, k, 3), t > 0, against spheres c (m, 3), r (m,) -> (m, k) bool."""
    oc = (p - c)[:, None]
    b = np.sum(dirs * oc, -1)
    cc = np.sum(oc * oc, -1) - (r * r)[:, None]
    disc = b * b - cc
    return (cc <= 0) | ((disc >= 0) & (-b - np.sqrt(np.maximum(disc, 0)) > 0))


def hit_capsule(p, dirs, a, b, r) -> np.ndarray:
    """Rays as hit_sphere against capsules: either end sphere, or the finite cylinder (the ray's
    t > 0 interval inside the infinite cylinder overlaps its interval between the end planes)."""
    hit = hit_sphere(p, dirs, a, r) | hit_sphere(p, dirs, b, r)
    u = b - a
    length = np.linalg.norm(u, axis=-1)
    uh = (u / length[:, None])[:, None]
    w = (p - a)[:, None]
    du, wu = np.sum(dirs * uh, -1), np.sum(w * uh, -1)
    dp, wp = dirs - du[..., None] * uh, w - wu[..., None] * uh
    qa, qb, qc = np.sum(dp * dp, -1), 2 * np.sum(dp * wp, -1), np.sum(wp * wp, -1) - (r * r)[:, None]
    disc = qb * qb - 4 * qa * qc
    sq = np.sqrt(np.maximum(disc, 0))
    safe = np.maximum(qa, 1e-300)
    t_in = np.where(qa > 1e-12, (-qb - sq) / (2 * safe), np.where(qc <= 0, -np.inf, np.inf))
    t_out = np.where(qa > 1e-12, (-qb + sq) / (2 * safe), np.where(qc <= 0, np.inf, -np.inf))
    t_in = np.where((qa > 1e-12) & (disc < 0), np.inf, t_in)
    du_s = np.where(np.abs(du) > 1e-12, du, 1e-12)
    ta, tb = -wu / du_s, (length[:, None] - wu) / du_s
    lo, hi = np.minimum(ta, tb), np.maximum(ta, tb)
    inside_slab = (wu >= 0) & (wu <= length[:, None])
    lo = np.where(np.abs(du) > 1e-12, lo, np.where(inside_slab, -np.inf, np.inf))
    hi = np.where(np.abs(du) > 1e-12, hi, np.where(inside_slab, np.inf, -np.inf))
    start, end = np.maximum(np.maximum(t_in, lo), 0.0), np.minimum(t_out, hi)
    return hit | (start < end)


def tolerance(f: np.ndarray, count: int = RAYS) -> np.ndarray:
    return MC_SIGMAS * np.maximum(np.sqrt(f * (1 - f) / count), 1.0 / count)


def sphere_setup(rng, m: int, dist: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, ...]:
    """Receivers at random points with random normals; spheres of radius r in [0.2, 2] at dist x r (m,)
    from p, their centres z x r (m,) above the receiver's plane."""
    p = rng.uniform(-3, 3, (m, 3))
    n = _unit(rng.normal(size=(m, 3)))
    r = rng.uniform(0.2, 2.0, m)
    t, b = _basis(n)
    rho = np.sqrt(np.maximum(dist * dist - z * z, 0))
    phi = rng.uniform(0, 2 * np.pi, m)
    c = p + r[:, None] * (rho[:, None] * (np.cos(phi)[:, None] * t + np.sin(phi)[:, None] * b) + z[:, None] * n)
    return p, n, c, r


def region(rng, m: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(dist, z) in units of r: log-spaced D / r in (1.001, 20) inside one horizon region."""
    dist = 1.0 + np.exp(rng.uniform(np.log(1e-3), np.log(19.0), m))
    lo, hi = {"above": (1.0, dist), "crossing": (-1.0, 1.0), "below": (-dist, -1.0)}[name]
    return dist, rng.uniform(lo, hi, m)


# ---------------------------------------------------------------- sphere ambient occlusion
@pytest.mark.parametrize("name", ["above", "crossing", "below"])
def test_sphere_ao_matches_monte_carlo(name):
    rng = np.random.default_rng({"above": 1, "crossing": 2, "below": 3}[name])
    p, n, c, r = sphere_setup(rng, 96, *region(rng, 96, name))
    truth = hit_sphere(p, rays(n, 10), c, r).mean(1)
    got = occ.sphere_ao(p, n, c, r)
    assert np.all(np.abs(got - truth) <= tolerance(truth)), np.abs(got - truth).max()
    if name == "above":  # exactly (n.w)(r/D)^2
        v = c - p
        dist = np.linalg.norm(v, axis=1)
        np.testing.assert_allclose(got, np.sum(n * v, 1) / dist * (r / dist) ** 2, rtol=1e-12)
    if name == "below":
        assert not got.any()
    if name == "crossing":
        assert truth.max() > 0.2 and (truth > 0).mean() > 0.9  # the grid really crosses the horizon


def test_sphere_ao_horizon_crossing_is_continuous():
    # sweep the centre height from below to above the plane at fixed D: no jump at z = +-r
    for dist in (1.0001, 1.3, 3.0):
        z = np.linspace(-dist, dist, 20001)
        c = np.stack([np.sqrt(np.maximum(dist * dist - z * z, 0)), 0 * z, z], 1)
        f = occ.sphere_ao(np.zeros(3), np.array([0, 0, 1.0]), c, 1.0)
        assert np.abs(np.diff(f)).max() < 5 * (z[1] - z[0])  # |dF/dz| <= 1 / r = 1: a jump would show
        assert f[0] == 0.0 and np.isclose(f[-1], 1 / dist**2)


def test_sphere_ao_inside_and_touching():
    # Strictly, a point inside is fully occluded (MC: 1); the formula blends from the value at the
    # surface (where it meets the exact form, checked against MC just outside) to 1 at the centre.
    rng = np.random.default_rng(4)
    m = 64
    n = _unit(rng.normal(size=(m, 3)))
    w = _unit(rng.normal(size=(m, 3)))  # direction from the centre to p
    r = np.ones(m)
    c = np.zeros((m, 3))
    inside = occ.sphere_ao(w * (1 - 1e-6), n, c, r)
    outside = w * (1 + 1e-7)  # F ~ sqrt(D - r) near the surface: 1e-7 moves it by ~ sqrt(2e-7) < 1e-3
    truth = hit_sphere(outside, rays(n, 11), c, r).mean(1)
    assert np.all(np.abs(inside - truth) <= tolerance(truth) + 1e-3)
    deep = occ.sphere_ao(np.zeros((m, 3)), n, c, r)
    assert np.all(hit_sphere(np.zeros((m, 3)), rays(n, 12, count=64), c, r)) and np.all(deep == 1.0)
    # monotone toward the centre, bounded, finite
    t = np.linspace(0, 1, 101)[:, None, None]
    f = occ.sphere_ao(t * w, n, c, r)
    assert np.isfinite(f).all() and f.min() >= 0 and f.max() <= 1
    assert np.all(np.diff(f, axis=0) <= 1e-12)


@pytest.mark.slow
def test_solid_angle_variant_measured_against_both_truths():
    # It is exactly what it claims (unweighted fraction of the hemisphere), and it is the wrong
    # quantity for a Lambertian receiver: far outside the cosine-weighted MC's noise.
    rng = np.random.default_rng(5)
    above, crossing = region(rng, 48, "above"), region(rng, 48, "crossing")
    p, n, c, r = sphere_setup(rng, 96, np.r_[above[0], crossing[0]], np.r_[above[1], crossing[1]])
    frac = occ.sphere_ao_solid_angle(p, n, c, r)
    flat = hit_sphere(p, rays(n, 13, np.zeros(96)), c, r).mean(1)
    assert np.all(np.abs(frac - flat) <= tolerance(flat))
    cos = hit_sphere(p, rays(n, 14), c, r).mean(1)
    assert np.all(np.abs(occ.sphere_ao(p, n, c, r) - cos) <= tolerance(cos))
    wrong = np.abs(frac - cos) > tolerance(cos)
    assert np.abs(frac - cos).max() > 0.1 and wrong.mean() > 0.5
    above = 1 - np.sqrt(1 - (r / np.linalg.norm(c - p, axis=1)) ** 2)  # the talk's 1 - cos(asin(r/D))
    np.testing.assert_allclose(frac[:48], above[:48], rtol=1e-9, atol=1e-12)


# ---------------------------------------------------------------- spherical caps
CAP_DEG = np.array([0, 1, 10, 30, 60, 90, 120, 180])
ALPHA_DEG = np.array([0, 5, 20, 45, 90, 135, 170, 180])
APPROX_CAP_BOUND = 0.17  # max |approx - MC| / smaller cap, caps <= 90°: measured 0.157 here (study grid: 0.152)


def cap_grid():
    t1, t2, a = (g.ravel() * DEG for g in np.meshgrid(CAP_DEG, CAP_DEG, ALPHA_DEG, indexing="ij"))
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    # directions uniform in the smaller cap (around +z), counted inside the other (axis alpha away)
    dirs = rays(np.tile([0, 0, 1.0], (len(a), 1)), 20, np.cos(lo), count=4096)
    axis2 = np.stack([np.sin(a), 0 * a, np.cos(a)], 1)
    frac = (np.sum(dirs * axis2[:, None], -1) >= np.cos(hi)[:, None]).mean(1)
    return t1, t2, a, occ.cap_area(lo), frac


def test_cap_intersection_exact_matches_monte_carlo():
    t1, t2, a, small, frac = cap_grid()
    got = occ.cap_intersection_exact(t1, t2, a)
    assert np.isfinite(got).all()
    norm = np.maximum(small, 1e-300)
    assert np.all(np.abs(got / norm - frac)[small > 0] <= tolerance(frac, 4096)[small > 0])
    assert not got[small == 0].any()


def test_cap_intersection_exact_identities():
    rng = np.random.default_rng(21)
    t1, t2, a = rng.uniform(0, np.pi, (3, 20000))
    got = occ.cap_intersection_exact(t1, t2, a)
    np.testing.assert_allclose(got, occ.cap_intersection_exact(t2, t1, a), atol=1e-12)
    # cap 2 and its complement (the cap of pi - theta2 around the opposite axis) split cap 1
    np.testing.assert_allclose(got + occ.cap_intersection_exact(t1, np.pi - t2, np.pi - a), occ.cap_area(t1),
                               atol=1e-9)
    # two hemispheres: a lune of dihedral angle pi - alpha, area 2 (pi - alpha)
    np.testing.assert_allclose(occ.cap_intersection_exact(np.pi / 2, np.pi / 2, a), 2 * (np.pi - a), atol=1e-9)
    # tiny caps: the planar lens of two discs of radii t1, t2 at distance a (relative 1e-5)
    s = 1e-3
    x1, x2, d = s * rng.uniform(0.2, 1, 500), s * rng.uniform(0.2, 1, 500), s * rng.uniform(0, 2, 500)
    k1 = np.arccos(np.clip((d * d + x1 * x1 - x2 * x2) / np.maximum(2 * d * x1, 1e-300), -1, 1))
    k2 = np.arccos(np.clip((d * d + x2 * x2 - x1 * x1) / np.maximum(2 * d * x2, 1e-300), -1, 1))
    lens = x1 * x1 * (k1 - np.sin(2 * k1) / 2) + x2 * x2 * (k2 - np.sin(2 * k2) / 2)
    lens = np.where(d >= x1 + x2, 0, np.where(d <= np.abs(x1 - x2), np.pi * np.minimum(x1, x2) ** 2, lens))
    np.testing.assert_allclose(occ.cap_intersection_exact(x1, x2, d), lens, rtol=1e-5, atol=1e-14)


def test_cap_intersection_edge_cases():
    area = occ.cap_area
    exact, approx = occ.cap_intersection_exact, occ.cap_intersection_approx
    for f in (exact, approx):
        assert f(0.0, 1.0, 0.3) == 0.0 and f(1.0, 0.0, 0.0) == 0.0  # a half-angle 0
        assert f(0.3, 0.4, 0.75) == 0.0 and f(0.3, 0.4, np.pi) == 0.0  # disjoint, opposite
        assert f(0.3, 1.0, 0.0) == pytest.approx(area(0.3)) and f(0.3, 1.0, 0.7) == pytest.approx(area(0.3))  # nested
        assert f(np.pi, 0.5, 2.0) == pytest.approx(area(0.5))  # the whole sphere contains it
    assert exact(2.0, 2.5, np.pi) == pytest.approx(area(2.0) + area(2.5) - 4 * np.pi)  # covering, alpha = pi
    grid = np.linspace(0, np.pi, 61)
    t1, t2, a = np.meshgrid(grid, grid, grid, indexing="ij")  # every case boundary hit exactly
    for f in (exact, approx):
        with np.errstate(all="raise"):
            v = f(t1, t2, a)
        assert np.isfinite(v).all() and v.min() >= 0 and np.all(v <= np.minimum(area(t1), area(t2)) + 1e-12)
    # continuity in alpha across the lens / nested / disjoint / covering boundaries
    fine = np.linspace(0, np.pi, 200001)
    for th1, th2 in ((0.3, 0.5), (1.2, 2.5), (2.5, 2.9), (np.pi / 2, np.pi / 2), (0.01, 3.0)):
        assert np.abs(np.diff(exact(th1, th2, fine))).max() < 1e-3


def test_cap_intersection_approx_within_measured_bound():
    t1, t2, a, small, frac = cap_grid()
    le = (t1 <= np.pi / 2) & (t2 <= np.pi / 2) & (small > 0)
    err = np.abs(occ.cap_intersection_approx(t1, t2, a) / np.maximum(small, 1e-300) - frac)[le]
    assert err.max() <= APPROX_CAP_BOUND
    assert err.max() > 3 * tolerance(frac[le], 4096).max()  # really an approximation: the bound is its own


# ---------------------------------------------------------------- directional occlusion
APPROX_DIR_BOUND = 0.16  # max |vis_approx - MC| over the directional grid: measured 0.138 here (study grid: 0.153)


def directional_grid(seed: int):
    ratio, cone, k = (g.ravel() for g in np.meshgrid([1.01, 1.2, 2.0, 5.0, 20.0], np.array([0.5, 3, 15, 45, 90]) * DEG,
                                                    np.linspace(0, 1.2, 9), indexing="ij"))
    rng = np.random.default_rng(seed)
    m = len(ratio)
    p, d = rng.uniform(-2, 2, (m, 3)), _unit(rng.normal(size=(m, 3)))
    r = rng.uniform(0.3, 1.5, m)
    alpha = np.minimum(k * (np.arcsin(1 / ratio) + cone), np.pi)
    t, _ = _basis(d)
    c = p + (ratio * r)[:, None] * (np.cos(alpha)[:, None] * d + np.sin(alpha)[:, None] * t)
    vis = 1 - hit_sphere(p, rays(d, seed + 1, np.cos(cone)), c, r).mean(1)
    return p, d, c, r, cone, alpha, ratio, vis


@pytest.mark.slow
def test_directional_visibility_matches_ray_cast_cone():
    p, d, c, r, cone, _, _, vis = directional_grid(30)
    got = occ.directional_visibility(p, d, c, r, cone)
    assert np.all(np.abs(got - vis) <= tolerance(vis))
    assert (vis < 0.05).any() and (vis > 0.95).any() and ((vis > 0.1) & (vis < 0.9)).sum() > 50  # penumbrae sampled
    err = np.abs(occ.directional_visibility(p, d, c, r, cone, "approx") - vis)
    assert err.max() <= APPROX_DIR_BOUND
    with pytest.raises(ValueError, match="method"):
        occ.directional_visibility(p, d, c, r, cone, "fast")


@pytest.mark.slow
def test_sphere_angle_is_asin_not_atan():
    # The tangent cone of a sphere has sin(theta) = r / D. With atan, a sphere near the receiver
    # looks much smaller than the rays see: a light 48° off the centre of a sphere at D = 1.2 r is
    # blocked (asin: 56°) but atan (40°) calls it visible.
    p, d, c, r, cone, alpha, ratio, vis = directional_grid(31)
    asin = occ.cone_visibility(alpha, np.arcsin(1 / ratio), cone)
    atan = occ.cone_visibility(alpha, np.arctan(1 / ratio), cone)
    assert np.all(np.abs(asin - vis) <= tolerance(vis))
    assert np.abs(atan - vis).max() > 0.9
    near = ratio < 1.5
    assert np.mean(np.abs(atan - vis)[near] > tolerance(vis)[near]) > 0.3
    np.testing.assert_allclose(occ.sphere_half_angle(ratio, 1.0), np.arcsin(1 / ratio), rtol=1e-12)


def test_cone_angle_zero_is_a_ray_and_ninety_is_a_hemisphere():
    rng = np.random.default_rng(32)
    m = 2000
    p, d = rng.uniform(-1, 1, (m, 3)), _unit(rng.normal(size=(m, 3)))
    c, r = rng.uniform(-3, 3, (m, 3)), rng.uniform(0.1, 1.5, m)
    outside = np.linalg.norm(c - p, axis=1) > r
    p, d, c, r = p[outside], d[outside], c[outside], r[outside]
    ray = 1.0 - hit_sphere(p, d[:, None], c, r)[:, 0]
    v0 = occ.directional_visibility(p, d, c, r, 0.0)
    np.testing.assert_array_equal(v0, ray)  # exactly the ray test
    # the limit is smooth: the narrowest true cone agrees with the ray outside its penumbra
    cone = 2 * occ.CONE_EPS
    penumbra = np.abs(occ._angle(d, c - p) - occ.sphere_half_angle(np.linalg.norm(c - p, axis=1), r)) < cone
    v_small = occ.directional_visibility(p, d, c, r, cone)
    np.testing.assert_array_equal(v_small[~penumbra], ray[~penumbra])
    v90 = occ.directional_visibility(p, d, c, r, np.pi / 2)
    assert np.isfinite(v90).all() and v90.min() >= 0 and v90.max() <= 1
    truth = 1 - hit_sphere(p[:64], rays(d[:64], 33, np.zeros(64)), c[:64], r[:64]).mean(1)
    assert np.all(np.abs(v90[:64] - truth) <= tolerance(truth))


# ---------------------------------------------------------------- capsules
CAPSULE_AO_MEAN, CAPSULE_AO_MAX = 0.01, 0.13  # "line" model vs MC: measured mean 0.0067, max 0.122 here
CAPSULE_DIR_2DEG_MAX = 0.03  # sphere at the point closest to the ray, 2° cone: measured 0.022 here (study 0.021)


def capsule_setup(seed: int, m: int = 160):
    rng = np.random.default_rng(seed)
    from lab.occlusionstudy import _capsule_configs

    p, n, a, b, r = _capsule_configs(rng, m)
    shift = rng.uniform(-3, 3, (m, 3))  # receivers anywhere, normals rotated with the scene
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    return p + shift, n @ rot.T, a @ rot.T + shift, b @ rot.T + shift, r


def test_closest_point_segment_ray_against_brute_force():
    rng = np.random.default_rng(40)
    m = 300
    p, d = rng.normal(size=(m, 3)), _unit(rng.normal(size=(m, 3)))
    a, b = rng.normal(size=(m, 3)), rng.normal(size=(m, 3))
    b[:20] = a[:20] + 0.5 * d[:20]  # parallel to the ray
    b[20:30] = a[20:30]  # degenerate segment
    got = occ.closest_point_segment_ray(p, d, a, b)
    s = np.linspace(0, 1, 1001)[None, :, None]
    pts = a[:, None] + s * (b - a)[:, None]
    w = pts - p[:, None]
    t = np.maximum(np.sum(w * d[:, None], -1), 0)
    dist = np.linalg.norm(w - t[..., None] * d[:, None], axis=-1)
    gw = got - p
    gdist = np.linalg.norm(gw - np.maximum(np.sum(gw * d, 1), 0)[:, None] * d, axis=1)
    assert np.all(gdist <= dist.min(1) + 1e-9)  # as close as the best of 1001 points
    np.testing.assert_allclose(got[:20], occ.closest_point_segment(p[:20], a[:20], b[:20]), atol=1e-12)


@pytest.mark.slow
def test_capsule_ao_against_ray_cast_capsules():
    p, n, a, b, r = capsule_setup(41)
    truth = hit_capsule(p, rays(n, 42, count=8192), a, b, r).mean(1)
    line = occ.capsule_ao(p, n, a, b, r)
    sphere = occ.capsule_ao(p, n, a, b, r, "sphere")
    err = np.abs(line - truth)
    assert err.mean() <= CAPSULE_AO_MEAN and err.max() <= CAPSULE_AO_MAX
    assert err.mean() < 0.25 * np.abs(sphere - truth).mean()  # why "line" is the default
    assert np.all(sphere <= truth + tolerance(truth, 8192))  # a contained sphere: a lower bound
    # the study's own Monte Carlo (dirlight/occlusionstudy.py) agrees with this file's
    from lab import occlusionstudy as st

    study = st._mc(lambda sl, dirs: st._hits_capsule(p[sl], dirs, a[sl], b[sl], r[sl]), n, 43, rays=8192)
    assert np.all(np.abs(study - truth) <= 2 * tolerance(truth, 8192))


def test_capsule_ao_inside_and_degenerate():
    a, b, r = np.array([0, 0, 1.0]), np.array([0, 0, 2.0]), 0.5
    n = np.array([0, 1.0, 0])
    s = np.linspace(0, 0.999, 50)  # from the axis to just inside the side
    inside = occ.capsule_ao(np.stack([0 * s, s * r, 0 * s + 1.5], 1), n, a, b, r)
    assert inside[0] == 1.0 and np.all(np.diff(inside) <= 1e-12) and inside.min() >= 0
    just_out = occ.capsule_ao(np.array([0, 1.001 * r, 1.5]), n, a, b, r)
    assert abs(occ.capsule_ao(np.array([0, 0.999 * r, 1.5]), n, a, b, r) - just_out) < 0.01
    # a zero-length capsule is a sphere; zero radius occludes nothing
    p, nn = np.array([0.3, 0.2, -1.0]), _unit(np.array([0.1, 0.2, 1.0]))
    for method in occ.CAPSULE_AO_METHODS:
        assert occ.capsule_ao(p, nn, a, a, r, method) == pytest.approx(occ.sphere_ao(p, nn, a, r))
        assert occ.capsule_ao(p, nn, a, b, 0.0, method) == 0.0
    with pytest.raises(ValueError, match="method"):
        occ.capsule_ao(p, nn, a, b, r, "best")


@pytest.mark.slow
def test_capsule_directional_against_ray_cast_capsules():
    p, _, a, b, r = capsule_setup(44)
    m = len(r)
    rng = np.random.default_rng(45)
    target = a + rng.uniform(0, 1, m)[:, None] * (b - a)
    cone = np.full(m, 2.0 * DEG)
    off = _unit(np.cross(target - p, rng.normal(size=(m, 3))))
    d = _unit(target - p + (rng.uniform(0, 1.5, m) * (r + np.linalg.norm(target - p, axis=1) * np.tan(cone)))[:, None] * off)
    vis = 1 - hit_capsule(p, rays(d, 46, np.cos(cone), count=8192), a, b, r).mean(1)
    got = occ.capsule_directional_visibility(p, d, a, b, r, cone)
    assert np.abs(got - vis).max() <= CAPSULE_DIR_2DEG_MAX
    assert ((vis > 0.1) & (vis < 0.9)).sum() > 15  # penumbrae sampled
    # a ray straight through the capsule's axis is blocked; one well clear of it is not
    ray = occ.capsule_directional_visibility(p, _unit(target - p), a, b, r, 0.0)
    np.testing.assert_array_equal(ray, 0.0)


# ---------------------------------------------------------------- failure modes
def test_hundred_overlapping_spheres_stay_bounded():
    rng = np.random.default_rng(50)
    p = np.zeros((1, 3))
    n = np.array([[0, 0, 1.0]])
    c = rng.normal(0, 0.3, (100, 3)) + [0, 0, 0.5]  # a clump around and over p, some containing it
    r = rng.uniform(0.2, 0.8, 100)
    assert (np.linalg.norm(c, axis=1) < r).any()
    for vis in (1 - occ.sphere_ao(p, n, c, r), 1 - occ.sphere_ao_smooth(p, n, c, r),
                occ.directional_visibility(p, n, c, r, 10 * DEG), occ.directional_visibility(p, n, c, r, 0.0),
                occ.directional_visibility(p, n, c, r, np.pi / 2, "approx"),
                occ.faded_visibility(1 - occ.sphere_ao(p, n, c, r), occ.influence_fade(p, c, r, 3.0))):
        total = np.prod(vis)
        assert np.isfinite(vis).all() and vis.min() >= 0 and vis.max() <= 1 and 0 <= total <= 1


def test_light_below_the_horizon():
    # The dominant direction may point below the receiver's plane (bake noise, normal maps): no
    # special case, finite; a sphere above the receiver leaves it visible, one along it blocks it.
    p, n = np.zeros(3), np.array([0, 0, 1.0])
    d = _unit(np.array([0.3, 0, -1.0]))
    assert occ.directional_visibility(p, d, np.array([0, 0, 2.0]), 0.5, 10 * DEG) == 1.0
    assert occ.directional_visibility(p, d, 3 * d, 0.5, 2 * DEG) == 0.0
    for method in occ.METHODS:
        assert occ.capsule_directional_visibility(p, d, [0, 0, 1.0], [0, 0, 3.0], 0.3, 10 * DEG, method) == 1.0
    assert occ.sphere_ao(p, n, 3 * d, 0.5) == 0.0


def test_influence_fade_is_continuous_and_reaches_zero():
    r, influence = 0.4, 3.0
    dist = np.linspace(0, 1.2 * influence, 100001)
    c = np.stack([dist, 0 * dist, 0 * dist], 1)
    w = occ.influence_fade(np.zeros(3), c, r, influence)
    step = dist[1] - dist[0]
    start = occ.FADE_START * influence
    assert np.all(w[dist <= start] == 1.0) and np.all(w[dist >= influence] == 0.0)
    assert np.abs(np.diff(w)).max() <= 1.5 * step / (influence - start) + 1e-12  # smoothstep's max slope
    h = 1e-3
    assert occ.influence_fade(np.zeros(3), [influence - h, 0, 0], r, influence) <= 3 * (h / (influence - start)) ** 2
    # the faded AO of a sphere in front of a receiver, the sphere moving out of range: no pop
    n = np.array([1.0, 0, 0])
    ao = occ.faded_visibility(1 - occ.sphere_ao(np.zeros(3), n, c, r), w)
    slope = 2 / r + 1.5 / (influence - start)  # |d(r/D)^2 / dD| at D = r, plus the fade's
    assert np.abs(np.diff(ao)).max() <= slope * step and ao[-1] == 1.0
    # capsules measure from the segment; an influence at or below the radius still fades
    wc = occ.capsule_influence_fade(np.zeros(3), c + [0, 0, -1], c + [0, 0, 1], r, influence)
    np.testing.assert_allclose(wc, w, atol=1e-12)
    small = occ.influence_fade(np.zeros(3), c, r, 0.3)
    assert np.abs(np.diff(small)).max() <= 1.5 * step / (0.3 * (1 - occ.FADE_START)) + 1e-12 and small[-1] == 0.0
    assert not occ.influence_fade(np.zeros(3), c, r, 0.0).any()


def test_no_floating_point_warnings_at_the_edges():
    # D = 0, r = 0, p on the surface, theta = 0 / pi, parallel rays: no NaN, no division warnings
    p = np.zeros((6, 3))
    n = np.tile([0, 0, 1.0], (6, 1))
    c = np.array([[0, 0, 0], [0, 0, 1.0], [1.0, 0, 0], [0, 0, -1], [0, 0, 2], [0, 0, 0.5]])
    r = np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.5])
    with np.errstate(all="raise"):
        outs = [occ.sphere_ao(p, n, c, r), occ.sphere_ao_smooth(p, n, c, r), occ.sphere_ao_solid_angle(p, n, c, r),
                occ.directional_visibility(p, n, c, r, 0.0), occ.directional_visibility(p, n, c, r, np.pi / 2),
                occ.directional_visibility(p, n, c, r, 0.1, "approx"), occ.influence_fade(p, c, r, 1.0),
                occ.capsule_ao(p, n, c, c + [0, 0, 1], r), occ.capsule_ao(p, n, c, c, r, "sphere"),
                occ.capsule_directional_visibility(p, n, c, c + [0, 0, 1], r, 0.05),
                occ.capsule_ao(p, n, c + [1, 0, 0], c + [2, 0, 0], r)]
    for o in outs:
        assert np.isfinite(o).all() and o.min() >= 0 and o.max() <= 1


# ---------------------------------------------------------------- GLSL twin
PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#include "include/occlusion.glsl"
uniform sampler2D u_in0;
uniform sampler2D u_in1;
uniform sampler2D u_in2;
uniform sampler2D u_in3;
uniform sampler2D u_in4;
out vec4 f_out;
void main()
{
    ivec2 k = ivec2(gl_FragCoord.xy);
    vec4 i0 = texelFetch(u_in0, k, 0), i1 = texelFetch(u_in1, k, 0), i2 = texelFetch(u_in2, k, 0);
    vec4 i3 = texelFetch(u_in3, k, 0), i4 = texelFetch(u_in4, k, 0);
    // i0 = (p, r), i1 = (n or d, cone or influence), i2 = (c, -), i3 = (a, -), i4 = (b, -)
    vec4 r;
#if defined PROBE_SPHERE
    r = vec4(sphere_ao(i0.xyz, i1.xyz, i2.xyz, i0.w), sphere_ao_smooth(i0.xyz, i1.xyz, i2.xyz, i0.w),
             sphere_ao_solid_angle(i0.xyz, i1.xyz, i2.xyz, i0.w), influence_fade(i0.xyz, i2.xyz, i0.w, i1.w));
#elif defined PROBE_CAPS
    r = vec4(cap_intersection_exact(i0.x, i0.y, i0.z), cap_intersection_approx(i0.x, i0.y, i0.z),
             cone_visibility(i0.z, i0.y, i0.x, OCC_EXACT), cone_visibility(i0.z, i0.y, i0.x, OCC_APPROX));
#elif defined PROBE_DIRECTIONAL
    r = vec4(directional_visibility(i0.xyz, i1.xyz, i2.xyz, i0.w, i1.w, OCC_EXACT),
             directional_visibility(i0.xyz, i1.xyz, i2.xyz, i0.w, i1.w, OCC_APPROX),
             capsule_directional_visibility(i0.xyz, i1.xyz, i3.xyz, i4.xyz, i0.w, i1.w, OCC_EXACT),
             capsule_directional_visibility(i0.xyz, i1.xyz, i3.xyz, i4.xyz, i0.w, i1.w, OCC_APPROX));
#elif defined PROBE_CAPSULE
    r = vec4(capsule_ao(i0.xyz, i1.xyz, i3.xyz, i4.xyz, i0.w, CAPSULE_LINE),
             capsule_ao(i0.xyz, i1.xyz, i3.xyz, i4.xyz, i0.w, CAPSULE_SPHERE),
             capsule_influence_fade(i0.xyz, i3.xyz, i4.xyz, i0.w, i1.w),
             faded_visibility(1.0 - sphere_ao(i0.xyz, i1.xyz, i3.xyz, i0.w), i2.w));
#elif defined PROBE_CLOSEST_RAY
    r = vec4(closest_point_segment_ray(i0.xyz, i1.xyz, i3.xyz, i4.xyz), 1.0);
#elif defined PROBE_CLOSEST
    r = vec4(closest_point_segment(i0.xyz, i3.xyz, i4.xyz), 1.0);
#endif
    f_out = r;
}
#endif
"""
# Tolerances of the float32 twin (llvmpipe), about 5x the errors measured with these seeds:
GL_ATOL = 1e-5  # AO and fades in [0, 1] (measured 1.1e-6)
GL_ATOL_CAPS = 1e-4  # fractions through the cap intersection, whose lens subtracts O(1) terms (2.1e-5)
GL_ATOL_SR = 1e-5 * 4 * np.pi  # cap intersections in sr, relative to the sphere's 4 pi (3.1e-5 sr)


@pytest.fixture
def probe(ctx, tmp_path):
    """probe(name, inputs: list of up to INPUTS (N, <=4) arrays) -> (N, 4) GLSL result."""
    mr = MicroRender(ctx, tmp_path, PROBE, SIZE)
    yield mr.run
    mr.release()


def f32(a) -> np.ndarray:
    return np.asarray(a, np.float32).astype(np.float64)


def gl_scene(seed: int) -> dict[str, np.ndarray]:
    """One occluder configuration per pixel (float32-exact): spheres from inside to 8 r away in
    every horizon region, capsules, cones 0 (a ray) and 0.5-90°, influences around the radius."""
    rng = np.random.default_rng(seed)
    p = rng.uniform(-2, 2, (N, 3))
    n = _unit(rng.normal(size=(N, 3)))
    r = rng.uniform(0.1, 1.0, N)
    c = p + (r * rng.uniform(0.0, 8.0, N))[:, None] * _unit(rng.normal(size=(N, 3)))
    d = _unit(c - p + rng.normal(0, 0.5, (N, 3)))
    cone = rng.uniform(0.5, 90, N) * DEG
    cone[::5] = 0.0
    a = c + rng.normal(0, 0.2, (N, 3))
    b = a + rng.uniform(0, 1.5, N)[:, None] * _unit(rng.normal(size=(N, 3)))
    influence = r * rng.uniform(0.5, 6.0, N)
    return {k: f32(v) for k, v in {"p": p, "n": n, "r": r, "c": c, "d": d, "cone": cone, "a": a, "b": b,
                                    "influence": influence, "weight": rng.uniform(0, 1, N)}.items()}


def assert_twin(gl, want, atol, what, skip=None):
    err = np.abs(gl - want)
    if skip is not None:
        err = err[~skip]
    assert np.isfinite(gl).all() and err.max() <= atol, f"{what}: max error {err.max():.2e}"


def test_glsl_sphere_occlusion_matches_twin(probe):
    s = gl_scene(60)
    gl = probe("SPHERE", [np.c_[s["p"], s["r"]], np.c_[s["n"], s["influence"]], s["c"]])
    v = s["c"] - s["p"]
    dist = np.linalg.norm(v, axis=1)
    z = np.sum(s["n"] * v, 1)
    assert (dist < s["r"]).sum() > 50 and (np.abs(z) < s["r"]).sum() > 200 and (z > s["r"]).sum() > 200
    for k, (f, tol) in enumerate(((occ.sphere_ao, GL_ATOL), (occ.sphere_ao_smooth, GL_ATOL),
                                  (occ.sphere_ao_solid_angle, GL_ATOL_CAPS))):
        assert_twin(gl[:, k], f(s["p"], s["n"], s["c"], s["r"]), tol, f.__name__)
    assert_twin(gl[:, 3], occ.influence_fade(s["p"], s["c"], s["r"], s["influence"]), GL_ATOL, "influence_fade")


def test_glsl_cap_intersections_match_twin(probe):
    rng = np.random.default_rng(61)
    t = f32(np.c_[rng.uniform(0, np.pi, (N, 2)), rng.uniform(0, np.pi, N)])
    t[:64, 0] = f32(rng.uniform(0.1, 2, 64) * DEG)  # small light cones across the sphere's silhouette
    t[:64, 2] = f32(np.clip(t[:64, 1] + rng.uniform(-1, 1, 64) * t[:64, 0], 0, np.pi))
    t[64:96] = f32(np.c_[np.zeros(32), rng.uniform(0, 1, 32), rng.uniform(0, 1, 32)])  # a point light
    t[96:128, 1] = f32(np.pi / 2)
    gl = probe("CAPS", [t])
    t1, t2, a = t.T
    assert_twin(gl[:, 0], occ.cap_intersection_exact(t1, t2, a), GL_ATOL_SR, "cap_intersection_exact")
    assert_twin(gl[:, 1], occ.cap_intersection_approx(t1, t2, a), GL_ATOL_SR, "cap_intersection_approx")
    # small cones: a ratio of two tiny areas, the float32 formulation must keep its digits
    ray_edge = (t1 < occ.CONE_EPS) & (np.abs(a - t2) < 1e-5)
    exact = occ.cone_visibility(a, t2, t1)
    assert ((exact[:64] > 0.05) & (exact[:64] < 0.95)).sum() > 30  # penumbrae of small cones sampled
    assert_twin(gl[:, 2], exact, GL_ATOL_CAPS, "cone_visibility exact", ray_edge)
    assert_twin(gl[:, 3], occ.cone_visibility(a, t2, t1, "approx"), GL_ATOL_CAPS, "cone_visibility approx", ray_edge)


def test_glsl_directional_and_capsules_match_twin(probe):
    s = gl_scene(62)
    ins = [np.c_[s["p"], s["r"]], np.c_[s["d"], s["cone"]], np.c_[s["c"], s["weight"]], s["a"], s["b"]]
    gl = probe("DIRECTIONAL", ins)
    p, d, c, r, cone, a, b = (s[k] for k in ("p", "d", "c", "r", "cone", "a", "b"))
    # a ray (cone 0) grazing the silhouette may fall either side in float32: skip those few
    alpha = occ._angle(d, c - p)
    edge = (cone == 0) & (np.abs(alpha - occ.sphere_half_angle(np.linalg.norm(c - p, axis=1), r)) < 1e-3)
    x = occ.closest_point_segment_ray(p, d, a, b)
    cap_edge = (cone == 0) & (np.abs(occ._angle(d, x - p) - occ.sphere_half_angle(np.linalg.norm(x - p, axis=1), r)) < 1e-3)
    assert edge.sum() < 10 and cap_edge.sum() < 10
    for k, method in enumerate(occ.METHODS):
        assert_twin(gl[:, k], occ.directional_visibility(p, d, c, r, cone, method), GL_ATOL_CAPS, f"directional {method}",
                    edge)
        assert_twin(gl[:, 2 + k], occ.capsule_directional_visibility(p, d, a, b, r, cone, method), GL_ATOL_CAPS,
                    f"capsule directional {method}", cap_edge)
    n = s["n"]
    ins[1] = np.c_[n, s["influence"]]
    gl = probe("CAPSULE", ins)
    for k, method in enumerate(occ.CAPSULE_AO_METHODS):
        assert_twin(gl[:, k], occ.capsule_ao(p, n, a, b, r, method), GL_ATOL, f"capsule_ao {method}")
    assert_twin(gl[:, 2], occ.capsule_influence_fade(p, a, b, r, s["influence"]), GL_ATOL, "capsule_influence_fade")
    assert_twin(gl[:, 3], occ.faded_visibility(1 - occ.sphere_ao(p, n, a, r), s["weight"]), GL_ATOL, "faded_visibility")
    gl = probe("CLOSEST_RAY", ins[:1] + [np.c_[d, cone]] + ins[2:])
    want = occ.closest_point_segment_ray(p, d, a, b)
    # s = (...) / (|u|^2 sin^2): near-parallel rays amplify float32 rounding, but every point then
    # is almost as close; so the points agree where well conditioned, their distances everywhere
    u = b - a
    sin2 = 1 - np.sum(_unit(u) * d, 1) ** 2
    assert_twin(gl[:, :3], want, 1e-5, "closest_point_segment_ray", np.repeat((sin2 < 0.1)[:, None], 3, 1))

    def ray_dist(x):
        w = x - p
        return np.linalg.norm(w - np.maximum(np.sum(w * d, 1), 0)[:, None] * d, axis=1)

    assert_twin(ray_dist(gl[:, :3]), ray_dist(want), 1e-5, "distance to the ray")
    gl = probe("CLOSEST", ins)
    assert_twin(gl[:, :3], occ.closest_point_segment(p, a, b), 1e-5, "closest_point_segment")


def test_a_capsule_of_zero_length_is_exactly_the_sphere_inside_and_out():
    rng = np.random.default_rng(11)
    c, r = np.array([0.0, 0.0, 1.0]), 0.6
    p = c + rng.uniform(-1.5, 1.5, (4000, 3))  # many inside the sphere, some across its horizon
    n = rng.normal(size=(4000, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    inside = np.linalg.norm(p - c, axis=1) < r
    assert inside.sum() > 100
    np.testing.assert_array_equal(occ.capsule_ao(p, n, c, c, r, "line"), occ.sphere_ao(p, n, c, r))
