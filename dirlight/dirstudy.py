"""Studies of the directional stage on an existing bake: the direction filter's radius and the
fit's error measure (`dirlight dirstudy SCENE`).

The SH in the bake folder is refitted in memory for each setting (no re-tracing): the texels are
re-rasterised from the bake's own atlas, so they are the bake's texels. For every setting this
reports what the filter removes (the angle the direction turns between neighbouring texels of a
chart: mean, 99th percentile), what it costs (the pair's hemisphere RMS irradiance error against
the SH), and, with a Mitsuba reference, the image error of mode `ad` per camera.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from baker.bake import BakeConfig, directional_maps, scene_eps
from baker.bakefolder import Bake
from baker.geometry import flatten
from baker.post import chart_labels
from baker.scene import Scene
from baker.texels import rasterize


def bake_texels(scene: Scene, bake: Bake):
    """The bake's texels and the maps its directional stage reads -> (texels, valid, labels, normal_map)."""
    from baker.bake import EDGE_INSET as inset

    size = bake.size
    texels = rasterize(flatten(scene, bake.atlas), size, inset=inset * scene_eps(scene))
    w, h = size
    covered = np.zeros(h * w, bool)
    covered[texels.index] = True
    covered = covered.reshape(h, w)
    valid = bake.valid if bake.valid is not None else covered
    normal_map = np.zeros((h * w, 3), np.float32)
    normal_map[texels.index] = texels.normal
    return texels, valid & covered, chart_labels(covered), normal_map.reshape(h, w, 3)


def refit(scene: Scene, bake: Bake, direction_sigma: float, fit: str, prepared=None) -> tuple[Bake, dict]:
    """A copy of `bake` whose directional maps are refitted with these settings -> (bake, stats)."""
    texels, valid, labels, normal_map = prepared or bake_texels(scene, bake)
    coeffs = bake.sh.reshape(-1, 9, 3)[texels.index]
    irradiance = bake.maps["irradiance"].reshape(-1, 3)[texels.index]
    cfg = replace(BakeConfig(), direction_sigma=float(direction_sigma), fit=fit)
    maps, stats = directional_maps(coeffs, irradiance, texels, bake.size, valid, labels, normal_map, cfg)
    stats["direction_step"] = direction_steps(maps["direction"], valid, labels)
    stats["direction_step_unfiltered"] = direction_steps(maps["direction_unfiltered"], valid, labels)
    return replace(bake, maps=maps), stats


def direction_steps(direction: np.ndarray, valid: np.ndarray, labels: np.ndarray) -> dict:
    """Angle (degrees) between the directions of horizontally and vertically adjacent valid texels
    of one chart: {"mean", "p99", "max"}; direction (H, W, 3) unit."""
    steps = []
    for a, b in (((slice(None), slice(None, -1)), (slice(None), slice(1, None))),
                 ((slice(None, -1), slice(None)), (slice(1, None), slice(None)))):
        pair = valid[a] & valid[b] & (labels[a] == labels[b])
        cos = np.clip(np.sum(direction[a][pair] * direction[b][pair], -1), -1, 1)
        steps.append(np.degrees(np.arccos(cos)))
    s = np.concatenate(steps)
    if s.size == 0:
        return {"mean": 0.0, "p99": 0.0, "max": 0.0}
    return {"mean": round(float(s.mean()), 3), "p99": round(float(np.percentile(s, 99)), 3),
            "max": round(float(s.max()), 3)}
