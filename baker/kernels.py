"""Compiled per-ray loops (numba): the work between two embreex calls, fused, so the bake runs
near the ray tracer's own rate. Each kernel has the numpy reference it replaces in a test."""

from __future__ import annotations

import numba
import numpy as np

from baker.sh import K00, K1, K2, K20, K22


@numba.njit(cache=True, fastmath=True, nogil=True)
def shade_gather(geom, prim, u, v, tfar, origins, dirs, face_normal, closed, one_sided, near, uv1, twin_uv1, has_twin, exitant,
                 push_id, push_wall, push_donor, sky_zenith, sky_horizon, has_sky, texel_face, texel_normal, weight, k):
    """Incident radiance of one gather pass's rays, projected per texel.

    geom (n*k,) embree geomID (-1 = miss), prim (n*k,) hit triangle, tfar (n*k,) hit distance;
    a back face is black (the back of a one-sided surface is no surface; the back of a
    double-sided one is, but its light is not baked: integrate.py) and counts towards the
    backface fraction when its mesh is closed (closed (T,) bool: the texel is inside a solid) or
    when it is one-sided (one_sided (T,) bool) and nearer than near (n,) metres (the texel is
    behind or inside open geometry); u, v (n*k,) embree barycentrics; origins, dirs (n*k, 3) world
    ray directions; face_normal (T, 3); uv1 (T, 3, 2); twin_uv1 (T, 3, 2), has_twin (T,): a back
    face hit on a triangle with has_twin (a double-sided triangle split into two sides,
    baker/sides.py) reads its back copy's texels at twin_uv1 instead of nothing; exitant (H, W, 3) diffuse exitant radiance
    or a (0, 0, 3) array in pass 0; push_id (H, W) int32 the pushed texels' rows in push_wall
    (P, 4) and push_donor (P,) (baker.texels.push_out; -1 or a (0, 0) map: none): a hit behind
    a pushed texel's wall (push_wall[j, :3] . p < push_wall[j, 3]) reads its donor texel (flat
    index into exitant) instead; sky zenith/horizon (3,); texel_face, texel_normal (n, 3) each
    texel's face and shading normal; weight the estimator's weight per ray (2 pi / k for uniform
    hemisphere rays). Every ray is projected onto the world-space SH basis of its own direction
    and onto the cosine at the shading normal, so each texel may have its own pattern.
    Rays below the face plane, on back faces, or missing with no sky carry nothing. Returns
    acc (n, 3, 10): per channel the 9 world-space SH coefficients (baker/sh.py order, docs/design.md §3.1) and the
    irradiance at the shading normal; backface fraction (n,).
    """
    n = geom.shape[0] // k
    h, w = exitant.shape[0], exitant.shape[1]
    acc = np.zeros((n, 3, 10), np.float32)
    back = np.zeros(n, np.float32)
    rad = np.zeros((3, k), np.float32)  # one texel's rays, channel-major so the dot products vectorise
    basis = np.zeros((10, k), np.float32)  # their 9 SH basis values (baker.sh.basis) and cos at the normal
    c0, c1, c2, c3, c4 = np.float32(K00), np.float32(K1), np.float32(K2), np.float32(K20), np.float32(K22)
    # one texel's rays whose taps were pushed out from behind a wall (3.6 % of the room's texels, a
    # quarter of the street's): s, ya, xa, yb, xb and the four bilinear weights, read after its
    # other rays. Out of the per-ray loop, that path makes the kernel ~20 % faster on the room, bit
    # for bit (presumably its code there cost every ray registers: docs/bake.md#ray-rate).
    pend_i = np.zeros((k, 5), np.int64)
    pend_f = np.zeros((k, 4), np.float64)
    for t in range(n):
        nb = 0
        npend = 0
        rad[:] = 0
        fx_, fy_, fz_ = texel_face[t, 0], texel_face[t, 1], texel_face[t, 2]
        nx_, ny_, nz_ = texel_normal[t, 0], texel_normal[t, 1], texel_normal[t, 2]
        for s in range(k):  # world-space basis of every ray's direction (branch-free: vectorises)
            i = t * k + s
            dx, dy, dz = dirs[i, 0], dirs[i, 1], dirs[i, 2]
            basis[0, s] = c0
            basis[1, s] = c1 * dy
            basis[2, s] = c1 * dz
            basis[3, s] = c1 * dx
            basis[4, s] = c2 * dx * dy
            basis[5, s] = c2 * dy * dz
            basis[6, s] = c3 * (np.float32(3.0) * dz * dz - np.float32(1.0))
            basis[7, s] = c2 * dx * dz
            basis[8, s] = c4 * (dx * dx - dy * dy)
            basis[9, s] = max(nx_ * dx + ny_ * dy + nz_ * dz, np.float32(0.0))
        for s in range(k):
            i = t * k + s
            if fx_ * dirs[i, 0] + fy_ * dirs[i, 1] + fz_ * dirs[i, 2] <= 0:
                continue  # below the face plane: carries nothing
            p = prim[i] if geom[i] >= 0 else -1
            r = np.float32(0.0)
            g = np.float32(0.0)
            b = np.float32(0.0)
            if p < 0:
                if not has_sky:
                    continue
                y = min(max(dirs[i, 1], np.float32(0.0)), np.float32(1.0))
                r = sky_horizon[0] + (sky_zenith[0] - sky_horizon[0]) * y
                g = sky_horizon[1] + (sky_zenith[1] - sky_horizon[1]) * y
                b = sky_horizon[2] + (sky_zenith[2] - sky_horizon[2]) * y
            else:
                twin = False  # scalar loads: a row view (face_normal[p]) costs a reference count a ray
                if face_normal[p, 0] * dirs[i, 0] + face_normal[p, 1] * dirs[i, 1] + face_normal[p, 2] * dirs[i, 2] >= 0:
                    if not has_twin[p]:
                        if closed[p] or (one_sided[p] and tfar[i] < near[t]):
                            nb += 1  # the back of a solid, or of a wall right beside: the texel is inside or behind it
                        continue
                    twin = True
                if h == 0:
                    continue
                a0 = np.float32(1.0) - u[i] - v[i]
                if twin:
                    x = (a0 * twin_uv1[p, 0, 0] + u[i] * twin_uv1[p, 1, 0] + v[i] * twin_uv1[p, 2, 0]) * w - np.float32(0.5)
                    yy = (a0 * twin_uv1[p, 0, 1] + u[i] * twin_uv1[p, 1, 1] + v[i] * twin_uv1[p, 2, 1]) * h - np.float32(0.5)
                else:
                    x = (a0 * uv1[p, 0, 0] + u[i] * uv1[p, 1, 0] + v[i] * uv1[p, 2, 0]) * w - np.float32(0.5)
                    yy = (a0 * uv1[p, 0, 1] + u[i] * uv1[p, 1, 1] + v[i] * uv1[p, 2, 1]) * h - np.float32(0.5)
                x0 = np.int32(np.floor(x))
                y0 = np.int32(np.floor(yy))
                fx = x - x0
                fy = yy - y0
                xa = min(max(x0, 0), w - 1)
                xb = min(max(x0 + 1, 0), w - 1)
                ya = min(max(y0, 0), h - 1)
                yb = min(max(y0 + 1, 0), h - 1)
                w00 = (1 - fx) * (1 - fy)
                w01 = fx * (1 - fy)
                w10 = (1 - fx) * fy
                w11 = fx * fy
                if push_id.shape[0] == 0 or (push_id[ya, xa] < 0 and push_id[ya, xb] < 0 and push_id[yb, xa] < 0
                                             and push_id[yb, xb] < 0):
                    r = w00 * exitant[ya, xa, 0] + w01 * exitant[ya, xb, 0] + w10 * exitant[yb, xa, 0] + w11 * exitant[yb, xb, 0]
                    g = w00 * exitant[ya, xa, 1] + w01 * exitant[ya, xb, 1] + w10 * exitant[yb, xa, 1] + w11 * exitant[yb, xb, 1]
                    b = w00 * exitant[ya, xa, 2] + w01 * exitant[ya, xb, 2] + w10 * exitant[yb, xa, 2] + w11 * exitant[yb, xb, 2]
                else:  # a tap was pushed out from behind a wall: after this texel's other rays
                    pend_i[npend, 0] = s
                    pend_i[npend, 1] = ya
                    pend_i[npend, 2] = xa
                    pend_i[npend, 3] = yb
                    pend_i[npend, 4] = xb
                    pend_f[npend, 0] = w00
                    pend_f[npend, 1] = w01
                    pend_f[npend, 2] = w10
                    pend_f[npend, 3] = w11
                    npend += 1
            rad[0, s] = r
            rad[1, s] = g
            rad[2, s] = b
        for q in range(npend):  # the pushed taps: the hit may lie behind the wall (_behind_wall)
            s = pend_i[q, 0]
            i = t * k + s
            px = origins[i, 0] + dirs[i, 0] * tfar[i]
            py = origins[i, 1] + dirs[i, 1] * tfar[i]
            pz = origins[i, 2] + dirs[i, 2] * tfar[i]
            ya, xa, yb, xb = pend_i[q, 1], pend_i[q, 2], pend_i[q, 3], pend_i[q, 4]
            r = np.float32(0.0)
            g = np.float32(0.0)
            b = np.float32(0.0)
            for ty, tx, wt in ((ya, xa, pend_f[q, 0]), (ya, xb, pend_f[q, 1]), (yb, xa, pend_f[q, 2]), (yb, xb, pend_f[q, 3])):
                sy, sx = _behind_wall(push_id, push_wall, push_donor, ty, tx, px, py, pz, w)
                r += wt * exitant[sy, sx, 0]
                g += wt * exitant[sy, sx, 1]
                b += wt * exitant[sy, sx, 2]
            rad[0, s] = r
            rad[1, s] = g
            rad[2, s] = b
        for c in range(3):
            for j in range(10):
                a = np.float32(0.0)
                for s in range(k):
                    a += basis[j, s] * rad[c, s]
                acc[t, c, j] = a * weight
        back[t] = nb / k
    return acc, back


@numba.njit(cache=True, nogil=True, inline="always")
def _behind_wall(push_id, push_wall, push_donor, y, x, px, py, pz, w):
    """The texel a hit at p reads for lightmap tap (y, x): its donor when the tap was pushed out
    from behind a wall and p lies behind that wall, else the tap itself."""
    j = push_id[y, x]
    if j >= 0 and push_donor[j] >= 0:
        if push_wall[j, 0] * px + push_wall[j, 1] * py + push_wall[j, 2] * pz < push_wall[j, 3]:
            return push_donor[j] // w, push_donor[j] % w
    return y, x


@numba.njit(cache=True, fastmath=True, nogil=True)
def gather_rays(position, face_normal, frames, azimuth, jitter, eps):
    """Rays of every texel through its own stratified uniform-hemisphere pattern.

    position, face_normal (n, 3), frames (n, 3, 3) rows (t, b, n), azimuth (k, 2) the
    (cos, sin) of each sample's phi, shared by the chunk (each texel's frame turns it), jitter
    (n, k) uniform in [0, 1) per texel -> origins, dirs (n*k, 3) float32 (the local directions
    are dirs in the frame's rows; not written out, the bake does not need them). Sample
    s < gx gy (gx = floor(sqrt k), gy = k // gx; the layout of baker.sampling.stratified) has
    cos(theta) = (s % gx + jitter) / gx, the rest cos(theta) = jitter. Origins are offset by eps along the face normal."""
    n, k = position.shape[0], jitter.shape[1]
    gx = 1
    while (gx + 1) * (gx + 1) <= k:
        gx += 1
    grid = gx * (k // gx)
    base = np.zeros(k, np.float32)  # cos(theta) = base + scale x jitter: stratum s % gx, or all of [0, 1)
    scale = np.ones(k, np.float32)
    for s in range(grid):
        base[s] = np.float32(s % gx) / np.float32(gx)
        scale[s] = np.float32(1.0) / np.float32(gx)
    o = np.empty((n * k, 3), np.float32)
    d = np.empty((n * k, 3), np.float32)
    for t in range(n):
        ox = position[t, 0] + face_normal[t, 0] * eps
        oy = position[t, 1] + face_normal[t, 1] * eps
        oz = position[t, 2] + face_normal[t, 2] * eps
        for s in range(k):
            z = min(base[s] + scale[s] * jitter[t, s], np.float32(1.0))
            r = np.sqrt(max(np.float32(0.0), np.float32(1.0) - z * z))
            lx = r * azimuth[s, 0]
            ly = r * azimuth[s, 1]
            i = t * k + s
            o[i, 0] = ox
            o[i, 1] = oy
            o[i, 2] = oz
            for c in range(3):
                d[i, c] = lx * frames[t, 0, c] + ly * frames[t, 1, c] + z * frames[t, 2, c]
    return o, d


def warm() -> None:
    """Load (or compile) both gather kernels for the argument types the bake passes them, on one
    texel of two rays. Each local Dask worker imports baker.kernelwarm, which calls this, as it
    starts: its first gather task then does not wait on numba's cache (tests/test_kernels.py
    checks that a bake's gather needs no other signature)."""
    n, k, t = 1, 2, 1
    f32, i32 = np.float32, np.int32
    o, d = gather_rays(np.zeros((n, 3), f32), np.array([[0, 0, 1]], f32), np.eye(3, dtype=f32)[None].copy(),
                       np.array([[1, 0], [0, 1]], f32), np.full((n, k), 0.5, f32), f32(0.01))
    shade_gather(np.zeros(n * k, i32), np.zeros(n * k, i32), np.zeros(n * k, f32), np.zeros(n * k, f32),
                 np.ones(n * k, f32), o, d, np.zeros((t, 3), f32), np.zeros(t, bool), np.zeros(t, bool),
                 np.zeros(n, f32), np.zeros((t, 3, 2), f32), np.zeros((t, 3, 2), f32), np.zeros(t, bool),
                 np.zeros((1, 1, 3), f32), np.zeros((0, 0), i32), np.zeros((0, 4), f32), np.zeros(0, np.int64),
                 np.ones(3, f32), np.ones(3, f32), True, np.array([[0, 0, 1]], f32), np.array([[0, 0, 1]], f32),
                 f32(np.pi), k)
