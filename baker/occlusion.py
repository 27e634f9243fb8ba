"""Occlusion by dynamic spheres and capsules (the talk's character shadows; docs/design.md §3.8), the numpy
twin of shaders/include/occlusion.glsl (same names, branches and epsilons; tests/test_occlusion.py
renders one against the other and checks both against Monte Carlo ray casting).

Ambient: the fraction of a uniform sky's irradiance at p (unit normal n) that a sphere (centre c,
radius r) blocks, F = (1/pi) int_{hemisphere & sphere} (n.w) dw. With v = c - p, D = |v| and
z = n.v (the centre's height over the receiver's plane):
- z >= r, entirely above the horizon: F = z r^2 / D^3 = (n.w)(r/D)^2, exact.
- |z| < r, the plane cuts the sphere: the closed form of the view factor from a tilted differential
  planar element to a sphere (Howell's catalogue of configuration factors, "differential planar
  element to sphere, plane intersects sphere"; the same integral as a sphere light's illuminance
  across the horizon: Snyder 1996, Lagarde & de Rousiers 2014 "Moving Frostbite to PBR"), here with the
  tangent length q = sqrt(D^2 - r^2), the cut circle's radius w = sqrt(r^2 - z^2) and
  m = sqrt(D^2 - z^2):  pi F = z r^2 acos(-z q / (r m)) / D^3 - q w / D^2 + atan2(w, q).
  It meets the first case at z = r and 0 at z = -r, continuously. (sphere_ao_smooth replaces it
  with the quadratic in z that matches value and slope at both ends: no inverse trigonometry.)
- z <= -r: F = 0.
- D <= r, p inside the sphere: a point inside is, strictly, fully occluded (F = 1), but that jumps
  from the value just outside wherever n faces away from c, so a receiver cutting through a sphere
  would show a hard-edged disc. Instead F blends linearly in D/r from the surface value (the limit
  of the closed form at D = r, (1 + z/D) / 2) to 1 at the centre: F = 1 - (D - z) / (2 r).
  Continuous everywhere, bounded in [0, 1]; its error against the strict truth is in the study.

Directional: the light is a cone of half-angle theta_l around d; the sphere covers the cap of
half-angle theta_s = asin(r / D) around w = v / D, its tangent cone (atan(r / D), which some
ports use, is the cone of a disc of radius r through c facing p: too small up close, 45° instead
of 90° at contact); visibility = 1 - |cap(d, theta_l) & cap(w, theta_s)| / (2 pi (1 - cos theta_l)).
- cap_intersection_exact: Mazonka 2012 ("Solid angle of conical surfaces, polyhedral cones, and
  intersecting spherical caps", arXiv:1205.1396): for the lens, Omega = 2 (pi - gamma -
  psi_1 cos theta_1 - psi_2 cos theta_2) with gamma, psi_i the angles of the triangle (axis 1,
  axis 2, a crossing of the two circles), rewritten as 4 psi_1 sin^2(theta_1/2) +
  4 psi_2 sin^2(theta_2/2) - 2 E with psi_i from the spherical half-angle formulas and the
  triangle's area E from l'Huilier's theorem: every term is then O(theta^2) for small caps, so the
  float32 twin keeps its digits where the original subtracts numbers near pi; a small cap on the
  rim of one over 90° goes through that one's complement, for the same reason.
- cap_intersection_approx: Oat & Sander 2007 ("Ambient aperture lighting"), a smoothstep of the
  overlap in angle times the smaller cap's area.
Capsules (segment a-b, radius r): for a light, one sphere of radius r at the segment point closest
to the ray p + t d (t >= 0), the engines' way (Unreal's capsule shadows); for the sky, capsule_ao's
"line" model (end spheres plus a thin cylinder, in closed form), because every single sphere
misses the capsule's length (dirlight/occlusionstudy.py). Each occluder's occlusion is multiplied by
influence_fade, and the visibilities of several occluders multiply (double occlusion accepted, as
in the talk).

Shapes: points and vectors (..., 3), directions unit; radii, angles (radians) and results (...),
all broadcasting together. Angles: half-angles in [0, pi], axis separations in [0, pi].
"""

from __future__ import annotations

import numpy as np

EPS = 1e-7  # relative: divisions guarded with max(x, EPS * scale); well above float32 rounding
CONE_EPS = 1e-4  # radians: a light cone narrower than this is a ray (the cap ratio loses digits)
PARALLEL_EPS = 1e-6  # sin^2 of the angle below which a ray and a segment count as parallel
FADE_START = 0.75  # the fade starts at FADE_START x influence: the occluder acts at full strength over 3/4 of its range
AMBIENT_REACH = 8.0  # x r: the occluder passes fade the ambient part out by here (a sphere's AO <= 1/64 beyond)
METHODS = ("exact", "approx")  # directional_visibility's cap-intersection forms (GLSL: 0, 1)
CAPSULE_AO_METHODS = ("line", "sphere")  # capsule_ao's models (GLSL: 0, 1)
LINE_MIN_H = 1e-2  # x r: the line model's distance to the axis floor (float32 cancellation ~ eps / h)
LINE_MIN_LENGTH = 1e-4  # x r: a shorter capsule is a sphere


def _f64(*arrays) -> list[np.ndarray]:
    return [np.asarray(a, np.float64) for a in arrays]


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _angle(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Angle between u and v (..., 3), any lengths: atan2(|u x v|, u.v), accurate near 0 and pi;
    0 where either is zero."""
    return np.arctan2(_norm(np.cross(u, v)), _dot(u, v))


def _smoothstep(e0, e1, x) -> np.ndarray:
    t = np.clip((x - e0) / np.maximum(e1 - e0, 1e-30), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def cap_area(theta) -> np.ndarray:
    """Solid angle of a spherical cap of half-angle theta (...): 2 pi (1 - cos theta), written as
    4 pi sin^2(theta / 2) so that small caps keep their digits."""
    s = np.sin(0.5 * np.asarray(theta, np.float64))
    return 4.0 * np.pi * s * s


def sphere_half_angle(dist, r) -> np.ndarray:
    """Half-angle of the cone tangent to a sphere of radius r (...) seen from distance dist (...):
    asin(min(r / dist, 1)), computed as atan2(r, sqrt(dist^2 - r^2)) (the tangent length), which
    keeps its digits near contact; pi/2 from inside (every direction is covered)."""
    dist, r = _f64(dist, r)
    return np.arctan2(np.maximum(r, 0.0), np.sqrt(np.maximum(dist - r, 0.0) * (dist + r)))


# ---------------------------------------------------------------- sphere ambient occlusion
def _sphere_ao_terms(p, n, c, r) -> tuple[np.ndarray, ...]:
    p, n, c, r = _f64(p, n, c, r)
    v = c - p
    return _norm(v), _dot(n, v), np.broadcast_to(r, np.broadcast_shapes(r.shape, v.shape[:-1]))


def sphere_ao(p, n, c, r) -> np.ndarray:
    """Cosine-weighted fraction of a uniform sky's irradiance blocked by a sphere (module docstring).

    p (..., 3) receiver, n (..., 3) unit normal, c (..., 3) centre, r (...) radius >= 0 -> (...) in
    [0, 1]. Exact outside the sphere (above, across and below the horizon); inside, the continuous
    blend to 1 at the centre. r = 0 gives 0."""
    dist, z, r = _sphere_ao_terms(p, n, c, r)
    rs = np.maximum(r, 1e-30)
    dd = np.maximum(dist, EPS * rs)
    q = np.sqrt(np.maximum(dist * dist - r * r, 0.0))
    w = np.sqrt(np.maximum(r * r - z * z, 0.0))
    m = np.sqrt(np.maximum(dist * dist - z * z, (EPS * rs) ** 2))
    y = np.clip(-z * q / (rs * m), -1.0, 1.0)
    crossing = (z * r * r * np.arccos(y) / dd**3 - q * w / (dd * dd) + np.arctan2(w, q)) / np.pi
    above = z * r * r / dd**3
    inside = 1.0 - (dist - z) / (2.0 * rs)
    f = np.select([r <= 0.0, dist <= r, z >= r, z <= -r], [0.0, inside, above, 0.0], crossing)
    return np.clip(f, 0.0, 1.0)


def sphere_ao_smooth(p, n, c, r) -> np.ndarray:
    """A cheaper sphere_ao without inverse trigonometry (in the spirit of Quilez's "sphere ambient
    occlusion" horizon clip): across the horizon F = (z + r)^2 r / (4 D^3), the quadratic in z that
    meets the exact value and slope at z = r and is 0 with zero slope at z = -r. Inside, the same
    linear blend as sphere_ao from its surface value (1 + z/D)^2 / 4. Shapes as sphere_ao."""
    dist, z, r = _sphere_ao_terms(p, n, c, r)
    rs = np.maximum(r, 1e-30)
    dd = np.maximum(dist, EPS * rs)
    crossing = (z + r) ** 2 * r / (4.0 * dd**3)
    above = z * r * r / dd**3
    inside = 1.0 - dist / rs + (dist + z) ** 2 / (4.0 * rs * dd)
    f = np.select([r <= 0.0, dist <= r, z >= r, z <= -r], [0.0, inside, above, 0.0], crossing)
    return np.clip(f, 0.0, 1.0)


def sphere_ao_solid_angle(p, n, c, r) -> np.ndarray:
    """The talk's unweighted variant: the fraction of the hemisphere's solid angle the sphere covers,
    1 - cos(asin(r / D)) = 1 - sqrt(1 - (r/D)^2) entirely above the horizon, the exact cap-hemisphere
    intersection / 2 pi across it (cap_intersection_exact), 0 below; inside, the same linear blend
    as sphere_ao from its surface value (a lune: 1 - angle(n, v) / pi) to 1. Shapes as sphere_ao.
    It is not what a Lambertian receiver sees (no cosine): dirlight/occlusionstudy.py measures by how much."""
    p, n, c, r = _f64(p, n, c, r)
    v = c - p
    dist = _norm(v)
    phi = _angle(n, v)
    frac = cap_intersection_exact(sphere_half_angle(dist, r), 0.5 * np.pi, phi) / (2.0 * np.pi)
    t = dist / np.maximum(r, 1e-30)
    f = np.where(dist <= r, 1.0 - t * (1.0 - frac), frac)
    return np.clip(np.where(r <= 0.0, 0.0, f), 0.0, 1.0)


# ---------------------------------------------------------------- spherical caps
def cap_intersection_exact(theta1, theta2, alpha) -> np.ndarray:
    """Solid angle (sr) of the intersection of two spherical caps of half-angles theta1, theta2 (...)
    whose axes are alpha (...) apart (Mazonka 2012; module docstring). Cases: disjoint (alpha >=
    theta1 + theta2) 0; nested (alpha <= |theta1 - theta2|) the smaller cap; covering (alpha >=
    2 pi - theta1 - theta2: the union is the sphere) area1 + area2 - 4 pi; else the lens.
    Inputs are clamped to [0, pi]; finite everywhere, continuous across the cases."""
    t1, t2, a = np.broadcast_arrays(*(np.clip(np.asarray(x, np.float64), 0.0, np.pi) for x in (theta1, theta2, alpha)))
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    # A small cap on the rim of one over 90° is a difference of O(theta) terms; the larger cap's
    # complement (the cap of pi - theta around the opposite axis) keeps both under 90° there:
    # |C1 & C2| = |C1| - |C1 & not C2|.
    flip = (hi > 0.5 * np.pi) & (lo <= 0.5 * np.pi)
    core = _cap_intersection_core(lo, np.where(flip, np.pi - hi, hi), np.where(flip, np.pi - a, a))
    return np.where(flip, np.clip(cap_area(lo) - core, 0.0, cap_area(lo)), core)


def _cap_intersection_core(t1, t2, a) -> np.ndarray:
    """cap_intersection_exact's case analysis and lens formula, inputs (...) in [0, pi]."""
    a1, a2 = cap_area(t1), cap_area(t2)
    s = 0.5 * (a + t1 + t2)
    sa, s1, s2 = np.maximum(s - a, 0.0), np.maximum(s - t1, 0.0), np.maximum(s - t2, 0.0)
    ss = np.minimum(s, np.pi)
    # half-angle formulas: tan(psi_1 / 2) = sqrt(sin(s - alpha) sin(s - theta_1) / (sin s sin(s - theta_2)))
    psi1 = 2.0 * np.arctan2(np.sqrt(np.sin(sa) * np.sin(s1)), np.sqrt(np.sin(ss) * np.sin(s2)))
    psi2 = 2.0 * np.arctan2(np.sqrt(np.sin(sa) * np.sin(s2)), np.sqrt(np.sin(ss) * np.sin(s1)))
    # l'Huilier: tan(E / 4) = sqrt(tan(s/2) tan((s - alpha)/2) tan((s - theta_1)/2) tan((s - theta_2)/2)),
    # each tan as sin / cos of the half-angle in one atan2, so s -> pi (E -> 2 pi) stays finite
    e = 4.0 * np.arctan2(np.sqrt(np.sin(0.5 * ss) * np.sin(0.5 * sa) * np.sin(0.5 * s1) * np.sin(0.5 * s2)),
                         np.sqrt(np.cos(0.5 * ss) * np.cos(0.5 * sa) * np.cos(0.5 * s1) * np.cos(0.5 * s2)))
    h1, h2 = np.sin(0.5 * t1), np.sin(0.5 * t2)
    lens = 4.0 * psi1 * h1 * h1 + 4.0 * psi2 * h2 * h2 - 2.0 * e
    small = np.minimum(a1, a2)
    out = np.select([a >= t1 + t2, a <= np.abs(t1 - t2), a >= 2.0 * np.pi - t1 - t2],
                    [0.0, small, a1 + a2 - 4.0 * np.pi], lens)
    return np.clip(out, 0.0, small)


def cap_intersection_approx(theta1, theta2, alpha) -> np.ndarray:
    """Oat & Sander 2007's approximation of cap_intersection_exact: nested -> the smaller cap,
    disjoint -> 0, between them smoothstep(0, 1, 1 - (alpha - |theta1 - theta2|) / (2 min theta))
    times the smaller cap's area. It has no covering case (caps over 90° whose union is the
    sphere); shapes and clamping as cap_intersection_exact."""
    t1, t2, a = np.broadcast_arrays(*(np.clip(np.asarray(x, np.float64), 0.0, np.pi) for x in (theta1, theta2, alpha)))
    lo, hi = np.minimum(t1, t2), np.maximum(t1, t2)
    small = cap_area(lo)
    x = np.clip((a - (hi - lo)) / np.maximum(2.0 * lo, 1e-30), 0.0, 1.0)
    k = 1.0 - x
    out = np.select([a <= hi - lo, a >= t1 + t2], [small, 0.0], k * k * (3.0 - 2.0 * k) * small)
    return out


# ---------------------------------------------------------------- directional occlusion
def cone_visibility(alpha, theta_s, theta_l, method: str = "exact") -> np.ndarray:
    """Visible fraction of a light cone of half-angle theta_l (...) whose axis is alpha (...) from
    the axis of an occluding cap of half-angle theta_s (...): 1 - |intersection| / cap_area(theta_l).
    theta_l < CONE_EPS is a ray: 0 when alpha < theta_s, else 1. method: "exact" (Mazonka) or
    "approx" (Oat & Sander). -> (...) in [0, 1]."""
    if method not in METHODS:
        raise ValueError(f"unknown cap-intersection method {method!r} (one of {', '.join(METHODS)})")
    alpha, theta_s, theta_l = _f64(alpha, theta_s, theta_l)
    inter = (cap_intersection_exact if method == "exact" else cap_intersection_approx)(theta_l, theta_s, alpha)
    cone = np.maximum(theta_l, CONE_EPS)
    vis = 1.0 - inter / cap_area(cone)
    ray = np.where(alpha < theta_s, 0.0, 1.0)
    return np.clip(np.where(theta_l < CONE_EPS, ray, vis), 0.0, 1.0)


def directional_visibility(p, d, c, r, cone_half_angle, method: str = "exact") -> np.ndarray:
    """Visible fraction of a cone light (unit axis d (..., 3) toward the light, half-angle
    cone_half_angle (...) in radians, 0 = a ray) at p (..., 3) past a sphere (c (..., 3), r (...)).
    The sphere subtends theta_s = asin(min(r / D, 1)) (sphere_half_angle). Inside the sphere the
    visibility blends linearly in D / r from its surface value to 0 at the centre (as sphere_ao).
    The receiver's horizon is not applied: shading multiplies by max(0, n.d) anyway. -> (...)."""
    p, d, c, r = _f64(p, d, c, r)
    v = c - p
    dist = _norm(v)
    vis = cone_visibility(_angle(d, v), sphere_half_angle(dist, r), cone_half_angle, method)
    t = dist / np.maximum(r, 1e-30)
    vis = np.where(dist < r, t * vis, vis)
    return np.where(r <= 0.0, 1.0, vis)


# ---------------------------------------------------------------- capsules
def closest_point_segment(p, a, b) -> np.ndarray:
    """Point of the segment a-b (..., 3) closest to p (..., 3) -> (..., 3); a degenerate segment is a."""
    p, a, b = _f64(p, a, b)
    u = b - a
    uu = _dot(u, u)
    s = np.clip(_dot(p - a, u) / np.maximum(uu, 1e-30), 0.0, 1.0)
    return a + s[..., None] * u


def closest_point_segment_ray(p, d, a, b) -> np.ndarray:
    """Point of the segment a-b (..., 3) closest to the ray p + t d, t >= 0 (d (..., 3) unit) ->
    (..., 3) (Ericson 2005, "Real-time collision detection" §5.1.9, with the ray's t unbounded
    above). Where the two are parallel (sin^2 < PARALLEL_EPS) every segment point is equally close
    to the line: the one closest to p is taken, the end the ray leaves from."""
    p, d, a, b = _f64(p, d, a, b)
    u = b - a
    w = a - p
    uu, ud, uw, dw = _dot(u, u), _dot(u, d), _dot(u, w), _dot(d, w)
    uus = np.maximum(uu, 1e-30)
    denom = uu - ud * ud
    s_near = np.clip(-uw / uus, 0.0, 1.0)  # closest to p
    s = np.clip((ud * dw - uw) / np.maximum(denom, 1e-30), 0.0, 1.0)
    s = np.where(denom > PARALLEL_EPS * uu, s, s_near)
    s = np.where(dw + s * ud < 0.0, s_near, s)  # the closest line point is behind p: clamp t to 0
    return a + s[..., None] * u


def _capsule_side_ao(p, n, a, b, r) -> np.ndarray:
    """The thin-cylinder side term of capsule_ao's "line" model at p (..., 3), at least r from the
    segment a-b. -> (...), not clamped."""
    u = b - a
    length = _norm(u)
    uh = u / np.maximum(length, 1e-30)[..., None]
    l0 = _dot(a - p, uh)  # a and b along the line, from the foot point of p
    l1 = l0 + length
    hv = a - l0[..., None] * uh - p  # p -> its foot point on the line
    h = np.maximum(_norm(hv), np.maximum(LINE_MIN_H * r, 1e-30))
    zf, nu = _dot(n, hv), _dot(n, uh)
    # keep the part of the line above the receiver's plane, z(l) = zf + l nu >= 0
    flat = np.abs(nu) <= 1e-12
    lz = -zf / np.where(flat, 1.0, nu)
    lo = np.where(nu > 0.0, np.maximum(l0, lz), l0)
    hi = np.where(flat & (zf < 0.0), lo, np.where(nu < 0.0, np.minimum(l1, lz), l1))
    hi = np.maximum(hi, lo)
    h2 = h * h

    def i0(x):  # int dl / (h^2 + l^2)^2
        return x / (2.0 * h2 * (h2 + x * x)) + np.arctan(x / h) / (2.0 * h2 * h)

    def i1(x):  # int l dl / (h^2 + l^2)^2
        return -0.5 / (h2 + x * x)

    return 2.0 * r * h / np.pi * (zf * (i0(hi) - i0(lo)) + nu * (i1(hi) - i1(lo)))


def capsule_ao(p, n, a, b, r, method: str = "line") -> np.ndarray:
    """Cosine-weighted sky occlusion of a capsule (segment a-b (..., 3), radius r (...)) at p (..., 3)
    with unit normal n (..., 3). -> (...) in [0, 1]. Methods (dirlight/occlusionstudy.py measures both against
    ray-cast capsules):
    - "sphere": sphere_ao of one sphere at the segment point closest to p. Of the single-sphere
      choices measured (closest to p, closest to the normal ray p + t n, the best of 16 along the
      segment) it has the smallest largest error and is continuous in p; all of them miss the
      cylinder's length (a lower bound: the capsule contains the sphere).
    - "line" (default): the capsule as its two end half-spheres (the mean of the end spheres' AO)
      plus its side as a thin cylinder: a slice dl at distance D shows 2 r sin(beta) dl = 2 r h dl / D
      (h: distance from p to the line) and blocks (z / D)(2 r h / D) dl / (pi D^2), which
      integrates in closed form over the part of the segment above the receiver's plane (the
      linear-light integrals int dl / (h^2 + l^2)^2 and int l dl / (h^2 + l^2)^2); never less than
      the "sphere" lower bound. Exact in the far field, where the sphere alone is up to
      1 + 2 L / (pi r) times too small.
    Inside the capsule (distance s < r from the segment), "sphere" is sphere_ao's own blend, and
    "line" blends the side term taken at the surface point straight out from the segment (the
    ends at p itself) linearly in s / r to 1 on the segment, as sphere_ao does; both are
    continuous at the surface. (Evaluating a sphere term at a point constructed to lie on its
    surface would cost the float32 twin sqrt(eps) ~ 3e-4: F ~ sqrt(D - r) there.)"""
    if method not in CAPSULE_AO_METHODS:
        raise ValueError(f"unknown capsule AO method {method!r} (one of {', '.join(CAPSULE_AO_METHODS)})")
    p, n, a, b, r = _f64(p, n, a, b, r)
    x = closest_point_segment(p, a, b)
    near = sphere_ao(p, n, x, r)
    if method == "sphere":
        return np.clip(near, 0.0, 1.0)
    sphere = _norm(b - a) <= LINE_MIN_LENGTH * r  # a sphere: exactly sphere_ao, inside too
    out = p - x
    s = _norm(out)
    inside = s < r
    safe = np.where(s[..., None] > 0.0, out / np.maximum(s, 1e-30)[..., None], n)  # any direction on the axis
    q = np.where(inside[..., None], x + r[..., None] * safe, p)
    side = np.where(_norm(b - a) > LINE_MIN_LENGTH * r, _capsule_side_ao(q, n, a, b, r), 0.0)
    f = np.clip(side + 0.5 * (sphere_ao(p, n, a, r) + sphere_ao(p, n, b, r)), 0.0, 1.0)
    t = s / np.maximum(r, 1e-30)
    f = np.where(inside, 1.0 - t * (1.0 - f), f)
    return np.clip(np.where(r <= 0.0, 0.0, np.where(sphere, near, np.maximum(f, near))), 0.0, 1.0)


def capsule_directional_visibility(p, d, a, b, r, cone_half_angle, method: str = "exact") -> np.ndarray:
    """directional_visibility of a capsule (segment a-b (..., 3), radius r (...)), as one sphere at
    the segment point closest to the light's axis ray p + t d (closest_point_segment_ray). -> (...)."""
    return directional_visibility(p, d, closest_point_segment_ray(p, d, a, b), r, cone_half_angle, method)


# ---------------------------------------------------------------- influence distance
def influence_fade(p, c, r, influence) -> np.ndarray:
    """Weight of an occluder's occlusion at p (..., 3) from a sphere (c (..., 3), r (...)) that acts
    within `influence` (...) metres of its centre: 1 up to FADE_START x influence, then
    1 - smoothstep to exactly 0, with zero slope, at distance `influence`; 0 beyond it and for
    influence <= 0. Apply as 1 - weight (1 - visibility) (faded_visibility). -> (...) in [0, 1]."""
    p, c, r, influence = _f64(p, c, r, influence)
    dist = _norm(c - p)
    start = FADE_START * influence
    w = 1.0 - _smoothstep(start, influence, dist)
    return np.where(influence > 0.0, w, 0.0)


def capsule_influence_fade(p, a, b, r, influence) -> np.ndarray:
    """influence_fade measured from the capsule's segment a-b (..., 3) (its closest point to p)."""
    return influence_fade(p, closest_point_segment(p, a, b), r, influence)


def faded_visibility(visibility, weight) -> np.ndarray:
    """An occluder's visibility (...) with its occlusion scaled by weight (...): 1 - w (1 - v).
    Several occluders' faded visibilities multiply."""
    visibility, weight = _f64(visibility, weight)
    return 1.0 - weight * (1.0 - visibility)


# ---------------------------------------------------------------- prop cones (baker/props.py)
def cone_ao(n, axis, cos_aperture) -> np.ndarray:
    """Cosine-weighted fraction of a uniform sky at a receiver (unit normal n (..., 3)) hidden by an
    occlusion cone (unit axis (..., 3), cos of its half-angle theta (...), any theta in [0, pi]).

    A cap of half-angle theta <= 90 deg is what a sphere of radius sin(theta) at unit distance
    subtends, so it is sphere_ao of that sphere (exact above, across and below the horizon); a cap
    over 90 deg hides all but its complement, a cap of pi - theta around -axis:
    1 - sphere_ao(-axis, sin theta). Both give (1 + n.axis) / 2 at 90 deg. -> (...) in [0, 1]."""
    n, axis, c = _f64(n, axis, cos_aperture)
    c = np.clip(c, -1.0, 1.0)
    s = np.sqrt(np.maximum(1.0 - c * c, 0.0))
    zero = np.zeros_like(axis)
    small = sphere_ao(zero, n, axis, s)
    large = 1.0 - sphere_ao(zero, n, -axis, s)
    return np.clip(np.where(c >= 0.0, small, large), 0.0, 1.0)


def cone_directional_visibility(d, axis, cos_aperture, cone_half_angle, method: str = "exact") -> np.ndarray:
    """Visible fraction of the light cone (unit d (..., 3), half-angle cone_half_angle (...)) past an
    occlusion cone (unit axis (..., 3), cos_aperture (...)): cone_visibility of their angle. -> (...)."""
    d, axis, c = _f64(d, axis, cos_aperture)
    return cone_visibility(_angle(d, axis), np.arccos(np.clip(c, -1.0, 1.0)), cone_half_angle, method)


def box_distance(q, lo, hi) -> np.ndarray:
    """Distance from points q (..., 3) to the box [lo, hi] (3,), 0 inside: the prop's influence fade
    is influence_fade measured from its box. -> (...)."""
    q, lo, hi = _f64(q, lo, hi)
    c, h = 0.5 * (lo + hi), 0.5 * (hi - lo)
    return _norm(np.maximum(np.abs(q - c) - h, 0.0))
