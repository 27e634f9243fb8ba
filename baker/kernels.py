"""Compiled per-ray loops (numba): the work between two embreex calls, fused, so the bake runs
near the ray tracer's own rate. Each kernel has the numpy reference it replaces in a test."""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, fastmath=True, nogil=True)
def shade_gather(geom, prim, u, v, dirs, face_normal, closed, uv1, exitant, sky_zenith, sky_horizon, has_sky,
                 ng_local, local, proj_t, rot, k):
    """Incident radiance of one gather pass's rays, projected per texel.

    geom (n*k,) embree geomID (-1 = miss), prim (n*k,) hit triangle; closed (T,) bool, back faces
    of closed meshes count towards the backface fraction (open ones are just dark); u, v (n*k,) embree barycentrics; dirs (n*k, 3) world
    ray directions; face_normal (T, 3); uv1 (T, 3, 2); exitant (H, W, 3) diffuse exitant radiance
    or a (0, 0, 3) array in pass 0; sky zenith/horizon (3,); ng_local (n, 3) face normal in each
    texel's frame; local (k, 3) the pattern; proj_t (10, k) the pattern's SH basis and cos(theta)
    times the estimator weight; rot (n, 9, 9) each texel's SH rotation from its frame to world.
    Rays below the face plane, on back faces, or missing with no sky carry nothing. Returns
    acc (n, 3, 10): per channel the 9 world-space SH coefficients (DESIGN.md order) and the
    irradiance at the shading normal; backface fraction (n,).
    """
    n = geom.shape[0] // k
    h, w = exitant.shape[0], exitant.shape[1]
    acc = np.zeros((n, 3, 10), np.float32)
    back = np.zeros(n, np.float32)
    rad = np.zeros((3, k), np.float32)  # one texel's rays, channel-major so the dot products vectorise
    local_acc = np.zeros((3, 10), np.float32)
    for t in range(n):
        nb = 0
        rad[:] = 0
        for s in range(k):
            i = t * k + s
            if ng_local[t, 0] * local[s, 0] + ng_local[t, 1] * local[s, 1] + ng_local[t, 2] * local[s, 2] <= 0:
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
                fn = face_normal[p]
                if fn[0] * dirs[i, 0] + fn[1] * dirs[i, 1] + fn[2] * dirs[i, 2] >= 0:
                    if closed[p]:
                        nb += 1  # the back of a solid: the texel may sit inside it
                    continue
                if h == 0:
                    continue
                a0 = np.float32(1.0) - u[i] - v[i]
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
                r = w00 * exitant[ya, xa, 0] + w01 * exitant[ya, xb, 0] + w10 * exitant[yb, xa, 0] + w11 * exitant[yb, xb, 0]
                g = w00 * exitant[ya, xa, 1] + w01 * exitant[ya, xb, 1] + w10 * exitant[yb, xa, 1] + w11 * exitant[yb, xb, 1]
                b = w00 * exitant[ya, xa, 2] + w01 * exitant[ya, xb, 2] + w10 * exitant[yb, xa, 2] + w11 * exitant[yb, xb, 2]
            rad[0, s] = r
            rad[1, s] = g
            rad[2, s] = b
        for c in range(3):
            for j in range(10):
                a = np.float32(0.0)
                for s in range(k):
                    a += proj_t[j, s] * rad[c, s]
                local_acc[c, j] = a
        # SH from the texel's frame to world: c_world = M c_local (M from baker.sh.rotation_matrices)
        for c in range(3):
            for i in range(9):
                a = np.float32(0.0)
                for j in range(9):
                    a += rot[t, i, j] * local_acc[c, j]
                acc[t, c, i] = a
            acc[t, c, 9] = local_acc[c, 9]
        back[t] = nb / k
    return acc, back


@numba.njit(cache=True, nogil=True)
def gather_rays(position, face_normal, frames, local, eps):
    """Rays of every texel through the turned local pattern: position, face_normal (n, 3),
    frames (n, 3, 3) rows (t, b, n), local (k, 3) -> origins, dirs (n*k, 3) float32;
    origins are offset by eps along the face normal."""
    n, k = position.shape[0], local.shape[0]
    o = np.empty((n * k, 3), np.float32)
    d = np.empty((n * k, 3), np.float32)
    for t in range(n):
        ox = position[t, 0] + face_normal[t, 0] * eps
        oy = position[t, 1] + face_normal[t, 1] * eps
        oz = position[t, 2] + face_normal[t, 2] * eps
        for s in range(k):
            i = t * k + s
            o[i, 0] = ox
            o[i, 1] = oy
            o[i, 2] = oz
            for c in range(3):
                d[i, c] = local[s, 0] * frames[t, 0, c] + local[s, 1] * frames[t, 1, c] + local[s, 2] * frames[t, 2, c]
    return o, d
