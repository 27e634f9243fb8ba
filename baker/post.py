"""Small image functions on lightmaps driven by a validity mask (ands/lightmapper style)."""

from __future__ import annotations

import numpy as np

DILATE_RINGS = 8  # texels of fill beyond chart borders: covers the padding and rejected texels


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
