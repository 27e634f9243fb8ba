#!/usr/bin/env python3
"""Generate the dirlight test scenes (deterministic).

    python assets/make_scenes.py            # writes assets/scenes/{cornell,courtyard,room}/

Each scene directory gets
    scene.toml   sun / sky / bake / render / camera settings for the loader
    NAME.glb     glTF 2.0 binary: one node + one mesh per object, named
                 materials, embedded PNG textures (albedo sRGB, normal map linear)

Conventions (all of them are relied on by the baker / viewer):
  * metres, +Y up, right-handed; every vertex is already in world space
    (all node transforms are identity).
  * Triangles are counter-clockwise seen from the front side.  Closed solids
    (ground slab, walls, boxes, pillars, arch) face outwards; the Cornell box
    rectangles are one-sided and face into the box exactly like Mitsuba's.
  * NORMAL is flat per face on hard-edged parts (a box has 24 vertices) and
    smooth on curved parts (prism sides, arch intrados / extrados).
  * TEXCOORD_0 is in glTF convention (origin top-left, v grows downwards in
    the image) and tiles in world units: u = dot(p, T) / tile, v = -dot(p, B)
    / tile, where T / B are the face's tangent / "image up" axes picked per
    face from its local box-map axis (walls: B = +Y, so textures stand
    upright).  trimesh flips v on load (v_trimesh = 1 - v_gltf), which is the
    OpenGL bottom-left convention; both describe the same image placement.
  * TANGENT (xyz + handedness w) is written for every mesh; w = +1 everywhere
    (no mirrored mappings), bitangent = cross(N, T) * w = image "up" = +Y of
    the normal map (OpenGL / glTF convention).  trimesh ignores TANGENT.
  * Materials: baseColorFactor is the linear albedo; a baseColorTexture, when
    present, is the albedo (sRGB PNG) and the factor is left at 1.  metallic 0
    (dielectrics), roughness in [0.2, 1]; glossy ones (0.3-0.5) and one
    metallicRoughnessTexture (G = roughness, varnished floor boards, factor 1).
    The Cornell box's materials carry KHR_materials_specular specularFactor 0
    (pure Lambert, as Mitsuba's cornell_box() `diffuse`).
  * Normal maps (normalTexture, 8-bit linear PNG, TEXCOORD_0): glTF / OpenGL
    tangent space, +X = +u, +Y = image up, +Z out, made from smooth reliefs
    (rounded block edges, pillowed flagstones, eased board edges, plaster bumps)
    whose slopes reach 10-25 degrees over features several texels wide.  Emission: emissiveFactor has max 1 and the real
    strength is in KHR_materials_emissive_strength (added by patch_glb_json).
  * Samplers: linear / trilinear, REPEAT in both directions.
  * NOTE trimesh quantises baseColorFactor to uint8 on load (and on export,
    which is why this script writes the GLB itself); read exact factors from
    the raw glTF JSON (read_glb, in scenemaker/glb.py).

The code lives in the scenemaker package next to this script (see its __init__ for the module
list; not "scenegen": tests/scenegen.py has that name, and both folders can be on sys.path);
this script only drives it (main), and re-exports read_glb, srgb_to_linear and OVERLAP for
check_scenes.py and other callers that import make_scenes.
"""

from __future__ import annotations

import sys

import numpy as np
from scenemaker.conventions import OVERLAP
from scenemaker.cornell import scene_cornell
from scenemaker.courtyard import scene_courtyard
from scenemaker.glb import add_emissive_strength, patch_glb_json, read_glb, write_glb
from scenemaker.output import OUT_DIR, write_prop, write_scene
from scenemaker.props import prop_crate, prop_table
from scenemaker.room import ROOM, room_sun_direction, room_sun_patch, scene_room
from scenemaker.texture_maps import linear_to_srgb, srgb_to_linear
from scenemaker.textures import (
    tex_bricks,
    tex_flagstones,
    tex_plaster_bumps,
    tex_stone_blocks,
    tex_varnished_planks,
    tex_wood_planks,
)

__all__ = [
    "OUT_DIR",
    "OVERLAP",
    "add_emissive_strength",
    "linear_to_srgb",
    "main",
    "patch_glb_json",
    "read_glb",
    "srgb_to_linear",
    "write_glb",
]


def main(argv=None):
    planks = tex_wood_planks()
    sets = (tex_stone_blocks(), tex_bricks(), tex_flagstones(), planks, tex_varnished_planks(planks), tex_plaster_bumps())
    texsets = {ts.name: ts for ts in sets}
    for ts in texsets.values():
        albedo = "none" if ts.albedo is None else np.round(ts.mean_albedo(), 3).tolist()
        rough = "" if ts.roughness is None else f", roughness {ts.roughness.min():.2f}-{ts.roughness.max():.2f}"
        print(f"texture {ts.name}: mean linear albedo {albedo}, tile {ts.tile_m} m{rough}")
    sun = room_sun_direction()
    patch = room_sun_patch(sun)
    X, Z = ROOM["x"], ROOM["z"]
    inner = patch[1::2]  # through the inner edge of the opening
    assert np.all(inner[:, 0] > -X + 0.5) and np.all(inner[:, 0] < X) and np.all(np.abs(inner[:, 2]) < Z), inner
    print("room sun patch on the floor (x, z):", np.round(inner[:, [0, 2]], 2).tolist())
    for sc, cfg, comment in (scene_cornell(), scene_courtyard(texsets), scene_room(texsets)):
        write_scene(sc, cfg, comment)
    write_prop(prop_table(), "courtyard", "table.glb")
    write_prop(prop_crate(), "room", "crate.glb")


if __name__ == "__main__":
    main(sys.argv[1:])
