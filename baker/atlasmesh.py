"""One mesh's lightmap layout: which source vertex each atlas vertex is, its triangles and its
lightmap UV (baker/atlas.py makes them, baker/bakefolder.py stores them in atlas.npz,
baker/geometry.py and the viewer read them). A module of its own so that the bake folder, the
geometry and the atlas need not import each other."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class AtlasMesh:
    vmap: np.ndarray  # (k,) int32 index into Scene.meshes[i] vertices
    indices: np.ndarray  # (m, 3) int32 into the atlas vertices
    uv1: np.ndarray  # (k, 2) float32 lightmap UV
    source: str = "xatlas"  # where uv1 came from: "TEXCOORD_1" (the artist's, placed) or "xatlas"
    reason: str = ""  # for xatlas: why the mesh's TEXCOORD_1 was not used (not stored in atlas.npz)
