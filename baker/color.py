"""Colour: Rec. 709 luminance, the one set of weights the baker, the viewer and the studies use.

The GLSL side has its own copy (shaders/include/reflections.glsl PROBE_LUMINANCE): a shader
cannot import numpy.
"""

from __future__ import annotations

import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])  # (3,) Rec. 709 weights of linear RGB (linear sRGB primaries)


def luminance(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) linear RGB -> (...) luminance Y = rgb @ LUMINANCE (float64 for float16/32/64 input).

    rgb is multiplied as it is: a float64 copy made first can change the product's last bit
    (numpy's matmul takes another path for some memory layouts), so a caller that wants its
    input converted, or holds an alpha channel, converts and slices it before
    (viewer/metrics.py luminance)."""
    return rgb @ LUMINANCE
