"""Image metrics against the Mitsuba reference (docs/design.md §4.2 "Metrics").

Linear HDR: relative mean absolute error and relative MSE of luminance. Perceptual: mean FLIP
(NVIDIA's `flip-evaluator`, LDR mode) on both images after one shared tonemap. All functions take
(h, w, 3) float linear-radiance arrays, row 0 = top, and are pure numpy except the writers.

Reading the numbers: two independent renders with the same spp disagree by about sqrt(2) times
the rel_mae of either against the truth, and twice its rel_mse; `noise_floor` measures that
disagreement, which is an upper bound on how much of a measured error is the reference's own noise.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from baker import color

DIFF_RANGE_PERCENTILE = 99.0  # the signed-difference image saturates at this |dY| percentile


def _check(ours: np.ndarray, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    ours, ref = np.asarray(ours, np.float64), np.asarray(ref, np.float64)
    if ours.shape != ref.shape or ours.ndim != 3 or ours.shape[2] < 3:
        raise ValueError(f"images must both be (h, w, 3), got {ours.shape} and {ref.shape}")
    return ours[..., :3], ref[..., :3]


def luminance(img: np.ndarray) -> np.ndarray:
    """(h, w, 3 or 4) linear RGB(A) -> (h, w) float64 luminance Y (baker/color.py's Rec. 709 weights)."""
    return color.luminance(np.asarray(img, np.float64)[..., :3])


def relative_mae(ours: np.ndarray, ref: np.ndarray) -> float:
    """sum |Y_ours - Y_ref| / sum Y_ref over all pixels (0 = identical; 0.1 = 10 % off)."""
    ours, ref = _check(ours, ref)
    yo, yr = luminance(ours), luminance(ref)
    return float(np.abs(yo - yr).sum() / max(yr.sum(), 1e-30))


def relative_mse(ours: np.ndarray, ref: np.ndarray) -> float:
    """sum (Y_ours - Y_ref)^2 / sum Y_ref^2 over all pixels."""
    ours, ref = _check(ours, ref)
    yo, yr = luminance(ours), luminance(ref)
    return float(np.square(yo - yr).sum() / max(np.square(yr).sum(), 1e-30))


def relative_mse_debiased(ours: np.ndarray, ref_a: np.ndarray, ref_b: np.ndarray) -> float:
    """relative_mse of `ours` against the (unknown) noise-free truth, estimated from two
    references with independent seeds: with m = (a + b) / 2, E[(Y_o - Y_m)^2] = bias^2 + var/2 and
    E[(Y_a - Y_b)^2] = 2 var, so  sum (Y_o - Y_m)^2 - sum (Y_a - Y_b)^2 / 4  is unbiased for
    sum bias^2. Can come out slightly negative when ours is closer to the truth than the noise."""
    ours, ref_a = _check(ours, ref_a)
    _, ref_b = _check(ours, ref_b)
    yo, ya, yb = luminance(ours), luminance(ref_a), luminance(ref_b)
    ym = 0.5 * (ya + yb)
    num = np.square(yo - ym).sum() - 0.25 * np.square(ya - yb).sum()
    return float(num / max(np.square(ym).sum(), 1e-30))


def box_downsample(img: np.ndarray, k: int) -> np.ndarray:
    """(h, w, c) -> (h // k, w // k, c) means of k x k blocks (a ragged edge is dropped).
    Averages away per-pixel Monte Carlo noise (k times less) and keeps the low-frequency
    lighting errors that lightmaps make."""
    if k <= 1:
        return np.asarray(img)
    img = np.asarray(img, np.float64)
    h, w = (img.shape[0] // k) * k, (img.shape[1] // k) * k
    if h == 0 or w == 0:
        raise ValueError(f"image {img.shape[:2]} is smaller than one {k} x {k} block")
    return img[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))


def tonemap_float(img: np.ndarray, exposure: float = 1.0) -> np.ndarray:
    """The viewer's display transform (viewer/tonemap.py: exposure, ACES fit of Narkowicz 2015,
    sRGB encode) without the 8-bit rounding: (h, w, 3) linear -> float32 in [0, 1]."""
    from viewer.tonemap import ACES_INPUT_MAX, aces_narkowicz, srgb_encode

    x = np.clip(np.asarray(img, np.float64)[..., :3] * exposure, 0.0, ACES_INPUT_MAX)
    return srgb_encode(aces_narkowicz(x)).astype(np.float32)


def default_tonemap(exposure: float = 1.0) -> Callable[[np.ndarray], np.ndarray]:
    """The tonemap FLIP sees both images through, unless the caller passes its own."""
    return lambda img: tonemap_float(img, exposure)


def flip(ours_ldr: np.ndarray, ref_ldr: np.ndarray) -> float:
    """Mean FLIP of two tonemapped, sRGB-encoded images in [0, 1] (see `flip_with_map`)."""
    return flip_with_map(ours_ldr, ref_ldr)[0]


def flip_with_map(ours_ldr: np.ndarray, ref_ldr: np.ndarray) -> tuple[float, np.ndarray]:
    """Mean FLIP and the (h, w) error map of two tonemapped, sRGB-encoded images in [0, 1]
    (flip-evaluator, LDR mode, default 67 pixels per degree)."""
    import flip_evaluator

    ours_ldr, ref_ldr = _check(ours_ldr, ref_ldr)
    err, mean, _ = flip_evaluator.evaluate(
        np.ascontiguousarray(np.clip(ref_ldr, 0, 1), np.float32),
        np.ascontiguousarray(np.clip(ours_ldr, 0, 1), np.float32),
        "LDR", inputsRGB=True, applyMagma=False, computeMeanError=True)
    return float(mean), np.asarray(err, np.float32).reshape(ours_ldr.shape[:2])


def compare_images(ours: np.ndarray, ref: np.ndarray, exposure: float = 1.0,
                   tonemap: Callable[[np.ndarray], np.ndarray] | None = None, block: int = 1) -> dict:
    """All metrics of `ours` against `ref` (both (h, w, 3) linear radiance).

    Returns {"rel_mae", "rel_mse", "flip_mean": floats, "flip_map": (h, w) float32}; FLIP sees
    both images through the same `tonemap` (default: exposure x ACES fit x sRGB). With block > 1
    the two linear metrics are taken on block x block means (`box_downsample`), FLIP still at
    full resolution; the dict then also holds "block".
    """
    ours, ref = _check(ours, ref)
    if not (np.all(np.isfinite(ours)) and np.all(np.isfinite(ref))):
        raise ValueError("images contain NaN or infinite pixels")
    tm = tonemap or default_tonemap(exposure)
    flip_mean, flip_map = flip_with_map(tm(ours), tm(ref))
    lo, lr = box_downsample(ours, block), box_downsample(ref, block)
    out = {"rel_mae": relative_mae(lo, lr), "rel_mse": relative_mse(lo, lr),
           "flip_mean": flip_mean, "flip_map": flip_map}
    if block > 1:
        out["block"] = block
    return out


def noise_floor(ref_a: np.ndarray, ref_b: np.ndarray, exposure: float = 1.0, block: int = 1) -> dict:
    """The metrics between two references that differ only in their seed: how much of a
    measured error the reference's own Monte Carlo noise can explain (see the module docstring).
    """
    return compare_images(ref_a, ref_b, exposure, block=block)


# ---------------------------------------------------------------- images
def heat_image(err_map: np.ndarray, vmax: float = 1.0, cmap: str = "magma") -> np.ndarray:
    """(h, w) error in [0, vmax] -> (h, w, 3) uint8 through a matplotlib colormap."""
    from matplotlib import colormaps

    t = np.clip(np.asarray(err_map, np.float64) / vmax, 0.0, 1.0)
    return (colormaps[cmap](t)[..., :3] * 255.0 + 0.5).astype(np.uint8)


def signed_difference_image(ours: np.ndarray, ref: np.ndarray, scale: float | None = None) -> tuple[np.ndarray, float]:
    """Y_ours - Y_ref through a diverging colormap (red = ours brighter, blue = darker, white =
    equal), saturating at +-scale (default: the 99th percentile of |dY|). -> (uint8 image, scale)."""
    from matplotlib import colormaps

    ours, ref = _check(ours, ref)
    dy = luminance(ours) - luminance(ref)
    if scale is None:
        scale = float(np.percentile(np.abs(dy), DIFF_RANGE_PERCENTILE)) if dy.size else 0.0
    scale = max(scale, 1e-12)
    t = np.clip(0.5 + 0.5 * dy / scale, 0.0, 1.0)
    return (colormaps["RdBu_r"](t)[..., :3] * 255.0 + 0.5).astype(np.uint8), scale


def to_uint8(ldr: np.ndarray) -> np.ndarray:
    return (np.clip(ldr, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def write_comparison(out_dir: str | Path, stem: str, ours: np.ndarray, ref: np.ndarray, result: dict,
                     exposure: float = 1.0,
                     tonemap: Callable[[np.ndarray], np.ndarray] | None = None) -> dict[str, Path]:
    """Write `<stem>.ref.png`, `<stem>.ref.exr`, `<stem>.ours.png`, `<stem>.flip.png` (FLIP map,
    magma) and `<stem>.diff.png` (signed luminance difference) into out_dir; each file is written
    to a temporary name and renamed. `result` is `compare_images`'s dict. -> name -> path."""
    from viewer.imageio import write_exr, write_png

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tm = tonemap or default_tonemap(exposure)
    paths = {k: out / f"{stem}.{k.replace('_', '.')}" for k in
             ("ref_png", "ref_exr", "ours_png", "flip_png", "diff_png")}
    write_png(paths["ref_png"], to_uint8(tm(ref)))
    write_exr(paths["ref_exr"], np.asarray(ref, np.float32))
    write_png(paths["ours_png"], to_uint8(tm(ours)))
    write_png(paths["flip_png"], heat_image(result["flip_map"]))
    write_png(paths["diff_png"], signed_difference_image(ours, ref)[0])
    return paths
