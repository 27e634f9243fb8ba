"""The sun as a layer of its own (docs/sun.md): a per-texel shadow mask instead of sun light in the pair.

With the layer, the sun's direct light leaves the SH, the irradiance and the ambient + directional
maps (their `_nosun` twins in the bake folder); the viewer shades the sun per pixel from its true
direction, with the normal map and the glTF specular lobe, times this mask. The mask is the sun's
visibility over its disk, and the bake stores it in two encodings (the viewer picks one):

  visibility  V: the fraction of the texel's sun rays (spread over the texel's square and the
              sun's disk, baker/integrate.direct) that reach the sun above the geometric horizon.
              1 byte per texel (R8). Bilinear magnification blurs an edge over one texel.
  distance    D: the signed distance from the texel centre to the shadow boundary, in texels,
              positive in the light, clamped to +-SDF_RANGE (Green 2007, "Improved alpha-tested
              magnification for vector textures and special effects"; Unreal's distance-field
              shadow maps), and W: the penumbra's width across the edge, in texels. 2 bytes (RG8).
              The viewer reconstructs mask = smoothstep(-w / 2, w / 2, D), w = max(RAMP W, AA),
              after the bilinear lookup, AA being the pixel's footprint in texels (fwidth): a
              straight edge stays a straight, sharp edge when magnified (the bilinear
              interpolation of a linear function is exact), and an edge softer than the pixel
              keeps its measured penumbra. RAMP = 1: against the profile of a uniform disk cut by
              a straight edge, (acos u - u sqrt(1 - u^2)) / pi, a smoothstep over W departs by
              0.039 at worst and one over 1.11 W by 0.011 (closed form, point-sampled), but on the
              box-filtered texels of a slab's shadow the decoded mask's mean error was 0.0014 at
              RAMP 1 against 0.0038 at 1.11 (docs/sun.md); a linear ramp over W departs by 0.058.
              tests/test_sun_layer.py measures the decoded masks against that profile.

How D is measured: every texel's sun rays are cut into SUBDIV x SUBDIV sub-cells of its square
(integrate.direct), so the lightmap is sampled SUBDIV times finer; that image, thresholded at 1/2
(the middle of the penumbra), gives the boundary; a Euclidean distance transform within each chart
(scipy.ndimage, per chart so that charts next to each other in the atlas do not see each other's
edges) gives every sub-cell's distance to it, and the mean of the 2 x 2 central sub-cells is the
texel centre's. W is the penumbra of the nearest occluder: t tan(sun diameter) / max(n.l, N_DOT_L_MIN)
over the texel's world size, t the mean distance of the texel's blocked sun rays, filled from the
neighbours where a texel has none.

Numpy twins of the viewer's decoding: decode_visibility, decode_distance (shaders/include/sun.glsl).
"""

from __future__ import annotations

import math

import numpy as np

SUBDIV = 4  # sub-cells per texel side of the sun's rays: the distance field's resolution
SDF_RANGE = 2.0  # texels: the stored distance is clamped to +-SDF_RANGE
PENUMBRA_RANGE = 4.0  # texels: the stored penumbra width is clamped to [0, PENUMBRA_RANGE]
N_DOT_L_MIN = 0.2  # a grazing sun stretches the penumbra by 1 / n.l, at most 5x
ENCODINGS = ("distance", "visibility")
DEFAULT_ENCODING = "distance"  # docs/sun.md: the chart of both encodings against texel density
BYTES = {"visibility": 1, "distance": 2}  # per texel, as stored and uploaded (R8, RG8)
CHANNELS = "VDW"  # sun_mask.exr: visibility, signed distance (texels), penumbra width (texels)


def check_encoding(encoding: str) -> str:
    if encoding not in ENCODINGS:
        raise ValueError(f"unknown sun-mask encoding {encoding!r} ({', '.join(ENCODINGS)})")
    return encoding


def subcell_offsets(rng: np.random.Generator, n: int, k: int, subdiv: int = SUBDIV) -> tuple[np.ndarray, np.ndarray]:
    """k rays per texel spread over subdiv x subdiv sub-cells of its square: (n, k, 2) offsets in
    texels from the centre, in [-0.5, 0.5), jittered within each ray's sub-cell, and (k,) the
    sub-cell of each ray (i + subdiv j, i along u). With k < subdiv^2 the first k cells get one."""
    cells = np.arange(k) % (subdiv * subdiv)
    ij = np.stack([cells % subdiv, cells // subdiv], -1).astype(np.float64)  # (k, 2)
    return ((ij[None] + rng.random((n, k, 2))) / subdiv - 0.5), cells


def subcell_means(values: np.ndarray, cells: np.ndarray, subdiv: int = SUBDIV) -> np.ndarray:
    """values (n, k) per ray, cells (k,) -> (n, subdiv^2) mean per sub-cell (NaN where no ray)."""
    n = len(values)
    out = np.zeros((n, subdiv * subdiv))
    count = np.bincount(cells, minlength=subdiv * subdiv).astype(np.float64)
    np.add.at(out.T, cells, values.T)
    with np.errstate(invalid="ignore", divide="ignore"):
        return out / count


def penumbra_texels(t_blocked: np.ndarray, n_dot_l: np.ndarray, texel_metres: np.ndarray,
                    diameter_deg: float) -> np.ndarray:
    """(n,) penumbra width in texels from the mean blocked-ray distance t (n,) (NaN: none), the
    cosine between the face normal and the sun (n,) and the texel's world size (n,) in metres."""
    width = t_blocked * math.tan(math.radians(diameter_deg)) / np.maximum(n_dot_l, N_DOT_L_MIN)
    return width / np.maximum(texel_metres, 1e-9)


def hires_image(sub: np.ndarray, index: np.ndarray, size: tuple[int, int], subdiv: int = SUBDIV) -> np.ndarray:
    """sub (n, subdiv^2) per-texel sub-cell visibility, index (n,) flat texel index -> the
    (H subdiv, W subdiv) image, NaN where no texel (row 0 at v = 0, as the maps)."""
    w, h = size
    img = np.full((h * w, subdiv, subdiv), np.nan)
    img[index] = sub.reshape(-1, subdiv, subdiv)  # [texel, j (v), i (u)]: cell = i + subdiv j
    return img.reshape(h, w, subdiv, subdiv).transpose(0, 2, 1, 3).reshape(h * subdiv, w * subdiv)


def signed_distance(sub: np.ndarray, index: np.ndarray, size: tuple[int, int], labels: np.ndarray,
                    subdiv: int = SUBDIV, limit: float = SDF_RANGE) -> np.ndarray:
    """(n,) signed distance in texels from each texel centre to the shadow boundary (the 1/2 line
    of the sub-cell visibility sub (n, subdiv^2)), positive in the light, within the texel's chart
    of labels (H, W), clamped to +-limit."""
    from scipy import ndimage

    w, h = size
    img = hires_image(sub, index, size, subdiv)
    lab = np.repeat(np.repeat(labels, subdiv, 0), subdiv, 1)
    known = np.isfinite(img)
    lit = known & (img >= 0.5)
    dist = np.full(img.shape, limit * subdiv, np.float64)
    big = limit * subdiv + 1.0
    # charts all in the light keep +limit and charts all in shadow get -limit, at once; only the
    # charts with both (on a level, a few of its tens of thousands) need a distance transform
    charted = known & (lab > 0)
    n_labels = int(lab.max()) + 1
    n_on = np.bincount(lab[charted & lit], minlength=n_labels)
    n_off = np.bincount(lab[charted & ~lit], minlength=n_labels)
    dist[charted & ((n_off > 0) & (n_on == 0))[lab]] = -big
    objects = ndimage.find_objects(lab)
    for k in np.flatnonzero((n_on > 0) & (n_off > 0)):
        # one sub-cell of margin, so the transform never treats the crop's border as a boundary
        sl = tuple(slice(max(s.start - 1, 0), min(s.stop + 1, m)) for s, m in zip(objects[k - 1], img.shape, strict=True))
        mine = (lab[sl] == k) & known[sl]
        on, off = mine & lit[sl], mine & ~lit[sl]
        # distance from a lit sub-cell to the nearest shadowed one of this chart, and back;
        # the boundary lies half a sub-cell before the nearest centre on the other side
        d_on = ndimage.distance_transform_edt(~off)
        d_off = ndimage.distance_transform_edt(~on)
        d = np.where(on, d_on - 0.5, -(d_off - 0.5))
        region = dist[sl]
        region[mine] = d[mine]
    dist = np.clip(dist, -limit * subdiv, limit * subdiv)
    # the texel centre lies between the 2 x 2 central sub-cells (subdiv even) or on the middle one
    c = subdiv // 2
    blocks = dist.reshape(h, subdiv, w, subdiv)
    rows = slice(c - 1, c + 1) if subdiv % 2 == 0 else slice(c, c + 1)
    centre = blocks[:, rows, :, rows].mean(axis=(1, 3))
    return (centre.reshape(-1)[index] / subdiv).astype(np.float32)


def inverse_smoothstep(y: np.ndarray) -> np.ndarray:
    """x in [0, 1] with x^2 (3 - 2x) = y (y clipped to [0, 1])."""
    y = np.clip(np.asarray(y, np.float64), 0.0, 1.0)
    return 0.5 - np.sin(np.arcsin(1.0 - 2.0 * y) / 3.0)


def blend_penumbra_distance(dist: np.ndarray, vis: np.ndarray, width: np.ndarray) -> np.ndarray:
    """(n,) D where the penumbra is wider than a texel taken from the texel's own visibility V
    instead: the D that decodes to V at the texel centre, (inverse_smoothstep(V) - 1/2) RAMP W.
    In a soft penumbra the 1/2 line of the sub-cells is ragged (a few rays each, half of them
    lit), and the distance transform of a ragged line reads every distance short (a slope of
    0.83 measured on an 8 deg sun's 1.9-texel penumbra); V is the box filter of a profile that
    varies little within the texel. Blended over RAMP W from 1/2 to 3/2 texels; where V is 0 or
    1, or the penumbra narrower, the distance transform's D is kept."""
    ramp = RAMP * np.asarray(width, np.float64)
    alpha = np.clip(ramp - 0.5, 0.0, 1.0) * ((vis > 0.0) & (vis < 1.0))
    from_vis = np.clip((inverse_smoothstep(vis) - 0.5) * ramp, -SDF_RANGE, SDF_RANGE)
    return (alpha * from_vis + (1.0 - alpha) * np.asarray(dist, np.float64)).astype(np.float32)


def encode(mask: np.ndarray) -> np.ndarray:
    """(H, W, 3) V, D, W -> (H, W, 3) uint8 as uploaded: 255 V, 127 + 127 D / SDF_RANGE (byte 127
    is D = 0 exactly: the edge itself, which 0.5 + D / 2R would put between two bytes),
    255 W / PENUMBRA_RANGE."""
    v = np.clip(mask[..., 0], 0, 1) * 255
    d = 127 + 127 * np.clip(mask[..., 1] / SDF_RANGE, -1, 1)
    w = np.clip(mask[..., 2] / PENUMBRA_RANGE, 0, 1) * 255
    return np.round(np.stack([v, d, w], -1)).astype(np.uint8)


def decode_visibility(v: np.ndarray) -> np.ndarray:
    """The visibility encoding after the bilinear lookup (unorm in [0, 1]) -> the mask."""
    return np.clip(v, 0.0, 1.0)


def decode_distance(d_unorm: np.ndarray, w_unorm: np.ndarray, aa_texels: np.ndarray | float) -> np.ndarray:
    """The distance encoding after the bilinear lookup: d_unorm, w_unorm in [0, 1] and the pixel's
    footprint aa in texels -> mask = smoothstep(-w / 2, w / 2, D), w = max(RAMP W, aa, AA_MIN)."""
    d = (np.asarray(d_unorm, np.float64) * 255 - 127) / 127 * SDF_RANGE
    width = np.maximum(np.maximum(RAMP * np.asarray(w_unorm, np.float64) * PENUMBRA_RANGE, aa_texels), AA_MIN)
    t = np.clip(0.5 + d / width, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


AA_MIN = 1e-3  # texels: the narrowest ramp (a divisor guard; any pixel's footprint is wider)
RAMP = 1.0  # the smoothstep's width over the penumbra's (module doc)
