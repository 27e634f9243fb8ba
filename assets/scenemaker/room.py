"""The room scene: an interior with one west window, varnished floor boards, plaster walls and
wooden furniture, lit by the sun through the window (room_sun_direction, room_sun_patch: where
its light lands on the floor); its occluders are a walker and the crate prop."""

from __future__ import annotations

import math

import numpy as np

from .conventions import OVERLAP, SKY_RADIANCE, SUN_IRRADIANCE
from .gltf import Material, SceneData
from .mesh import MeshBuilder
from .scene_toml import cam
from .transforms import rot_y

ROOM = dict(x=3.0, z=2.5, h=3.0, t=0.2, floor_t=0.1, win_z=(-0.6, 0.6), win_y=(0.9, 2.3))


def scene_room(texsets):
    sc = SceneData("room")
    sc.materials = {
        "plaster": Material("plaster", (0.72, 0.70, 0.66), 0.9, texture="plaster_bumps"),
        "wood_floor": Material("wood_floor", (1.0, 1.0, 1.0), 1.0, texture="varnished_planks"),
        "wood_furniture": Material("wood_furniture", (1.0, 1.0, 1.0), 0.45, texture="wood_planks"),
        "flagstone_ground": Material("flagstone_ground", (1.0, 1.0, 1.0), 0.9, texture="flagstones"),
    }
    sc.textures = texsets
    tile = {m.name: texsets[m.texture].tile_m if m.texture else 1.0 for m in sc.materials.values()}

    def B(name, mat, **kw):
        return MeshBuilder(name, mat, tile[mat], **kw)

    X, Z, H, t, ft = ROOM["x"], ROOM["z"], ROOM["h"], ROOM["t"], ROOM["floor_t"]
    (wz0, wz1), (wy0, wy1) = ROOM["win_z"], ROOM["win_y"]
    ov = OVERLAP

    g = B("ground", "flagstone_ground")  # outside, 3 m beyond the walls, under the floor
    g.box((-X - t - 3.0, -ft - 0.2, -Z - t - 3.0), (X + t + 3.0, -ft, Z + t + 3.0))
    sc.add(g.finish())
    # floor slab: top at 0, sunk ov into the ground, ov wider than the walls' outside
    # (a 3 cm plinth) so that no wall face is flush with a floor face
    b = B("floor", "wood_floor")
    b.box((-X - t - ov, -ft - ov, -Z - t - ov), (X + t + ov, 0.0, Z + t + ov))
    sc.add(b.finish())
    # ceiling slab: bottom at H, ov wider than the walls' outside (a 3 cm eave);
    # the walls reach ov up into it
    b = B("ceiling", "plaster")
    b.box((-X - t - ov, H, -Z - t - ov), (X + t + ov, H + t, Z + t + ov))
    sc.add(b.finish())

    # the four walls as ONE closed solid (a rectangular ring with the west window
    # cut through it): separate wall boxes would either touch (T-junctions at the
    # corners and around the window) or, flush as they are, overlap coplanar.
    # y from -ov (in the floor slab) to H + ov (in the ceiling slab).
    b = B("walls", "plaster")
    y0, y1 = -ov, H + ov
    ox, oz, ix, iz = X + t, Z + t, X, Z
    outer = [(-ox, -oz), (ox, -oz), (ox, oz), (-ox, oz)]
    inner = [(-ix, -iz), (ix, -iz), (ix, iz), (-ix, iz)]
    for y, n in ((y1, (0, 1, 0)), (y0, (0, -1, 0))):
        b.holed_poly([(x, y, z) for x, z in outer], [(x, y, z) for x, z in inner], n)
    b.flat_poly([(-ox, y0, -oz), (ox, y0, -oz), (ox, y1, -oz), (-ox, y1, -oz)], (0, 0, -1))  # north, outside
    b.flat_poly([(-ox, y0, oz), (ox, y0, oz), (ox, y1, oz), (-ox, y1, oz)], (0, 0, 1))  # south, outside
    b.flat_poly([(ox, y0, -oz), (ox, y0, oz), (ox, y1, oz), (ox, y1, -oz)], (1, 0, 0))  # east, outside
    b.flat_poly([(-ix, y0, -iz), (ix, y0, -iz), (ix, y1, -iz), (-ix, y1, -iz)], (0, 0, 1))  # north, inside
    b.flat_poly([(-ix, y0, iz), (ix, y0, iz), (ix, y1, iz), (-ix, y1, iz)], (0, 0, -1))  # south, inside
    b.flat_poly([(ix, y0, -iz), (ix, y0, iz), (ix, y1, iz), (ix, y1, -iz)], (-1, 0, 0))  # east, inside
    win = [(wy0, wz0), (wy0, wz1), (wy1, wz1), (wy1, wz0)]
    for x, zz, n in ((-ox, oz, (-1, 0, 0)), (-ix, iz, (1, 0, 0))):  # west, outside / inside, with the window
        rect = [(x, y0, -zz), (x, y0, zz), (x, y1, zz), (x, y1, -zz)]
        b.holed_poly(rect, [(x, y, z) for y, z in win], n)
    b.flat_poly([(-ox, wy0, wz0), (-ix, wy0, wz0), (-ix, wy0, wz1), (-ox, wy0, wz1)], (0, 1, 0))  # sill
    b.flat_poly([(-ox, wy1, wz0), (-ix, wy1, wz0), (-ix, wy1, wz1), (-ox, wy1, wz1)], (0, -1, 0))  # lintel
    b.flat_poly([(-ox, wy0, wz0), (-ix, wy0, wz0), (-ix, wy1, wz0), (-ox, wy1, wz0)], (0, 0, 1))  # jamb
    b.flat_poly([(-ox, wy0, wz1), (-ix, wy0, wz1), (-ix, wy1, wz1), (-ox, wy1, wz1)], (0, 0, -1))  # jamb
    sc.add(b.finish())

    # furniture: legs and boxes reach ov down into the floor, table / bench legs
    # ov up into the top board (tops unchanged)
    b = B("table", "wood_furniture", T=(-0.2, 0.0, -0.7))
    tw, td, th, tt, lg = 1.4, 0.8, 0.75, 0.05, 0.06
    b.box((-tw / 2, th - tt, -td / 2), (tw / 2, th, td / 2))
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (tw / 2 - 0.08), sz * (td / 2 - 0.08)
            b.box((cx - lg / 2, -ov, cz - lg / 2), (cx + lg / 2, th - tt + ov, cz + lg / 2))
    sc.add(b.finish())
    b = B("bench", "wood_furniture", T=(0.4, 0.0, -2.15))
    bw, bd, bh, bt = 1.8, 0.4, 0.45, 0.05
    b.box((-bw / 2, bh - bt, -bd / 2), (bw / 2, bh, bd / 2))
    for sx in (-1, 1):
        cx = sx * (bw / 2 - 0.15)
        b.box((cx - 0.04, -ov, -bd / 2 + 0.03), (cx + 0.04, bh - bt + ov, bd / 2 - 0.03))
    sc.add(b.finish())
    for name, (x, z), s, rdeg in (("box_0", (2.2, 1.6), 0.6, 15.0), ("box_1", (1.3, 2.0), 0.45, -25.0)):
        b = B(name, "wood_furniture", R=rot_y(rdeg), T=(x, 0.0, z))
        b.box((-s / 2, -ov, -s / 2), (s / 2, s, s / 2))
        sc.add(b.finish())
    # a round barrel: smooth curved sides, so the room has lightmap seams to stitch (docs/seams.md)
    b = B("barrel", "wood_furniture", T=(-1.6, 0.0, 1.5))
    b.prism(0.0, 0.0, 0.3, -ov, 0.8, sides=24)
    sc.add(b.finish())

    sun_dir = room_sun_direction()
    cfg = {
        "geometry": "room.glb",
        "sun": {
            "direction": [round(float(v), 4) for v in sun_dir],
            "irradiance": SUN_IRRADIANCE,
            "angular_diameter_deg": 1.0,
        },
        "sky": {"radiance": SKY_RADIANCE},
        "bake": {"texel_density": 16.0, "samples": 256, "bounces": 12},
        "render": {"size": [320, 240], "exposure": 4.0},  # lit through one window only: darker
        "camera": [
            cam("inside", [1.8, 1.5, 2.0], [-2.0, 1.0, -0.5], 70.0),
            cam("corner", [-2.7, 2.5, 2.2], [0.4, 0.3, -1.0], 65.0),
        ],
        "shadows": {"cone_deg": 20.0, "influence": 2.0, "method": "exact"},  # shadowstudy: best cone (docs/shadows.md)
        # a walker through the window's sun patch (x = -1.35, z in [-1.1, 0.05]: its shadow falls
        # towards the table), then east between the table (z > -1.1) and the bench (z < -1.95);
        # in view of both cameras, 0.45 m clear of the table and 0.9 m of the barrel
        "occluder": [
            {"kind": "character", "path": [[-1.35, 0.0, 0.8], [-1.35, 0.0, -1.55], [1.8, 0.0, -1.55]], "speed": 1.1,
             "height": 1.75},
            # an open crate slid along the window wall, in the sun from the window: its shadow
            # falls into the sun patch east of it (the walker passes 0.15 m clear)
            {"kind": "prop", "mesh": "crate.glb", "path": [[-2.1, 0.0, -0.5], [-2.1, 0.0, 0.1]], "speed": 0.1,
             "rotation_deg": [0.0, -15.0, 0.0], "influence": 1.0},
        ],
        # the varnished floor reflects the window (docs/reflections.md): one probe at the room's centre, its box
        # the room's inside; a second low in front of the barrel, where the first sees past the barrel
        # and the table to the lit walls (reflstudy specular), its parallax box the room's and its
        # influence the floor around the barrel (nested: it takes over there, docs/reflections.md)
        "reflection_probe": [
            {"position": [0.0, 1.3, 0.3], "box_min": [-X, 0.0, -Z], "box_max": [X, H, Z], "resolution": 64},
            {"position": [-0.8, 0.4, 1.0], "box_min": [-X, 0.0, -Z], "box_max": [X, H, Z], "resolution": 64,
             "influence_min": [-2.0, 0.0, 0.0], "influence_max": [0.3, 1.2, Z], "blend": 0.5},
        ],
    }
    return sc, cfg, "interior with a west window, sun patch on the floor"


def room_sun_direction():
    """Towards the sun: from the west (-x), elevation 38 deg, slightly from +z."""
    el, az = math.radians(38.0), math.radians(18.0)
    return np.array([-math.cos(el) * math.cos(az), math.sin(el), math.cos(el) * math.sin(az)])


def room_sun_patch(sun_dir):
    """Where the window's light lands: project the opening's corners along -sun.

    Returns the floor-plane (y=0) hit points of the opening's 8 corners (outer and
    inner face of the 0.2 m wall, alternating); main() asserts the inner ones are
    inside the room.  check_scenes.py ray-casts the actual lit patch."""
    X = ROOM["x"]
    (wz0, wz1), (wy0, wy1) = ROOM["win_z"], ROOM["win_y"]
    d = -np.asarray(sun_dir, float)
    hits = []
    for y in (wy0, wy1):
        for z in (wz0, wz1):
            for x_face in (-X - ROOM["t"], -X):  # outer and inner edge of the opening
                p = np.array([x_face, y, z])
                s = -p[1] / d[1]
                hits.append(p + s * d)
    return np.array(hits)
