"""The display transform in numpy, twin of shaders/include/tonemap.glsl (tested against it).

Used for PNG shots, compare images and anything else that shows linear radiance.
"""

from __future__ import annotations

import numpy as np

SRGB_LINEAR_CUTOFF = 0.0031308  # linear value where the sRGB curve switches to the power law
ACES_INPUT_MAX = 64.0  # the fit reaches 1 near 7.2; clamping first keeps x * x finite for huge inputs


def aces_narkowicz(x: np.ndarray) -> np.ndarray:
    """ACES filmic fit (K. Narkowicz 2015), clamped to [0, 1]."""
    return np.clip((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), 0.0, 1.0)


def srgb_encode(c: np.ndarray) -> np.ndarray:
    """Linear [0, 1] -> sRGB-encoded [0, 1] (IEC 61966-2-1)."""
    # "<" matches GLSL step(edge, c), which takes the power branch at the edge itself.
    return np.where(c < SRGB_LINEAR_CUTOFF, 12.92 * c, 1.055 * np.power(c, 1 / 2.4) - 0.055)


def tonemap(linear: np.ndarray, exposure: float) -> np.ndarray:
    """(H, W, 3) linear radiance -> (H, W, 3) uint8 display values (exposure, ACES, sRGB).

    NaN shows black and +inf white, rather than poisoning the conversion.
    """
    x = np.nan_to_num(np.asarray(linear, np.float32), nan=0.0, posinf=ACES_INPUT_MAX, neginf=0.0)
    x = np.clip(x * np.float32(exposure), 0.0, ACES_INPUT_MAX)
    c = srgb_encode(aces_narkowicz(x))
    return np.floor(c * 255.0 + 0.5).astype(np.uint8)
