"""The gathered light through Intel Open Image Denoise (OIDN), chart by chart: `[bake] denoise = "oidn"`.

OIDN's RTLightmap filter is a convolutional network that reads far around each texel, and in a
lightmap texels that are neighbours in UV are not neighbours in the world. So no chart is
filtered beside another: `charts` gives every chart (a region of `baker.texels.filter_labels`:
the charts, cut along the texels pushed out of walls) an image of its own, its bounding box grown
by MARGIN texels on every side, which `fill` fills outside the chart from the chart's own texels
(mirrored through its border, so the network sees more of the same noise, not streaks). Each
chart is scaled to one level before the filter (its mean luminance to KEY) and back after, and
only its own valid texels are read back. Charts share no image: packed side by side, a chart's
result moves with its neighbours' content (docs/bake.md, "The gathered light's filter", with the
measurements behind each choice). Charts of fewer than MIN_TEXELS valid texels keep their
values: no filter does much for them (the same page).

What goes through it (`denoise_gather`, called by `baker.bake._denoise_gather` on the last gather
pass): the gathered light, never the direct light nor the sun's mask. Its irradiance E and the SH band 0 are HDR
colour images; the SH bands 1 and 2 go through OIDN's directional mode as their coefficients over
band 0, which for a non-negative radiance lie within +-BAND_BOUNDS (the basis' largest value in
the band over Y00), and are multiplied back by the filtered band 0.

pyoidn (the `[denoise]` extra) is imported inside `_filter_images` only; the scene's check
(`baker.scene.check_denoise`) names the install when it is missing, before any bake work.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from baker.color import luminance

DENOISERS = ("chart", "oidn", "none")  # [bake] denoise: chart_filter, OIDN, no filter of the gathered light
MARGIN = 6  # texels of a chart's own mirrored values around it in its image
MIN_TEXELS = 25  # charts with fewer valid texels are not filtered
KEY = 0.18  # the level a chart's mean luminance is shown to OIDN at (its auto-exposure's key value)
BAND_BOUNDS = (math.sqrt(3.0), math.sqrt(5.0))  # |c_1m| / c_00 and |c_2m| / c_00 of a non-negative radiance


@dataclass(frozen=True)
class Chart:
    """One chart in an image of its own: shape (h, w), its bounding box grown by the margin;
    src (m,) its valid texels, flat in the lightmap; dst (m,) the same, flat in its image; source
    (h w,) the texel of the image each texel copies (itself on the chart, else _sources)."""

    shape: tuple[int, int]
    src: np.ndarray
    dst: np.ndarray
    source: np.ndarray


def charts(valid: np.ndarray, labels: np.ndarray, margin: int = MARGIN, min_texels: int = MIN_TEXELS) -> list[Chart]:
    """valid (H, W) bool, labels (H, W) int chart ids (0 = none) -> a Chart for every chart of at
    least min_texels valid texels."""
    from scipy import ndimage

    lab = np.where(valid & (labels > 0), labels, 0)
    out = []
    for i, s in enumerate(ndimage.find_objects(lab)):
        if s is None:
            continue
        rows, cols = np.nonzero(lab[s] == i + 1)
        if len(rows) < min_texels:
            continue
        h, w = s[0].stop - s[0].start + 2 * margin, s[1].stop - s[1].start + 2 * margin
        dst = (rows + margin) * w + cols + margin
        out.append(Chart((h, w), (rows + s[0].start) * valid.shape[1] + cols + s[1].start, dst, _sources((h, w), dst)))
    return out


def _sources(shape: tuple[int, int], dst: np.ndarray) -> np.ndarray:
    """(h w,) for each texel of a chart's image, the chart texel it copies: itself on the chart
    (dst, flat); elsewhere the mirror image 2 q - p of the texel p through its nearest chart
    texel q where that is on the chart, else q."""
    from scipy import ndimage

    h, w = shape
    known = np.zeros(h * w, bool)
    known[dst] = True
    known = known.reshape(h, w)
    _, (iy, ix) = ndimage.distance_transform_edt(~known, return_indices=True)
    ry, rx = 2 * iy - np.arange(h)[:, None], 2 * ix - np.arange(w)[None, :]
    inside = (ry >= 0) & (ry < h) & (rx >= 0) & (rx < w)
    ry, rx = np.where(inside, ry, iy), np.where(inside, rx, ix)
    mirror = known[ry, rx]
    return (np.where(mirror, ry, iy) * w + np.where(mirror, rx, ix)).reshape(-1)


def fill(values: np.ndarray, chart: Chart) -> np.ndarray:
    """values (H W, C) of the lightmap's texels -> the chart's (h, w, C) float32 image."""
    img = np.zeros((chart.shape[0] * chart.shape[1], values.shape[1]), np.float32)
    img[chart.dst] = values[chart.src]
    return img[chart.source].reshape(*chart.shape, -1)


def _filter_images(jobs: list[tuple[np.ndarray, bool, float]]) -> list[np.ndarray]:
    """[(image (h, w, 3) float32, directional, inputScale)] -> each through OIDN's RTLightmap
    filter on one CPU device (pyoidn): HDR colour, or directional coefficients within
    +-1 / inputScale; one filter per mode, its images set anew for each job."""
    import pyoidn

    from baker.errors import DirlightError

    device = pyoidn.Device()
    filters: dict[bool, pyoidn.Filter] = {}
    try:
        device.commit()
        out = []
        for image, directional, scale in jobs:
            src = np.ascontiguousarray(image, np.float32)
            dst = np.zeros_like(src)
            if directional not in filters:
                filters[directional] = pyoidn.Filter(device, pyoidn.OIDN_FILTER_TYPE_RT_LIGHTMAP)
                filters[directional].set_bool("directional", bool(directional))
            flt = filters[directional]
            flt.set_image(pyoidn.OIDN_IMAGE_COLOR, src, pyoidn.OIDN_FORMAT_FLOAT3)
            flt.set_image(pyoidn.OIDN_IMAGE_OUTPUT, dst, pyoidn.OIDN_FORMAT_FLOAT3)
            flt.set_float("inputScale", float(scale))
            flt.commit()
            flt.execute()
            error = device.get_error()
            if error is not None:
                raise DirlightError(f"Open Image Denoise failed: {error}")
            out.append(dst)
        return out
    finally:
        for flt in filters.values():
            flt.release()
        device.release()


def denoise_maps(hdr: list[np.ndarray], directional: list[tuple[np.ndarray, int]],
                 parts: list[Chart]) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """Lightmap texels (H W, 3) -> the same, denoised chart by chart (texels of no Chart keep
    their values). hdr: colour images, each chart's mean luminance shown to OIDN at KEY;
    directional: (coefficient ratios, band), within +-BAND_BOUNDS[band - 1]."""
    out_hdr = [img.copy() for img in hdr]
    out_dir = [img.copy() for img, _ in directional]
    if not parts or not (hdr or directional):
        return out_hdr, out_dir
    values = np.concatenate([*hdr, *(img for img, _ in directional)], 1)
    jobs, scales = [], []
    for chart in parts:
        img = fill(values, chart)
        for i, h in enumerate(hdr):
            mean = float(np.mean(luminance(h[chart.src])))
            scales.append(mean if mean > 0 else 1.0)
            jobs.append((img[..., 3 * i : 3 * i + 3] / scales[-1], False, KEY))
        for j, (_, band) in enumerate(directional):
            i = len(hdr) + j
            jobs.append((img[..., 3 * i : 3 * i + 3], True, 1.0 / BAND_BOUNDS[band - 1]))
    results = iter(_filter_images(jobs))
    scale = iter(scales)
    for chart in parts:
        for o in out_hdr:
            o[chart.src] = np.maximum(next(results).reshape(-1, 3)[chart.dst] * next(scale), 0)
        for o in out_dir:
            o[chart.src] = next(results).reshape(-1, 3)[chart.dst]
    return out_hdr, out_dir


def denoise_gather(sh: np.ndarray, e: np.ndarray, index: np.ndarray, size: tuple[int, int], valid_map: np.ndarray,
                   labels: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
    """The gathered light of a pass, sh (n, 9, 3) and E (n, 3) at flat texel indices (n,) of a
    (W, H) = size lightmap, denoised chart by chart (valid_map (H, W) bool, labels (H, W) int) ->
    (sh, E, the seconds it took)."""
    t = time.perf_counter()
    w, h = size
    parts = charts(valid_map, labels)
    full = np.zeros((h * w, 3), np.float32)
    full[index] = e
    coeffs = np.zeros((h * w, 9, 3), np.float32)
    coeffs[index] = sh
    c0 = coeffs[:, 0].astype(np.float64)
    safe = np.where(c0 > 0, c0, 1.0)
    bands = [1, 1, 1, 2, 2, 2, 2, 2]
    ratios = [(np.where(c0 > 0, np.clip(coeffs[:, k] / safe, -BAND_BOUNDS[b - 1], BAND_BOUNDS[b - 1]), 0.0)
               .astype(np.float32), b) for k, b in zip(range(1, 9), bands, strict=True)]
    (e_out, c0_out), dirs = denoise_maps([full, coeffs[:, 0].copy()], ratios, parts)
    done = np.concatenate([c.src for c in parts]) if parts else np.zeros(0, np.int64)
    out = coeffs.copy()  # the texels of no Chart as they were
    out[done, 0] = c0_out[done]
    for k in range(1, 9):
        out[done, k] = dirs[k - 1][done] * c0_out[done]
    return out[index], e_out[index], time.perf_counter() - t
