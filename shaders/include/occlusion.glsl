// Occlusion by dynamic spheres and capsules: sky (ambient) occlusion, cone-light visibility,
// spherical-cap intersections, the influence fade. The numpy twin is baker/occlusion.py (same names,
// branches and epsilons; the formulas and their sources are in its docstrings);
// tests/test_occlusion.py renders one against the other. Angles in radians, directions unit.
#ifndef OCCLUSION_GLSL
#define OCCLUSION_GLSL

#include "common.glsl"

const float OCC_EPS = 1e-7;           // baker.occlusion.EPS: relative guard of divisions
const float OCC_TINY = 1e-30;         // absolute guard of divisions by a radius or a length
const float CONE_EPS = 1e-4;          // a light cone narrower than this is a ray
const float PARALLEL_EPS = 1e-6;      // sin^2 below which a ray and a segment are parallel
const float FADE_START = 0.75;        // the fade starts at FADE_START x influence
const float AMBIENT_REACH = 8.0;      // x r: the occluder passes' influence of the ambient part
const float LINE_MIN_H = 1e-2;        // x r: the line model's distance to the axis floor
const float LINE_MIN_LENGTH = 1e-4;   // x r: a shorter capsule is a sphere
const int OCC_EXACT = 0;              // cap intersection: Mazonka 2012
const int OCC_APPROX = 1;             // cap intersection: Oat & Sander 2007
const int CAPSULE_LINE = 0;           // capsule_ao: end spheres + thin-cylinder side
const int CAPSULE_SPHERE = 1;         // capsule_ao: one sphere at the segment point closest to p

// numpy's arctan2, which gives 0 where GLSL's atan(0, 0) is undefined
float occ_atan2(float y, float x)
{
    return (x == 0.0 && y == 0.0) ? 0.0 : atan(y, x);
}

// acos through atan: Mesa's lowering of GLSL asin/acos is a polynomial with errors up to 4e-4 rad
// (measured on llvmpipe; atan: 3e-6), far more than float32 rounding; this file calls neither
float occ_acos(float y)
{
    y = clamp(y, -1.0, 1.0);
    return occ_atan2(sqrt((1.0 - y) * (1.0 + y)), y);
}

// angle between u and v, any lengths: atan2(|u x v|, u.v), accurate near 0 and pi
float occ_angle(vec3 u, vec3 v)
{
    return occ_atan2(length(cross(u, v)), dot(u, v));
}

float occ_smoothstep(float e0, float e1, float x)
{
    float t = clamp((x - e0) / max(e1 - e0, OCC_TINY), 0.0, 1.0);
    return t * t * (3.0 - 2.0 * t);
}

// solid angle of a cap of half-angle theta: 2 pi (1 - cos theta) = 4 pi sin^2(theta / 2)
float cap_area(float theta)
{
    float s = sin(0.5 * theta);
    return 4.0 * PI * s * s;
}

// half-angle of the cone tangent to a sphere of radius r at distance dist: asin(r / dist) as
// atan2(r, the tangent length); pi/2 from inside
float sphere_half_angle(float dist, float r)
{
    return occ_atan2(max(r, 0.0), sqrt(max(dist - r, 0.0) * (dist + r)));
}

// ------------------------------------------------------------------ sphere ambient occlusion
// Cosine-weighted fraction of the sky blocked by a sphere: exact above, across and below the
// horizon (Howell's view factor), z = n.(c - p); inside, 1 - (D - z) / (2 r).
float sphere_ao(vec3 p, vec3 n, vec3 c, float r)
{
    vec3 v = c - p;
    float dist = length(v);
    float z = dot(n, v);
    float rs = max(r, OCC_TINY);
    float dd = max(dist, OCC_EPS * rs);
    float f;
    if (r <= 0.0) {
        f = 0.0;
    } else if (dist <= r) {
        f = 1.0 - (dist - z) / (2.0 * rs);
    } else if (z >= r) {
        f = z * r * r / (dd * dd * dd);
    } else if (z <= -r) {
        f = 0.0;
    } else {
        float q = sqrt(max(dist * dist - r * r, 0.0));
        float w = sqrt(max(r * r - z * z, 0.0));
        float m = sqrt(max(dist * dist - z * z, (OCC_EPS * rs) * (OCC_EPS * rs)));
        float y = clamp(-z * q / (rs * m), -1.0, 1.0);
        f = (z * r * r * occ_acos(y) / (dd * dd * dd) - q * w / (dd * dd) + occ_atan2(w, q)) / PI;
    }
    return clamp(f, 0.0, 1.0);
}

// sphere_ao without inverse trigonometry: across the horizon (z + r)^2 r / (4 D^3)
float sphere_ao_smooth(vec3 p, vec3 n, vec3 c, float r)
{
    vec3 v = c - p;
    float dist = length(v);
    float z = dot(n, v);
    float rs = max(r, OCC_TINY);
    float dd = max(dist, OCC_EPS * rs);
    float f;
    if (r <= 0.0) {
        f = 0.0;
    } else if (dist <= r) {
        f = 1.0 - dist / rs + (dist + z) * (dist + z) / (4.0 * rs * dd);
    } else if (z >= r) {
        f = z * r * r / (dd * dd * dd);
    } else if (z <= -r) {
        f = 0.0;
    } else {
        f = (z + r) * (z + r) * r / (4.0 * dd * dd * dd);
    }
    return clamp(f, 0.0, 1.0);
}

// ------------------------------------------------------------------ spherical caps
// cap_intersection_exact's cases and lens (Mazonka 2012 written with the half-angle formulas and
// l'Huilier's theorem), inputs in [0, pi]
float occ_cap_core(float t1, float t2, float a)
{
    float a1 = cap_area(t1);
    float a2 = cap_area(t2);
    float small = min(a1, a2);
    float out_;
    if (a >= t1 + t2) {
        out_ = 0.0;
    } else if (a <= abs(t1 - t2)) {
        out_ = small;
    } else if (a >= 2.0 * PI - t1 - t2) {
        out_ = a1 + a2 - 4.0 * PI;
    } else {
        float s = 0.5 * (a + t1 + t2);
        float sa = max(s - a, 0.0);
        float s1 = max(s - t1, 0.0);
        float s2 = max(s - t2, 0.0);
        float ss = min(s, PI);
        float sin_a = max(sin(sa), 0.0);
        float sin_1 = max(sin(s1), 0.0);
        float sin_2 = max(sin(s2), 0.0);
        float sin_s = max(sin(ss), 0.0);
        float psi1 = 2.0 * occ_atan2(sqrt(sin_a * sin_1), sqrt(sin_s * sin_2));
        float psi2 = 2.0 * occ_atan2(sqrt(sin_a * sin_2), sqrt(sin_s * sin_1));
        float e = 4.0 * occ_atan2(sqrt(max(sin(0.5 * ss) * sin(0.5 * sa) * sin(0.5 * s1) * sin(0.5 * s2), 0.0)),
                                  sqrt(max(cos(0.5 * ss) * cos(0.5 * sa) * cos(0.5 * s1) * cos(0.5 * s2), 0.0)));
        float h1 = sin(0.5 * t1);
        float h2 = sin(0.5 * t2);
        out_ = 4.0 * psi1 * h1 * h1 + 4.0 * psi2 * h2 * h2 - 2.0 * e;
    }
    return clamp(out_, 0.0, small);
}

// Solid angle of the intersection of two caps (half-angles theta1, theta2, axes alpha apart);
// a small cap on the rim of one over 90 degrees goes through the larger cap's complement.
float cap_intersection_exact(float theta1, float theta2, float alpha)
{
    float t1 = clamp(theta1, 0.0, PI);
    float t2 = clamp(theta2, 0.0, PI);
    float a = clamp(alpha, 0.0, PI);
    float lo = min(t1, t2);
    float hi = max(t1, t2);
    if (hi > 0.5 * PI && lo <= 0.5 * PI) {
        float small = cap_area(lo);
        return clamp(small - occ_cap_core(lo, PI - hi, PI - a), 0.0, small);
    }
    return occ_cap_core(lo, hi, a);
}

// Oat & Sander 2007: smoothstep of the angular overlap times the smaller cap's area
float cap_intersection_approx(float theta1, float theta2, float alpha)
{
    float t1 = clamp(theta1, 0.0, PI);
    float t2 = clamp(theta2, 0.0, PI);
    float a = clamp(alpha, 0.0, PI);
    float lo = min(t1, t2);
    float hi = max(t1, t2);
    float small = cap_area(lo);
    if (a <= hi - lo) {
        return small;
    }
    if (a >= t1 + t2) {
        return 0.0;
    }
    float k = 1.0 - clamp((a - (hi - lo)) / max(2.0 * lo, OCC_TINY), 0.0, 1.0);
    return k * k * (3.0 - 2.0 * k) * small;
}

// the talk's unweighted variant: fraction of the hemisphere's solid angle the sphere covers
float sphere_ao_solid_angle(vec3 p, vec3 n, vec3 c, float r)
{
    vec3 v = c - p;
    float dist = length(v);
    float frac = cap_intersection_exact(sphere_half_angle(dist, r), 0.5 * PI, occ_angle(n, v)) / (2.0 * PI);
    float t = dist / max(r, OCC_TINY);
    float f = dist <= r ? 1.0 - t * (1.0 - frac) : frac;
    return clamp(r <= 0.0 ? 0.0 : f, 0.0, 1.0);
}

// ------------------------------------------------------------------ directional occlusion
// visible fraction of a cone light (half-angle theta_l) alpha away from a cap of half-angle theta_s
float cone_visibility(float alpha, float theta_s, float theta_l, int method)
{
    if (theta_l < CONE_EPS) {
        return alpha < theta_s ? 0.0 : 1.0;
    }
    float inter = method == OCC_APPROX ? cap_intersection_approx(theta_l, theta_s, alpha)
                                       : cap_intersection_exact(theta_l, theta_s, alpha);
    return clamp(1.0 - inter / cap_area(theta_l), 0.0, 1.0);
}

// visible fraction of a cone light around d past a sphere; inside, blended to 0 at the centre
float directional_visibility(vec3 p, vec3 d, vec3 c, float r, float cone_half_angle, int method)
{
    vec3 v = c - p;
    float dist = length(v);
    float vis = cone_visibility(occ_angle(d, v), sphere_half_angle(dist, r), cone_half_angle, method);
    if (dist < r) {
        vis *= dist / max(r, OCC_TINY);
    }
    return r <= 0.0 ? 1.0 : vis;
}

// ------------------------------------------------------------------ capsules
vec3 closest_point_segment(vec3 p, vec3 a, vec3 b)
{
    vec3 u = b - a;
    float s = clamp(dot(p - a, u) / max(dot(u, u), OCC_TINY), 0.0, 1.0);
    return a + s * u;
}

// segment point closest to the ray p + t d, t >= 0 (Ericson 2005 §5.1.9); parallel: closest to p
vec3 closest_point_segment_ray(vec3 p, vec3 d, vec3 a, vec3 b)
{
    vec3 u = b - a;
    vec3 w = a - p;
    float uu = dot(u, u);
    float ud = dot(u, d);
    float uw = dot(u, w);
    float dw = dot(d, w);
    float denom = uu - ud * ud;
    float s_near = clamp(-uw / max(uu, OCC_TINY), 0.0, 1.0);
    float s = denom > PARALLEL_EPS * uu ? clamp((ud * dw - uw) / max(denom, OCC_TINY), 0.0, 1.0) : s_near;
    if (dw + s * ud < 0.0) {
        s = s_near;
    }
    return a + s * u;
}

float occ_line_i0(float x, float h)
{
    float h2 = h * h;
    return x / (2.0 * h2 * (h2 + x * x)) + atan(x / h) / (2.0 * h2 * h);
}

float occ_line_i1(float x, float h)
{
    return -0.5 / (h * h + x * x);
}

// the thin-cylinder side term of capsule_ao's line model at p, at least r from the segment
float capsule_side_ao(vec3 p, vec3 n, vec3 a, vec3 b, float r)
{
    vec3 u = b - a;
    float len = length(u);
    vec3 uh = u / max(len, OCC_TINY);
    float l0 = dot(a - p, uh);
    float l1 = l0 + len;
    vec3 hv = a - l0 * uh - p;
    float h = max(length(hv), max(LINE_MIN_H * r, OCC_TINY));
    float zf = dot(n, hv);
    float nu = dot(n, uh);
    bool flat_ = abs(nu) <= 1e-12;
    float lz = -zf / (flat_ ? 1.0 : nu);
    float lo = nu > 0.0 ? max(l0, lz) : l0;
    float hi = (flat_ && zf < 0.0) ? lo : (nu < 0.0 ? min(l1, lz) : l1);
    hi = max(hi, lo);
    return 2.0 * r * h / PI * (zf * (occ_line_i0(hi, h) - occ_line_i0(lo, h))
                               + nu * (occ_line_i1(hi, h) - occ_line_i1(lo, h)));
}

// cosine-weighted sky occlusion of a capsule: CAPSULE_LINE (end spheres + thin-cylinder side, at
// least the nearest sphere) or CAPSULE_SPHERE (the sphere at the segment point closest to p)
float capsule_ao(vec3 p, vec3 n, vec3 a, vec3 b, float r, int method)
{
    vec3 x = closest_point_segment(p, a, b);
    float near = sphere_ao(p, n, x, r);
    if (method == CAPSULE_SPHERE || length(b - a) <= LINE_MIN_LENGTH * r) {
        return clamp(near, 0.0, 1.0);  // a sphere: exactly sphere_ao, inside too
    }
    vec3 out_ = p - x;
    float s = length(out_);
    bool inside = s < r;
    vec3 safe = s > 0.0 ? out_ / max(s, OCC_TINY) : n;
    vec3 q = inside ? x + r * safe : p;
    float side = length(b - a) > LINE_MIN_LENGTH * r ? capsule_side_ao(q, n, a, b, r) : 0.0;
    float f = clamp(side + 0.5 * (sphere_ao(p, n, a, r) + sphere_ao(p, n, b, r)), 0.0, 1.0);
    if (inside) {
        f = 1.0 - s / max(r, OCC_TINY) * (1.0 - f);
    }
    return clamp(r <= 0.0 ? 0.0 : max(f, near), 0.0, 1.0);
}

// directional_visibility of a capsule: one sphere at the segment point closest to the light's ray
float capsule_directional_visibility(vec3 p, vec3 d, vec3 a, vec3 b, float r, float cone_half_angle, int method)
{
    return directional_visibility(p, d, closest_point_segment_ray(p, d, a, b), r, cone_half_angle, method);
}

// ------------------------------------------------------------------ influence distance
// 1 up to FADE_START x influence from the centre, then to exactly 0 with zero slope at influence
float influence_fade(vec3 p, vec3 c, float r, float influence)
{
    if (influence <= 0.0) {
        return 0.0;
    }
    float start = FADE_START * influence;
    return 1.0 - occ_smoothstep(start, influence, length(c - p));
}

float capsule_influence_fade(vec3 p, vec3 a, vec3 b, float r, float influence)
{
    return influence_fade(p, closest_point_segment(p, a, b), r, influence);
}

// an occluder's visibility with its occlusion scaled by the fade weight; several multiply
float faded_visibility(float visibility, float weight)
{
    return 1.0 - weight * (1.0 - visibility);
}

// ------------------------------------------------------------------ prop cones (baker/props.py)
// cosine-weighted sky fraction hidden by an occlusion cone (axis, cos of its half-angle): a cap up
// to 90 degrees is a sphere of radius sin(theta) at unit distance; over 90 degrees, all but the
// complement cap around -axis
float cone_ao(vec3 n, vec3 axis, float cos_aperture)
{
    float c = clamp(cos_aperture, -1.0, 1.0);
    float s = sqrt(max(1.0 - c * c, 0.0));
    if (c >= 0.0)
        return sphere_ao(vec3(0.0), n, axis, s);
    return clamp(1.0 - sphere_ao(vec3(0.0), n, -axis, s), 0.0, 1.0);
}

// visible fraction of the light cone around d past an occlusion cone
float cone_directional_visibility(vec3 d, vec3 axis, float cos_aperture, float cone_half_angle, int method)
{
    return cone_visibility(occ_angle(d, axis), occ_acos(cos_aperture), cone_half_angle, method);
}

// distance from q to the box [lo, hi], 0 inside
float box_distance(vec3 q, vec3 lo, vec3 hi)
{
    return length(max(abs(q - 0.5 * (lo + hi)) - 0.5 * (hi - lo), vec3(0.0)));
}

#endif
