"""Compiled kernels (numba) of baker/post.py's chart filter and dilation (docs/bake.md).

The numpy versions they replace built, for every window offset, full-map temporaries of shape
(H, W, C): 49 offsets x a 30-channel map per filter call, over every texel of the map, chart or
empty. These loop over the valid texels only and keep one window's weights in registers. The
numpy versions stay in post.py as the tests' references (chart_filter_reference,
dilate_reference).
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def _window(valid, labels, normals, y, x, oy, ox, g, power, wt):
    """The filter weights of texel (y, x)'s window into wt (m,) -> their sum. Texel j of offset o
    weighs g[o] max(0, n_i . n_j)^power when valid and in texel i's chart (the centre g[o], no
    normal term), else 0; valid (H, W) bool, labels (H, W) int, normals (H, W, 3), power a
    scalar of the normals' dtype."""
    h, w = valid.shape
    lab = labels[y, x]
    n0, n1, n2 = normals[y, x, 0], normals[y, x, 1], normals[y, x, 2]
    s = 0.0
    for o in range(oy.shape[0]):
        yy, xx = y + oy[o], x + ox[o]
        v = 0.0
        if 0 <= yy < h and 0 <= xx < w and valid[yy, xx] and labels[yy, xx] == lab:
            if oy[o] == 0 and ox[o] == 0:
                v = g[o]
            else:
                d = n0 * normals[yy, xx, 0] + n1 * normals[yy, xx, 1] + n2 * normals[yy, xx, 2]
                if d > 0:  # in the normals' precision, as the numpy reference (power has their type)
                    v = g[o] * (d ** power)
        wt[o] = v
        s += v
    return s


@numba.njit(cache=True, nogil=True, parallel=True)
def filter_gram(valid, labels, normals, rows, cols, oy, ox, g, power):
    """Per texel (rows, cols) (n,) of the map: the weighted Gram matrix of the quadratic basis
    phi(d) = (1, dx, dy, dx^2, dx dy, dy^2) over its window -> gram (n, 6, 6), wsum (n,) the
    window's weight sum. oy, ox (m,) int window offsets, g (m,) their Gaussian weights. Each
    entry is sum_o w_o (phi_a phi_b)(o), the integer product first, as the numpy reference."""
    n, m = rows.shape[0], oy.shape[0]
    gram = np.zeros((n, 6, 6))
    wsum = np.zeros(n)
    prod = np.empty((m, 6, 6))  # phi_a phi_b per offset: small integers, exact
    for o in range(m):
        dx, dy = float(ox[o]), float(oy[o])
        phi = (1.0, dx, dy, dx * dx, dx * dy, dy * dy)
        for a in range(6):
            for b in range(6):
                prod[o, a, b] = phi[a] * phi[b]
    for t in numba.prange(n):
        wt = np.empty(m)
        wsum[t] = _window(valid, labels, normals, rows[t], cols[t], oy, ox, g, power, wt)
        for o in range(m):
            if wt[o] == 0.0:
                continue
            for a in range(6):
                for b in range(a, 6):
                    gram[t, a, b] += wt[o] * prod[o, a, b]
        for a in range(6):
            for b in range(a):
                gram[t, a, b] = gram[t, b, a]
    return gram, wsum


@numba.njit(cache=True, nogil=True, parallel=True)
def quadratic_lead(gram, scale, lead, well):
    """Per Gram matrix (n, 6, 6): scaled unit-free by scale (6,), well-posed when its smallest
    eigenvalue is positive and above 1e-4 of its largest -> well (n,) bool and lead (n, 6) the
    first row of its inverse (times scale; 0 where not well-posed), both written in place."""
    n = gram.shape[0]
    for t in numba.prange(n):
        gs = np.empty((6, 6))
        for a in range(6):
            for b in range(6):
                gs[a, b] = gram[t, a, b] * scale[a] * scale[b]
        eig = np.linalg.eigvalsh(gs)
        ok = eig[0] > 1e-4 * max(eig[5], 1e-30) and eig[0] > 0
        well[t] = ok
        if ok:
            e1 = np.zeros((6, 1))
            e1[0, 0] = 1.0
            x = np.linalg.solve(gs, e1)
            for a in range(6):
                lead[t, a] = x[a, 0] * scale[a]
        else:
            for a in range(6):
                lead[t, a] = 0.0


@numba.njit(cache=True, nogil=True, parallel=True)
def filter_apply(img, valid, labels, normals, rows, cols, oy, ox, g, power, lead, quad, order):
    """The filtered value of every texel (rows, cols) (n,): img (H, W, C) -> out (n, C) float64
    and ok (n,) bool (its window had weight; elsewhere the texel keeps its value).

    order 0: the weighted mean. order 2: sum_j w_j (lead[t] . phi(j - i)) img_j where quad[t]
    (the quadratic fit is well-posed: lead (n, 6) its row of the inverse Gram matrix), else the
    weighted mean."""
    n, m, c = rows.shape[0], oy.shape[0], img.shape[2]
    out = np.zeros((n, c))
    ok = np.zeros(n, np.bool_)
    for t in numba.prange(n):
        wt = np.empty(m)
        y, x = rows[t], cols[t]
        s = _window(valid, labels, normals, y, x, oy, ox, g, power, wt)
        if not s > 0:
            continue
        ok[t] = True
        use_quad = order == 2 and quad[t]
        for o in range(m):
            if wt[o] == 0.0:
                continue
            if use_quad:
                dx, dy = float(ox[o]), float(oy[o])
                coef = wt[o] * (lead[t, 0] + lead[t, 1] * dx + lead[t, 2] * dy + lead[t, 3] * dx * dx
                                + lead[t, 4] * dx * dy + lead[t, 5] * dy * dy)
            else:
                coef = wt[o] / s
            yy, xx = y + oy[o], x + ox[o]
            for k in range(c):
                out[t, k] += coef * img[yy, xx, k]
    return out, ok


@numba.njit(cache=True, nogil=True)
def dilate_rings(img, valid, rings):
    """In place: fill invalid texels of img (H, W, C) ring by ring with the mean of their valid
    8-neighbours (valid (H, W) bool, grown in place), at most `rings` rings. The neighbours are
    summed in the numpy reference's order, in img's own precision, so a finite result is the same
    to the bit (the reference also multiplies the invalid neighbours by 0, which turns an inf or
    NaN there into NaN; this skips them). One thread: a ring is a few milliseconds of work, and a
    parallel region per ring waited on a starved thread on a loaded machine."""
    h, w = valid.shape
    c = img.shape[2]
    grow = np.zeros((h, w), np.bool_)
    zero = np.zeros(1, img.dtype)[0]
    one = np.ones(1, img.dtype)[0]
    for _ in range(rings):
        n_invalid = 0
        n_grow = 0
        acc = np.empty(c, img.dtype)
        for y in range(h):
            for x in range(w):
                grow[y, x] = False
                if valid[y, x]:
                    continue
                n_invalid += 1
                cnt = zero
                for k in range(c):
                    acc[k] = zero
                for dy in range(-1, 2):
                    for dx in range(-1, 2):
                        yy, xx = y + dy, x + dx
                        if (dx == 0 and dy == 0) or yy < 0 or yy >= h or xx < 0 or xx >= w or not valid[yy, xx]:
                            continue
                        cnt += one
                        for k in range(c):
                            acc[k] += img[yy, xx, k]
                if cnt > zero:
                    grow[y, x] = True
                    n_grow += 1
                    for k in range(c):
                        img[y, x, k] = acc[k] / cnt
        if n_invalid == 0 or n_grow == 0:
            break
        for y in range(h):
            for x in range(w):
                if grow[y, x]:
                    valid[y, x] = True
