"""Lightmap UVs: every mesh of the scene charted and packed into one xatlas atlas."""

from __future__ import annotations

import numpy as np

from baker.bakefolder import AtlasMesh
from baker.errors import DirlightError
from baker.scene import Mesh

PADDING = 2  # texels between charts: bilinear lookups never reach another chart
MAX_SIZE = 4096  # texels; a larger atlas means the texel density is too high for the scene


def build_atlas(meshes: list[Mesh], texel_density: float) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """Chart and pack all meshes at `texel_density` texels per metre.

    Returns one AtlasMesh per input mesh (vertex mapping, triangles, uv1 in [0, 1]) and the
    atlas size (W, H) in texels.
    """
    import xatlas

    atlas = xatlas.Atlas()
    for m in meshes:
        atlas.add_mesh(m.positions, m.indices.astype(np.uint32), m.normals)
    pack = xatlas.PackOptions()
    pack.texels_per_unit = float(texel_density)
    pack.padding = PADDING
    pack.bilinear = True
    pack.resolution = 0
    pack.rotate_charts = True
    atlas.generate(xatlas.ChartOptions(), pack)
    if atlas.atlas_count != 1:
        raise DirlightError(f"xatlas made {atlas.atlas_count} atlases; expected one (lower --texel-density)")
    w, h = int(atlas.width), int(atlas.height)
    if max(w, h) > MAX_SIZE:
        raise DirlightError(f"lightmap would be {w}x{h} texels (max {MAX_SIZE}); lower --texel-density")
    out = []
    for i in range(len(meshes)):
        vmap, idx, uv = atlas[i]
        out.append(AtlasMesh(vmap.astype(np.int32), idx.astype(np.int32), uv.astype(np.float32)))
    return out, (w, h)
