"""Lightmap UVs: every mesh of the scene charted and packed into one xatlas atlas.

xatlas 0.0.11's task scheduler loses a wakeup at shutdown: its destructor sets a worker's flag and
notifies the worker's condition variable without holding the worker's mutex, so a worker that has
checked the flag but not yet gone to sleep (just started, or back from its last task) sleeps on
and the destructor's join waits for ever. It hung a test run twice (the main thread in
~TaskScheduler's join, the worker in its condition wait). `_settle` therefore waits until every
thread xatlas started is asleep (Linux: /proc/self/task state S) before the atlas is freed; a
sleeping worker is woken by the notify.
"""

from __future__ import annotations

import os
import time

import numpy as np

from baker.bakefolder import AtlasMesh
from baker.errors import DirlightError
from baker.scene import Mesh

PADDING = 2  # texels between charts: bilinear lookups never reach another chart
MAX_SIZE = 4096  # texels; a larger atlas means the texel density is too high for the scene
SETTLE_TIMEOUT = 5.0  # seconds to wait for xatlas's worker threads to fall asleep before freeing the atlas
TASKS = "/proc/self/task"


def _threads() -> set[int]:
    try:
        return {int(t) for t in os.listdir(TASKS)}
    except OSError:  # not Linux: no way to look, nothing to wait for
        return set()


def _asleep(tid: int) -> bool:
    """The thread is blocked (state S or D), or gone."""
    try:
        with open(f"{TASKS}/{tid}/stat") as f:
            state = f.read().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state in ("S", "D")


def _settle(workers: set[int]) -> bool:
    """Wait until xatlas's worker threads sleep, so that freeing the atlas can wake them (see the
    module docstring) -> whether they did within SETTLE_TIMEOUT."""
    deadline = time.monotonic() + SETTLE_TIMEOUT
    while not all(_asleep(t) for t in workers):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.0005)
    return True


def build_atlas(meshes: list[Mesh], texel_density: float) -> tuple[list[AtlasMesh], tuple[int, int]]:
    """Chart and pack all meshes at `texel_density` texels per metre.

    Returns one AtlasMesh per input mesh (vertex mapping, triangles, uv1 in [0, 1]) and the
    atlas size (W, H) in texels.
    """
    import xatlas

    before = _threads()
    atlas = xatlas.Atlas()
    workers = _threads() - before
    try:
        return _generate(atlas, meshes, texel_density)
    finally:
        _settle(workers)
        del atlas  # freed here, with its workers asleep


def _generate(atlas, meshes: list[Mesh], texel_density: float) -> tuple[list[AtlasMesh], tuple[int, int]]:
    import xatlas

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
