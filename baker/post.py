"""Small image functions on lightmaps driven by a validity mask (ands/lightmapper style)."""

from __future__ import annotations

import numpy as np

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
    never change.
    """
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


def chart_filter(img: np.ndarray, valid: np.ndarray, labels: np.ndarray, normals: np.ndarray,
                 sigma: float, normal_power: float = 8.0) -> np.ndarray:
    """Cross-bilateral Gaussian blur of a lightmap, within each chart only.

    img (H, W, C), valid (H, W) bool, labels (H, W) chart ids, normals (H, W, 3) unit. Texel j
    contributes to texel i with weight g(|i - j|; sigma) max(0, n_i . n_j)^normal_power when both
    are valid and in one chart, so creases inside a chart stay sharp. sigma in texels; 0 = off.
    """
    if sigma <= 0:
        return img
    r = int(np.ceil(2 * sigma))
    h, w = valid.shape
    c = img.shape[2]
    pad = [(r, r), (r, r)]
    pi = np.pad(img, pad + [(0, 0)])
    pv = np.pad(valid, pad)
    pl = np.pad(labels, pad, constant_values=-1)
    pn = np.pad(normals, pad + [(0, 0)])
    acc = np.zeros((h, w, c), np.float64)
    wsum = np.zeros((h, w), np.float64)
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            g = np.exp(-(dx * dx + dy * dy) / (2 * sigma * sigma))
            if g < 1e-3:
                continue
            sl = (slice(r + dy, r + dy + h), slice(r + dx, r + dx + w))
            wt = g * (pv[sl] & (pl[sl] == labels))
            if dx or dy:
                wt = wt * np.maximum(np.einsum("hwc,hwc->hw", pn[sl], normals), 0) ** normal_power
            acc += wt[..., None] * pi[sl]
            wsum += wt
    out = img.copy()
    ok = valid & (wsum > 0)
    out[ok] = (acc[ok] / wsum[ok][:, None]).astype(img.dtype)
    return out
