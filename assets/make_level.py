#!/usr/bin/env python3
"""Generate a large benchmark level (docs/bake.md): the courtyard tiled N x N with varied props.

    python assets/make_level.py --tiles 10          # writes out/level_10/{level.glb,scene.toml}
    python assets/make_level.py --tiles 10 --texels # ... and prints the atlas and texel counts

The issue's "public 262k-triangle interior" is not on this machine, so the scale benchmark bakes
this instead. Every tile is the shipped courtyard (assets/scenemaker/courtyard.py: stepped ruin
walls with a doorway, a portico, columns, an arch, crates), turned by a multiple of 90 degrees
about its centre, without its own ground: one ground slab spans the level (tiles side by side
would otherwise have touching ground faces). On top of that, per tile:

  * half of the tiles get a canopy: a roof slab on round columns, so parts of the level are
    interiors lit by bounced light only;
  * `--props` props at random places that keep clear of each other and of the courtyard's
    solids: crates (one or two stacked, turned), barrels and round columns with many sides
    (small triangles, as an artist's detail meshes have), low plinths and benches. Sizes and
    turns vary, so the atlas holds many charts of many sizes. Each tile's props are merged
    into one mesh per material, as a level exporter batches static detail.

Deterministic: `--seed` drives every random choice. The files go to out/ (gitignored: the level
is large and regenerated in seconds). Conventions as in assets/make_scenes.py: metres, +Y up,
every vertex in world space, solids reach OVERLAP into what they stand on.

The triangle count scales as tiles^2 (about 2,300 per tile with the default 20 props: 10 x 10
tiles are 228k triangles, 11 x 11 about 276k: the issue's scale). `--texels` runs the baker's atlas and
rasteriser (baker.bake.prepare, no rays) at the level's draft and default texel densities and
prints the lightmap size and texels of each.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np
from scenemaker.conventions import OVERLAP
from scenemaker.courtyard import scene_courtyard
from scenemaker.glb import write_glb
from scenemaker.gltf import SceneData, build_gltf
from scenemaker.mesh import Mesh, MeshBuilder
from scenemaker.scene_toml import cam, write_toml
from scenemaker.textures import (
    tex_bricks,
    tex_flagstones,
    tex_plaster_bumps,
    tex_stone_blocks,
    tex_varnished_planks,
    tex_wood_planks,
)
from scenemaker.transforms import rot_y

ROOT = Path(__file__).resolve().parent.parent
PITCH = 22.0  # metres between tile centres: the courtyard's ground is 22 m square
HALF_INNER = 8.6  # metres: props stay within this distance of a tile's centre (inside its walls)
TEXEL_DENSITY = 1.0  # texels per metre of the level's default bake
SAMPLES, BOUNCES = 256, 3
CANOPY_H = 4.2  # metres: a canopy's slab bottom, above the courtyard's highest wall top (3.9 m)

# The courtyard's solids as (x, z, radius) circles in its own frame, so props keep clear of them
# (walls are handled by HALF_INNER and NORTH_CLEAR).
COURTYARD_KEEP_OUT = [
    (6.2, 0.3, 3.2),  # portico
    (0.4, 0.8, 0.8), (1.6, -5.2, 0.8),  # columns
    (-3.4, -1.5, 2.4),  # arch and its piers
    (7.9, -5.9, 1.6), (2.2, 3.6, 1.0), (-7.8, 1.5, 1.0),  # crates
    (-2.5, -3.5, 1.8),  # the table's path (the level has no occluders, but the space reads like the courtyard)
]
NORTH_CLEAR = -8.2  # metres: props stay south of the north wall's inner face (-8.8)


def textures() -> dict:
    planks = tex_wood_planks()
    sets = (tex_stone_blocks(), tex_bricks(), tex_flagstones(), planks, tex_varnished_planks(planks),
            tex_plaster_bumps())
    return {ts.name: ts for ts in sets}


def place(mesh: Mesh, name: str, R: np.ndarray, T: np.ndarray) -> Mesh:
    """A copy of a world-space mesh turned by R (3, 3) about the origin and moved by T; its texture
    coordinates stay (the texture turns with it)."""
    return Mesh(name, mesh.material, mesh.positions @ R.T + T, mesh.normals @ R.T, mesh.uvs.copy(),
                mesh.faces.copy())


def merge(name: str, meshes: list[Mesh]) -> Mesh:
    """One mesh of several of the same material (vertices kept apart: no welding)."""
    offs = np.cumsum([0] + [len(m.positions) for m in meshes[:-1]])
    return Mesh(name, meshes[0].material, np.vstack([m.positions for m in meshes]),
                np.vstack([m.normals for m in meshes]), np.vstack([m.uvs for m in meshes]),
                np.vstack([m.faces + o for m, o in zip(meshes, offs, strict=True)]))


def prop(kind: str, rng: np.random.Generator, tile_m: dict, x: float, z: float) -> tuple[list[Mesh], float]:
    """One prop standing on the ground at (x, z) -> its meshes and the radius it occupies."""
    yaw = float(rng.uniform(0.0, 360.0))
    out = []
    if kind in ("crate", "crates"):
        s = float(rng.uniform(0.4, 1.3))
        b = MeshBuilder("p", "wood", tile_m["wood"], R=rot_y(yaw), T=(x, 0.0, z))
        b.box((-s / 2, -OVERLAP, -s / 2), (s / 2, s, s / 2))
        out.append(b.finish())
        if kind == "crates":  # a smaller one on top, turned against the first
            s2 = s * float(rng.uniform(0.5, 0.8))
            b = MeshBuilder("p", "wood", tile_m["wood"], R=rot_y(yaw + float(rng.uniform(10, 40))), T=(x, s, z))
            b.box((-s2 / 2, -OVERLAP, -s2 / 2), (s2 / 2, s2, s2 / 2))
            out.append(b.finish())
        return out, s * 0.75
    if kind == "barrel":
        r, h = float(rng.uniform(0.25, 0.45)), float(rng.uniform(0.7, 1.1))
        b = MeshBuilder("p", "wood", tile_m["wood"])
        b.prism(x, z, r, -OVERLAP, h, sides=24)
        out.append(b.finish())
        return out, r + 0.1
    if kind == "column":
        r, h = float(rng.uniform(0.18, 0.4)), float(rng.uniform(1.2, 3.6))
        b = MeshBuilder("p", "polished_stone", tile_m["polished_stone"])
        b.prism(x, z, r, -OVERLAP, h, sides=32)
        out.append(b.finish())
        return out, r + 0.1
    if kind == "plinth":  # a low stone block with a smaller one on it
        w, d, h = (float(v) for v in rng.uniform((0.6, 0.6, 0.3), (1.8, 1.4, 0.7)))
        b = MeshBuilder("p", "stone_wall", tile_m["stone_wall"], R=rot_y(yaw), T=(x, 0.0, z))
        b.box((-w / 2, -OVERLAP, -d / 2), (w / 2, h, d / 2))
        b.box((-w / 4, h - OVERLAP, -d / 4), (w / 4, h + 0.5 * h, d / 4))
        out.append(b.finish())
        return out, 0.5 * math.hypot(w, d)
    # bench: a brick seat on two legs
    w, d, h = float(rng.uniform(1.2, 2.4)), float(rng.uniform(0.35, 0.55)), float(rng.uniform(0.4, 0.5))
    b = MeshBuilder("p", "brick", tile_m["brick"], R=rot_y(yaw), T=(x, 0.0, z))
    b.box((-w / 2, h - 0.1, -d / 2), (w / 2, h, d / 2))
    for sx in (-1, 1):
        cx = sx * (w / 2 - 0.2)
        b.box((cx - 0.1, -OVERLAP, -d / 2 + 0.05), (cx + 0.1, h - 0.1 + OVERLAP, d / 2 - 0.05))
    out.append(b.finish())
    return out, 0.5 * w


PROP_KINDS = ("crate", "crates", "barrel", "barrel", "column", "column", "plinth", "bench")


def canopy(rng: np.random.Generator, tile_m: dict, keep: list) -> tuple[list[Mesh], list]:
    """A roof slab on round columns over a random rectangle of the tile's free west half (local
    frame) -> its meshes (slab, columns) and the columns' keep-out circles."""
    x0, x1 = -8.4, float(rng.uniform(-4.0, -1.0))
    z0 = float(rng.uniform(2.0, 3.5))
    z1 = z0 + float(rng.uniform(3.5, 5.0))
    slab = MeshBuilder("c", "stone_wall", tile_m["stone_wall"])
    slab.box((x0 - 0.5, CANOPY_H, z0 - 0.5), (x1 + 0.5, CANOPY_H + 0.3, z1 + 0.5))
    cols = MeshBuilder("c", "polished_stone", tile_m["polished_stone"])
    circles = []
    for cx in (x0, 0.5 * (x0 + x1), x1):
        for cz in (z0, z1):
            cols.prism(cx, cz, 0.22, -OVERLAP, CANOPY_H + OVERLAP, sides=24)
            circles.append((cx, cz, 0.5))
    return [slab.finish(), cols.finish()], circles


def build(tiles: int, n_props: int, seed: int) -> tuple[SceneData, dict]:
    rng = np.random.default_rng(seed)
    texsets = textures()
    base, base_cfg, _ = scene_courtyard(texsets)
    tile_m = {m.name: texsets[m.texture].tile_m for m in base.materials.values()}
    sc = SceneData(f"level_{tiles}")
    sc.materials, sc.textures = base.materials, texsets
    span = tiles * PITCH
    g = MeshBuilder("ground", "flagstone_ground", tile_m["flagstone_ground"])
    g.box((-PITCH / 2, -0.2, -PITCH / 2), (span - PITCH / 2, 0.0, span - PITCH / 2))
    sc.add(g.finish())
    solids = [m for m in base.meshes if m.name != "ground"]
    for i in range(tiles):
        for j in range(tiles):
            tag = f"t{i}_{j}"
            turn = int(rng.integers(4)) * 90.0
            R = rot_y(turn)
            T = np.array([i * PITCH, 0.0, j * PITCH])
            for m in solids:
                sc.add(place(m, f"{tag}_{m.name}", R, T))
            keep = list(COURTYARD_KEEP_OUT)
            local = []  # this tile's extra meshes in the courtyard's frame, turned with it below
            if rng.random() < 0.5:
                parts, circles = canopy(rng, tile_m, keep)
                local += [(f"canopy_{k}", p) for k, p in enumerate(parts)]
                keep += circles
            placed = []
            for _ in range(n_props):
                kind = PROP_KINDS[int(rng.integers(len(PROP_KINDS)))]
                for _try in range(40):  # rejection: clear of the courtyard's solids and the other props
                    x, z = (float(v) for v in rng.uniform((-HALF_INNER, NORTH_CLEAR), (HALF_INNER, HALF_INNER)))
                    meshes, rad = prop(kind, rng, tile_m, x, z)
                    if all(math.hypot(x - cx, z - cz) > rad + cr for cx, cz, cr in keep):
                        keep.append((x, z, rad))
                        placed += meshes
                        break
            by_mat: dict[str, list[Mesh]] = {}
            for m in placed:
                by_mat.setdefault(m.material, []).append(m)
            local += [(f"props_{mat}", merge("p", ms)) for mat, ms in sorted(by_mat.items())]
            for name, m in local:
                sc.add(place(m, f"{tag}_{name}", R, T))
    centre = [0.5 * (span - PITCH), 0.0, 0.5 * (span - PITCH)]
    cfg = {
        "geometry": "level.glb",
        "sun": base_cfg["sun"],
        "sky": base_cfg["sky"],
        "bake": {"texel_density": TEXEL_DENSITY, "samples": SAMPLES, "bounces": BOUNCES,
                 "probe_spacing": max(1.0, span / 40.0)},  # ~40^2 x height probes, not one per metre
        "render": {"size": [320, 240], "exposure": 1.0},
        "camera": [
            cam("overview", [centre[0] - 0.6 * span, 0.45 * span, centre[2] + 0.6 * span], centre, 50.0),
            cam("entrance", [0.0, 1.7, -8.5], [2.0, 1.0, 3.0], 60.0),
        ],
    }
    return sc, cfg


def count_texels(scene_toml: Path) -> None:
    """The baker's atlas and texels at the level's draft and default densities (no rays)."""
    sys.path.insert(0, str(ROOT))
    from baker import bake
    from baker.scene import load_scene

    scene = load_scene(scene_toml)
    for quality in ("draft", "default"):
        cfg = bake.resolve_config(scene, quality=quality)
        t = time.perf_counter()
        _, (w, h), work = bake.prepare(scene, cfg)
        n = len(work.texels)
        print(f"{quality}: {cfg.texel_density:g} texels/m, lightmap {w}x{h}, {n} texels "
              f"({n / (w * h):.0%} of the map), {len(work.tris)} triangles; atlas + texels in "
              f"{time.perf_counter() - t:.1f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tiles", type=int, required=True, help="N: the level is N x N courtyards")
    ap.add_argument("--props", type=int, default=20, help="props per tile (default 20)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=None, help="folder (default out/level_N)")
    ap.add_argument("--texels", action="store_true", help="also print the atlas size and texels (slow)")
    a = ap.parse_args(argv)
    if not 1 <= a.tiles <= 64 or not 0 <= a.props <= 200:
        print("error: --tiles must be in [1, 64] and --props in [0, 200]", file=sys.stderr)
        return 2
    out = a.out or ROOT / "out" / f"level_{a.tiles}"
    out.mkdir(parents=True, exist_ok=True)
    t = time.perf_counter()
    sc, cfg = build(a.tiles, a.props, a.seed)
    gltf, blob = build_gltf(sc)
    gltf["asset"]["generator"] = "dirlight assets/make_level.py"
    glb = out / cfg["geometry"]
    write_glb(glb, gltf, blob)
    write_toml(out / "scene.toml", cfg, f"{a.tiles}x{a.tiles} courtyards with {a.props} props each (seed {a.seed})")
    text = (out / "scene.toml").read_text().replace("assets/make_scenes.py", "assets/make_level.py")
    (out / "scene.toml").write_text(text)
    ntri = sum(len(m.faces) for m in sc.meshes)
    area = sum(m.area for m in sc.meshes)
    print(f"{glb}: {glb.stat().st_size / 2**20:.1f} MiB, {len(sc.meshes)} meshes, {ntri} triangles, "
          f"{area:.0f} m^2, in {time.perf_counter() - t:.1f} s")
    if a.texels:
        count_texels(out / "scene.toml")
    return 0


if __name__ == "__main__":
    sys.exit(main())
