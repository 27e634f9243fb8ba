"""Small image functions on lightmaps driven by a validity mask (ands/lightmapper style).

chart_filter and dilate run as compiled kernels (baker/postkernels.py) over the valid texels;
chart_filter_reference and dilate_reference are the numpy versions they replaced, kept as the
tests' references (tests/test_postkernels.py): dilate agrees to the bit, the filter to float32
rounding of its weights (numpy raises float32 cosines to the 8th power in float32, the kernel in
float64).
"""

from __future__ import annotations

import numpy as np

from baker import postkernels

DILATE_RINGS = 8  # texels of fill beyond chart borders: covers the padding and rejected texels


def to_map(values: np.ndarray, index: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Per-texel values (n, ...) at flat texel indices (n,) -> an (H, W, ...) map, zero elsewhere; size (W, H)."""
    w, h = size
    out = np.zeros((h * w, *values.shape[1:]), values.dtype)
    out[index] = values
    return out.reshape(h, w, *values.shape[1:])


def dilate(img: np.ndarray, valid: np.ndarray, rings: int = DILATE_RINGS) -> tuple[np.ndarray, np.ndarray]:
    """Fill invalid texels ring by ring with the mean of their valid 8-neighbours.

    img (H, W, ...) float, valid (H, W) bool -> (filled copy, grown mask). Values of valid texels
    never change. The compiled kernel (postkernels.dilate_rings) of dilate_reference.
    """
    h, w = valid.shape
    out = np.array(img, order="C", copy=True)
    grown = np.array(valid, bool, order="C", copy=True)
    if out.size:
        postkernels.dilate_rings(out.reshape(h, w, -1), grown, int(rings))
    return out, grown


def dilate_reference(img: np.ndarray, valid: np.ndarray, rings: int = DILATE_RINGS) -> tuple[np.ndarray, np.ndarray]:
    """dilate in numpy (the kernel's reference in the tests)."""
    img = img.copy()
    valid = valid.copy()
    h, w = valid.shape
    for _ in range(rings):
        if valid.all():
            break
        acc = np.zeros_like(img)
        cnt = np.zeros((h, w), np.float32)
        vf = valid.astype(np.float32)
        pi = np.pad(img * vf.reshape(h, w, *([1] * (img.ndim - 2))), [(1, 1), (1, 1)] + [(0, 0)] * (img.ndim - 2))
        pv = np.pad(vf, 1)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                if dx == 0 and dy == 0:
                    continue
                acc += pi[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
                cnt += pv[1 + dy : 1 + dy + h, 1 + dx : 1 + dx + w]
        grow = ~valid & (cnt > 0)
        if not grow.any():
            break
        img[grow] = acc[grow] / cnt[grow].reshape(-1, *([1] * (img.ndim - 2)))
        valid = valid | grow
    return img, valid


def chart_labels(covered: np.ndarray) -> np.ndarray:
    """(H, W) bool texels with samples -> (H, W) int32 chart id (0 = empty). Charts are packed at
    least PADDING texels apart, so 8-connected components of covered texels are the charts."""
    from scipy import ndimage

    labels, _ = ndimage.label(covered, structure=np.ones((3, 3), bool))
    return labels.astype(np.int32)


def _offsets(sigma: float) -> tuple[int, list[tuple[int, int]]]:
    """The filter window's radius and offsets (dy, dx): those whose Gaussian is at least 1e-3."""
    r = int(np.ceil(2 * sigma))
    return r, [(dy, dx) for dy in range(-r, r + 1) for dx in range(-r, r + 1)
               if np.exp(-(dx * dx + dy * dy) / (2 * sigma * sigma)) >= 1e-3]


def chart_filter(img: np.ndarray, valid: np.ndarray, labels: np.ndarray, normals: np.ndarray,
                 sigma: float, normal_power: float = 8.0, order: int = 0) -> np.ndarray:
    """chart_filter_reference (its docstring has the filter) as compiled kernels over the valid
    texels (baker/postkernels.py): the same result to float32 rounding of the weights."""
    if sigma <= 0:
        return img
    _, offsets = _offsets(sigma)
    oy = np.array([o[0] for o in offsets], np.int64)
    ox = np.array([o[1] for o in offsets], np.int64)
    g = np.exp(-(ox * ox + oy * oy) / (2 * sigma * sigma))
    valid = np.ascontiguousarray(valid, bool)
    labels = np.ascontiguousarray(labels)
    normals = np.ascontiguousarray(normals)
    rows, cols = np.nonzero(valid)
    power = normals.dtype.type(normal_power)  # the cosine's power in the normals' precision, as the reference
    if order == 2:
        lead, quad = _compiled_quadratic(valid, labels, normals, sigma, power, rows, cols, oy, ox, g)
    else:
        lead, quad = np.zeros((len(rows), 6)), np.zeros(len(rows), bool)
    values, ok = postkernels.filter_apply(np.ascontiguousarray(img), valid, labels, normals, rows, cols, oy, ox, g,
                                          power, lead, quad, int(order))
    out = img.copy()
    out[rows[ok], cols[ok]] = values[ok].astype(img.dtype)
    return out


def chart_filter_reference(img: np.ndarray, valid: np.ndarray, labels: np.ndarray, normals: np.ndarray,
                           sigma: float, normal_power: float = 8.0, order: int = 0) -> np.ndarray:
    """Cross-bilateral Gaussian blur of a lightmap, within each chart only.

    img (H, W, C), valid (H, W) bool, labels (H, W) chart ids, normals (H, W, 3) unit. Texel j
    contributes to texel i with weight g(|i - j|; sigma) max(0, n_i . n_j)^normal_power when both
    are valid and in one chart, so creases inside a chart stay sharp. sigma in texels; 0 = off.
    order 0: the weighted mean. order 2: the value at i of the weighted least-squares quadratic
    a + b . d + d' C d / 2 over the same window (local polynomial regression, Cleveland & Loader
    1996): a weighted mean of the same texels, with weights that are exact for quadratics. Near a
    chart's border the mean's window is one-sided and reads the texels further in: in a room's
    corner, where irradiance falls steeply towards the corner, +25% (tests/test_leaks.py's room);
    a symmetric window cancels that but still reads the curvature of a falloff (-7%); the
    quadratic does neither. Where the quadratic is ill-posed (a chart 1-2 texels wide) the mean
    stands.
    """
    if sigma <= 0:
        return img
    r, offsets = _offsets(sigma)
    h, w = valid.shape
    c = img.shape[2]
    pad = [(r, r), (r, r)]
    pi = np.pad(img, pad + [(0, 0)])
    pv = np.pad(valid, pad)
    pl = np.pad(labels, pad, constant_values=-1)
    pn = np.pad(normals, pad + [(0, 0)])

    def weight(dy: int, dx: int) -> tuple[tuple[slice, slice], np.ndarray]:
        g = np.exp(-(dx * dx + dy * dy) / (2 * sigma * sigma))
        sl = (slice(r + dy, r + dy + h), slice(r + dx, r + dx + w))
        wt = g * (pv[sl] & (pl[sl] == labels))
        if dx or dy:
            wt = wt * np.maximum(np.einsum("hwc,hwc->hw", pn[sl], normals), 0) ** normal_power
        return sl, wt

    out = img.copy()
    if order == 2:
        lead, quad, wsum = _quadratic_weights(valid, labels, normals, sigma, normal_power, offsets, weight)
        safe = np.where(wsum > 0, wsum, 1.0)
        acc = np.zeros((h, w, c), np.float64)
        for dy, dx in offsets:
            sl, wt = weight(dy, dx)
            phi = np.array([1.0, dx, dy, dx * dx, dx * dy, dy * dy])
            acc += np.where(quad, wt * (lead @ phi), wt / safe)[..., None] * pi[sl]
        ok = valid & (wsum > 0)
        out[ok] = acc[ok].astype(img.dtype)
        return out
    acc = np.zeros((h, w, c), np.float64)
    wsum = np.zeros((h, w), np.float64)
    for dy, dx in offsets:
        sl, wt = weight(dy, dx)
        acc += wt[..., None] * pi[sl]
        wsum += wt
    ok = valid & (wsum > 0)
    out[ok] = (acc[ok] / wsum[ok][:, None]).astype(img.dtype)
    return out


_QUADRATIC_CACHE: dict = {}  # the last map's regression weights: a bake filters every pass over the same charts


def _lead(gram: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Gram matrices (n, 6, 6) of the quadratic fit -> (lead (n, 6): the first row of each inverse
    where the fit is well-posed, else 0; well (n,) bool)."""
    scale = np.array([1.0, 1 / sigma, 1 / sigma, 1 / sigma**2, 1 / sigma**2, 1 / sigma**2])
    g_s = gram * scale[:, None] * scale[None]  # unit-free, for the condition test
    eig = np.linalg.eigvalsh(g_s)
    well = (eig[:, 0] > 1e-4 * np.maximum(eig[:, -1], 1e-30)) & (eig[:, 0] > 0)
    lead = np.zeros((len(gram), 6))
    if well.any():
        e1 = np.broadcast_to(np.eye(6)[:, :1], (int(well.sum()), 6, 1))
        lead[well] = np.linalg.solve(g_s[well], e1)[..., 0] * scale  # G^-1 e1: its first row (G symmetric)
    return lead, well


def _maps_key(valid, labels, normals, sigma, normal_power) -> tuple:
    import hashlib

    return (hashlib.sha1(np.ascontiguousarray(valid).tobytes() + np.ascontiguousarray(labels).tobytes()
                         + np.ascontiguousarray(normals).tobytes()).hexdigest(), float(sigma), float(normal_power))


def _compiled_quadratic(valid, labels, normals, sigma, normal_power, rows, cols, oy, ox, g):
    """(lead (n, 6), quad (n,) bool) of the valid texels (rows, cols), the Gram matrices by the
    kernel; cached like _quadratic_weights (one bake filters every pass over the same charts)."""
    key = ("compiled", *_maps_key(valid, labels, normals, sigma, normal_power))
    if _QUADRATIC_CACHE.get("key") == key:
        return _QUADRATIC_CACHE["value"]
    gram, _ = postkernels.filter_gram(valid, labels, normals, rows, cols, oy, ox, g, normal_power)
    scale = np.array([1.0, 1 / sigma, 1 / sigma, 1 / sigma**2, 1 / sigma**2, 1 / sigma**2])
    lead, well = np.zeros((len(gram), 6)), np.zeros(len(gram), bool)
    postkernels.quadratic_lead(gram, scale, lead, well)  # _lead per texel, compiled
    value = (lead, well)
    _QUADRATIC_CACHE.clear()
    _QUADRATIC_CACHE.update(key=key, value=value)
    return value


def _quadratic_weights(valid, labels, normals, sigma, normal_power, offsets, weight):
    """(lead (H, W, 6), quad (H, W) bool, wsum (H, W)): per texel the first row of the inverse
    normal matrix of the quadratic fit over its window (the weight of texel j is
    w_j lead . phi(j - i)), where that fit is well-posed, and the window's weight sum (numpy: the
    reference's)."""
    h, w = valid.shape
    key = _maps_key(valid, labels, normals, sigma, normal_power)
    if _QUADRATIC_CACHE.get("key") == key:
        return _QUADRATIC_CACHE["value"]
    k = np.nonzero(valid.ravel())[0]
    gram = np.zeros((len(k), 6, 6))
    wsum = np.zeros((h, w))
    for dy, dx in offsets:
        _, wt = weight(dy, dx)
        wsum += wt
        phi = np.array([1.0, dx, dy, dx * dx, dx * dy, dy * dy])
        gram += wt.ravel()[k][:, None, None] * np.outer(phi, phi)
    lead_k, well = _lead(gram, sigma)
    lead = np.zeros((h * w, 6))
    lead[k] = lead_k
    quad = np.zeros(h * w, bool)
    quad[k[well]] = True
    value = (lead.reshape(h, w, 6), quad.reshape(h, w), wsum)
    _QUADRATIC_CACHE.clear()
    _QUADRATIC_CACHE.update(key=key, value=value)
    return value
