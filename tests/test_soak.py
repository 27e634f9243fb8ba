"""The soak (viewer/soak.py, `dirlight study soak`), short: frames along the bench path with a walking
character, then reloads; the live GL objects (counted by the driver: glIs* over every name) are
the same at the start and the end, the reloads leave none behind, and memory stays within a bound.
The 10,000-frame run is the command's (`dirlight study soak SCENE`: docs/tests.md)."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from scenegen import box, quad, write_scene  # noqa: E402

from baker.bake import bake, resolve_config  # noqa: E402
from baker.bakefolder import read_bake  # noqa: E402
from baker.scene import load_scene  # noqa: E402

TOML = """[sun]
direction = [0.5, 0.8, 0.3]
irradiance = [2.0, 2.0, 2.0]
[sky]
radiance = [0.2, 0.25, 0.3]
[bake]
texel_density = 2.0
samples = 16
bounces = 0
[[camera]]
name = "a"
position = [4.0, 3.0, 4.0]
target = [0.0, 0.5, 0.0]
[[camera]]
name = "b"
position = [-4.0, 2.0, 3.0]
target = [0.0, 0.5, 0.0]
[[occluder]]
kind = "character"
path = [[-1.5, 0.0, 0.0], [1.5, 0.0, 0.5]]
speed = 1.0
height = 1.8
"""


def test_a_short_soak_is_flat(ctx, tmp_path):
    from lab.soak import is_flat, soak

    path = write_scene(tmp_path / "soak", {"floor": quad([0, 0, 0], [6, 6], 1, "floor"),
                                           "block": box([1.5, 0.5, -1.5], [1, 1, 1], "block")}, TOML)
    scene = load_scene(path)
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    before = None
    from lab.soak import reading

    before = reading(ctx)
    r = soak(scene, b, frames=400, size=(96, 54), reloads=8, ctx=ctx, log=lambda m: None)
    print(f"\n{r}")
    assert r["start"]["gl_objects"]["texture"] > 0  # the counter sees the renderer's objects
    assert r["start"]["gl_objects"] == r["end"]["gl_objects"]
    assert r["released"]["gl_objects"] == r["warmed"]["gl_objects"] == r["after_reloads"]["gl_objects"] \
        == before["gl_objects"]
    # 8 MiB: the CPU rasteriser's and Python's own caches settle within a few MiB here (measured
    # +5 MiB over the first 300 frames of the courtyard, then flat over 10,000)
    assert is_flat(r, memory_mib=8.0)
