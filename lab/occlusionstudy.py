"""The occlusion formulas of baker/occlusion.py against Monte Carlo ray casting: the study that
measured their errors (tests/test_occlusion.py pins the bounds it found; the bake never runs it).

    dirlight study occlusionstudy    # prints the markdown table
"""

from __future__ import annotations

import numpy as np

from baker.occlusion import (
    METHODS,
    _dot,
    _norm,
    cap_area,
    cap_intersection_approx,
    cap_intersection_exact,
    capsule_ao,
    capsule_directional_visibility,
    closest_point_segment_ray,
    cone_visibility,
    directional_visibility,
    sphere_ao,
    sphere_ao_smooth,
    sphere_ao_solid_angle,
)
from baker.sampling import frame, stratified

STUDY_SEED = 2013  # every grid and sample pattern of occlusion_study
STUDY_RAYS = 16384  # stratified rays per configuration (binomial standard error <= 0.5 / 128)
STUDY_CHUNK = 32  # configurations per Monte Carlo block (memory ~ chunk x rays x 3 floats x a few)


def _rays(u: np.ndarray, axis: np.ndarray, cos_max=None) -> np.ndarray:
    """Stratified u (m, k, 2) -> (m, k, 3) world directions around the unit axes (m, 3): cosine-
    weighted over the hemisphere (cos_max None) or uniform in solid angle in the cone cos >= cos_max (m,)."""
    if cos_max is None:
        z = np.sqrt(1.0 - u[..., 0])
    else:
        z = 1.0 - u[..., 0] * (1.0 - np.asarray(cos_max)[:, None])
    s = np.sqrt(np.maximum(1.0 - z * z, 0.0))
    phi = 2.0 * np.pi * u[..., 1]
    t, bt = frame(axis)
    return (s * np.cos(phi))[..., None] * t[:, None] + (s * np.sin(phi))[..., None] * bt[:, None] + z[..., None] * axis[:, None]


def _hits_sphere(p: np.ndarray, dirs: np.ndarray, c: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Rays p (m, 3) + t dirs (m, k, 3), t > 0, against spheres (c (m, 3), r (m,)) -> (m, k) bool."""
    v = (c - p)[:, None]
    b = _dot(dirs, v)
    cc = _dot(v, v) - (r * r)[:, None]
    return (cc <= 0.0) | ((b > 0.0) & (b * b >= cc))


def _hits_capsule(p, dirs, a, b, r) -> np.ndarray:
    """Rays as _hits_sphere against capsules (a, b (m, 3), r (m,)): the ray passes within r of the segment."""
    pp, aa, bb = (np.broadcast_to(x[:, None], dirs.shape) for x in (p, a, b))
    x = closest_point_segment_ray(pp, dirs, aa, bb)
    w = x - pp
    t = np.maximum(_dot(w, dirs), 0.0)
    return _norm(w - t[..., None] * dirs) <= r[:, None]


def _mc(hit, axis: np.ndarray, seed: int, cos_max=None, rays: int = STUDY_RAYS) -> np.ndarray:
    """Fraction of STUDY_RAYS stratified rays per configuration (around axis (m, 3), see _rays) for
    which hit(index slice, dirs) is true -> (m,)."""
    rng = np.random.default_rng(seed)
    out = np.zeros(len(axis))
    for i in range(0, len(axis), STUDY_CHUNK):
        sl = slice(i, i + STUDY_CHUNK)
        u = stratified(rng, len(axis[sl]), rays)
        dirs = _rays(u, axis[sl], None if cos_max is None else cos_max[sl])
        out[sl] = hit(sl, dirs).mean(axis=1)
    return out


def _unit(v: np.ndarray) -> np.ndarray:
    return v / _norm(v)[..., None]


def _sphere_configs(rng, m: int, region: str) -> tuple[np.ndarray, ...]:
    """m receivers at the origin with n = +z and unit spheres (c, r) in one region of the horizon."""
    if region == "inside":
        dist = rng.uniform(0.0, 1.0, m)
        z = dist * rng.uniform(-1.0, 1.0, m)
    else:
        dist = 1.0 + np.exp(rng.uniform(np.log(0.01), np.log(9.0), m))  # D / r in (1.01, 10), log-spaced
        lo, hi = {"above": (1.0, dist), "crossing": (-1.0, 1.0), "below": (-dist, -1.0)}[region]
        z = rng.uniform(lo, hi, m)
    rho = np.sqrt(np.maximum(dist * dist - z * z, 0.0))
    phi = rng.uniform(0.0, 2.0 * np.pi, m)
    c = np.stack([rho * np.cos(phi), rho * np.sin(phi), z], -1)
    return np.zeros((m, 3)), np.tile([0.0, 0.0, 1.0], (m, 1)), c, np.ones(m)


def _capsule_configs(rng, m: int) -> tuple[np.ndarray, ...]:
    """m character-like capsules (r 0.1-0.3 m, length 0.2-1.6 m, any orientation) 1.05-6 r from a
    receiver at the origin with n = +z, mostly above its horizon, some across it."""
    r = rng.uniform(0.1, 0.3, m)
    length = rng.uniform(0.2, 1.6, m)
    w = _unit(rng.normal(size=(m, 3)))
    w[:, 2] = 0.8 * np.abs(w[:, 2]) + 0.2 * rng.uniform(-1.0, 1.0, m)
    w = _unit(w)
    axis = _unit(rng.normal(size=(m, 3)))
    axis = _unit(axis - _dot(axis, w)[:, None] * w)
    foot = (r * rng.uniform(1.05, 6.0, m))[:, None] * w  # the line's point closest to p
    shift = rng.uniform(-0.6, 0.6, m) * length  # 0 = the foot point mid-segment; |shift| > L/2: past an end
    a = foot + (shift - 0.5 * length)[:, None] * axis
    b = foot + (shift + 0.5 * length)[:, None] * axis
    return np.zeros((m, 3)), np.tile([0.0, 0.0, 1.0], (m, 1)), a, b, r


def _row(name: str, got: np.ndarray, truth: np.ndarray, frac: np.ndarray | None, rays: int = STUDY_RAYS) -> str:
    err = np.abs(got - truth)
    noise = "" if frac is None else f"{np.sqrt(frac * (1 - frac) / rays).max():.1e}"
    return f"| {name} | {len(err)} | {err.max():.4f} | {err.mean():.4f} | {noise} |"


def _study_sphere_ao(rng) -> list[str]:
    rows = []
    for region in ("above", "crossing", "below", "inside"):
        p, n, c, r = _sphere_configs(rng, 240, region)
        def hit(sl, dirs, p=p, c=c, r=r):
            return _hits_sphere(p[sl], dirs, c[sl], r[sl])

        cos_truth = _mc(hit, n, STUDY_SEED + 1)
        flat_truth = _mc(hit, n, STUDY_SEED + 2, np.zeros(len(n)))
        tag = f"sphere AO, {region}" + (" (truth 1: blend by design)" if region == "inside" else "")
        rows.append(_row(f"{tag}: `sphere_ao` (exact)", sphere_ao(p, n, c, r), cos_truth, cos_truth))
        rows.append(_row(f"{tag}: `sphere_ao_smooth`", sphere_ao_smooth(p, n, c, r), cos_truth, cos_truth))
        sa = sphere_ao_solid_angle(p, n, c, r)
        rows.append(_row(f"{tag}: `sphere_ao_solid_angle` as AO", sa, cos_truth, cos_truth))
        if region != "inside":
            rows.append(_row(f"{tag}: `sphere_ao_solid_angle` vs unweighted rays (its definition)", sa, flat_truth,
                             flat_truth))
    return rows


def _study_caps(rng) -> list[str]:
    deg = np.radians([0, 5, 15, 30, 45, 60, 90, 120, 150, 180])
    t1, t2, a = (g.ravel() for g in np.meshgrid(deg, deg, np.radians(np.arange(0, 181, 15)), indexing="ij"))
    # uniform directions in the smaller cap (around +z), counted inside the other (axis alpha away)
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    axis = np.tile([0.0, 0.0, 1.0], (len(t1), 1))
    axis2 = np.stack([np.sin(a), np.zeros_like(a), np.cos(a)], -1)
    frac = _mc(lambda sl, dirs: _dot(dirs, axis2[sl][:, None]) >= np.cos(hi[sl])[:, None], axis, STUDY_SEED + 3,
               np.cos(lo))
    small = cap_area(lo)
    truth = small * frac
    small = np.maximum(small, 1e-12)
    rows = []
    for name, f in (("exact (Mazonka)", cap_intersection_exact), ("approx (Oat & Sander)", cap_intersection_approx)):
        got = f(t1, t2, a)
        rows.append(_row(f"cap intersection, {name}, sr", got, truth, None))
        rows.append(_row(f"cap intersection, {name}, / smaller cap", got / small, truth / small, frac))
        le = (t1 <= np.pi / 2) & (t2 <= np.pi / 2)
        rows.append(_row(f"cap intersection, {name}, / smaller cap, both caps <= 90°", got[le] / small[le],
                         truth[le] / small[le], frac[le]))
    return rows


def _study_directional(rng) -> list[str]:
    ratio, cone_deg, k = np.meshgrid([1.05, 1.5, 2.0, 4.0, 10.0], [1, 5, 15, 30, 60, 90], np.linspace(0, 1.2, 10),
                                     indexing="ij")
    ratio, cone, k = ratio.ravel(), np.radians(cone_deg.ravel()), k.ravel()
    theta_s = np.arcsin(1.0 / ratio)
    alpha = np.minimum(k * (theta_s + cone), np.pi)  # through the penumbra and just past it
    m = len(ratio)
    p, r = np.zeros((m, 3)), np.ones(m)
    d = np.tile([0.0, 0.0, 1.0], (m, 1))
    c = ratio[:, None] * np.stack([np.sin(alpha), np.zeros(m), np.cos(alpha)], -1)
    vis = 1.0 - _mc(lambda sl, dirs: _hits_sphere(p[sl], dirs, c[sl], r[sl]), d, STUDY_SEED + 4, np.cos(cone))
    atan_vis = cone_visibility(alpha, np.arctan(1.0 / ratio), cone)
    return [_row("directional, sphere, exact caps, asin", directional_visibility(p, d, c, r, cone), vis, vis),
            _row("directional, sphere, approx caps, asin", directional_visibility(p, d, c, r, cone, "approx"), vis, vis),
            _row("directional, sphere, exact caps, **atan** (some ports)", atan_vis, vis, vis)]


def _study_capsules(rng) -> list[str]:
    p, n, a, b, r = _capsule_configs(rng, 240)
    truth = _mc(lambda sl, dirs: _hits_capsule(p[sl], dirs, a[sl], b[sl], r[sl]), n, STUDY_SEED + 5)
    pts = a[:, None] + np.linspace(0.0, 1.0, 16)[None, :, None] * (b - a)[:, None]
    rows = [_row("capsule AO, `line` (default)", capsule_ao(p, n, a, b, r), truth, truth),
            _row("capsule AO, `sphere`: closest to p", capsule_ao(p, n, a, b, r, "sphere"), truth, truth),
            _row("capsule AO, sphere closest to the normal ray", sphere_ao(p, n, closest_point_segment_ray(p, n, a, b), r),
                 truth, truth),
            _row("capsule AO, best sphere of 16 along the segment", sphere_ao(p[:, None], n[:, None], pts, r[:, None]).max(1),
                 truth, truth)]
    # lights: a cone axis that passes the capsule at 0-1.5 x (r + its penumbra width), so most are partly shadowed
    m = len(r)
    cone = np.radians(rng.choice([2.0, 10.0, 30.0], m))
    mid = 0.5 * (a + b) + (rng.uniform(-0.5, 0.5, m) * _norm(b - a))[:, None] * _unit(b - a)
    dist = _norm(mid)
    off = _unit(np.cross(_unit(mid), rng.normal(size=(m, 3))))
    d = _unit(mid + (rng.uniform(0.0, 1.5, m) * (r + dist * np.tan(cone)))[:, None] * off)
    vis = 1.0 - _mc(lambda sl, dirs: _hits_capsule(p[sl], dirs, a[sl], b[sl], r[sl]), d, STUDY_SEED + 6, np.cos(cone))
    for method in METHODS:
        got = capsule_directional_visibility(p, d, a, b, r, cone, method)
        for deg in (2.0, 10.0, 30.0):
            k = np.isclose(cone, np.radians(deg))
            rows.append(_row(f"capsule directional, sphere closest to the ray, {method} caps, cone {deg:.0f}°",
                             got[k], vis[k], vis[k]))
    return rows


def occlusion_study() -> str:
    """Markdown report: the largest and mean absolute error of every formula above against Monte
    Carlo ray casting (STUDY_RAYS stratified rays per configuration; fixed seeds, deterministic)."""
    rng = np.random.default_rng(STUDY_SEED)
    rows = _study_sphere_ao(rng) + _study_caps(rng) + _study_directional(rng) + _study_capsules(rng)
    head = ["# Occlusion formulas against Monte Carlo", "",
            "Fractions of irradiance (AO), of the light cone (directional) or of the smaller cap; "
            "solid angles in sr. The noise column is the largest binomial standard error sqrt(f (1 - f) / N) "
            "of the reference (an upper bound: the rays are stratified). Unit spheres for the sphere rows "
            "(D / r log-spaced in (1.01, 10)); cap grid: half-angles 0-180° x separations 0-180° in 15° steps; "
            "directional: D / r 1.05-10, cones 1-90°, through the penumbra.", "",
            "| formula | configs | max abs err | mean abs err | MC noise (max) |", "|---|---|---|---|---|"]
    return "\n".join(head + rows) + "\n"


def main(argv: list[str] | None = None) -> int:
    import argparse

    argparse.ArgumentParser(prog="dirlight study occlusionstudy", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter).parse_args(argv)
    print(occlusion_study())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
