"""The courtyard scene (the default scene): an outdoor ruin on flagstones, with stepped stone
walls, a brick-pillared portico, round columns, an arch and wooden crates, lit by the sun and
sky; its occluders are a walker and the table prop."""

from __future__ import annotations

from .conventions import OVERLAP, SKY_RADIANCE, SUN_IRRADIANCE
from .gltf import Material, SceneData
from .mesh import MeshBuilder
from .scene_toml import cam
from .transforms import rot_y


def stone_materials():
    return {
        "flagstone_ground": Material("flagstone_ground", (1.0, 1.0, 1.0), 0.9, texture="flagstones"),
        "stone_wall": Material("stone_wall", (1.0, 1.0, 1.0), 0.85, texture="stone_blocks"),
        "polished_stone": Material("polished_stone", (1.0, 1.0, 1.0), 0.3, texture="stone_blocks"),
        "brick": Material("brick", (1.0, 1.0, 1.0), 0.8, texture="bricks"),
        "wood": Material("wood", (1.0, 1.0, 1.0), 0.5, texture="wood_planks"),  # oiled crates
    }


def scene_courtyard(texsets):
    sc = SceneData("courtyard")
    sc.materials = stone_materials()
    sc.textures = texsets
    tile = {m.name: texsets[m.texture].tile_m for m in sc.materials.values()}

    def B(name, mat, **kw):
        return MeshBuilder(name, mat, tile[mat], **kw)

    half = 11.0
    g = B("ground", "flagstone_ground")
    g.box((-half, -0.2, -half), (half, 0.0, half))
    sc.add(g.finish())

    # ruined perimeter walls (0.4 m thick, stepped tops); local x along the wall.
    # All stand in the ground (tops unchanged).  Corners: the west / east walls end
    # OVERLAP inside the north wall, and the north wall's outer ends reach OVERLAP
    # past their outer faces (so no faces are flush there); the west / east walls
    # go 2 x OVERLAP deep so that their bottoms are not coplanar with the north
    # wall's bottom where they overlap.
    wt, ov = 0.4, OVERLAP
    walls = [
        # name, rotation about y, centre-line point (T), xs, heights
        ("wall_north_0", 0.0, (0, 0, -9.0), [-9.6 - ov, -7.0, -4.6, -3.4, -1.2], [3.8, 3.5, 2.4, 3.1]),
        ("wall_north_1", 0.0, (0, 0, -9.0), [1.2, 3.0, 5.8, 7.4, 9.6 + ov], [3.6, 3.9, 2.7, 3.4]),
        # west wall: local +x -> world -z (rot +90 about y maps x->-z), outer face at x=-9.6;
        # its north end (z = -8.8, the north wall's inner face) reaches ov into that wall
        ("wall_west", 90.0, (-9.4, 0, 0), [-8.8 - ov, -5.0, -1.5, 0.8, 2.5], [3.4, 2.9, 2.0, 1.1]),
        ("wall_east", 90.0, (9.4, 0, 0), [-8.8 - ov, -6.0, -4.2, -2.0], [3.7, 3.2, 2.3]),
    ]
    for name, rdeg, T, xs, hs in walls:
        b = B(name, "stone_wall", R=rot_y(rdeg), T=T)
        if rdeg == 90.0:
            xs = [-x for x in xs][::-1]  # local x = -world z
            hs = hs[::-1]
        sink = ov if rdeg == 0.0 else 2 * ov
        b.skyline_wall(xs, [h + sink for h in hs], wt, y0=-sink)
        sc.add(b.finish())

    # portico: roof slab on four square pillars (large shadow); the pillars go
    # ov into the ground and ov up into the slab
    px0, px1, pz0, pz1 = 4.2, 8.2, -1.6, 2.2
    ph, ps = 3.2, 0.25
    for i, (x, z) in enumerate(((px0, pz0), (px1, pz0), (px0, pz1), (px1, pz1))):
        b = B(f"pillar_{i}", "brick")
        b.box((x - ps, -ov, z - ps), (x + ps, ph + ov, z + ps))
        sc.add(b.finish())
    b = B("roof_slab", "stone_wall")
    b.box((px0 - 0.7, ph, pz0 - 0.7), (px1 + 0.7, ph + 0.3, pz1 + 0.7))
    sc.add(b.finish())

    # two free-standing round columns (16-sided), one broken
    for i, (x, z, h) in enumerate(((0.4, 0.8, 3.4), (1.6, -5.2, 1.7))):
        b = B(f"column_{i}", "polished_stone")
        b.prism(x, z, 0.3, -ov, h, sides=16)
        sc.add(b.finish())

    # arch over two piers; the opening faces +z (towards the entrance camera).
    # Piers stand ov deep in the ground; the ring's feet reach ov down into the
    # piers, whose tops are ov / 2 above the springing line (so the ring's vertex
    # row there does not lie on the pier's top face).
    ax, az = -3.4, -1.5
    r_in, r_out, depth, pier_h = 1.2, 1.75, 0.6, 2.3
    for i, sx in enumerate((-1, 1)):
        b = B(f"arch_pier_{i}", "stone_wall")
        x0, x1 = sorted((ax + sx * r_in, ax + sx * r_out))
        b.box((x0 - 0.05, -ov, az - depth / 2 - 0.05), (x1 + 0.05, pier_h + ov / 2, az + depth / 2 + 0.05))
        sc.add(b.finish())
    b = B("arch_ring", "brick", T=(ax, 0.0, az))
    b.arch_ring(r_in, r_out, depth, pier_h, segments=12, leg=ov)
    sc.add(b.finish())

    # crates (y0: what they stand on -- the ground, or crate_0 for crate_2); each
    # reaches ov down into it, tops unchanged
    crates = [
        ("crate_0", (7.4, -6.6), 1.0, 0.0, 0.0),
        ("crate_1", (8.4, -5.2), 0.8, 22.0, 0.0),
        ("crate_2", (7.45, -6.55), 0.7, -12.0, 1.0),
        ("crate_3", (2.2, 3.6), 0.9, 35.0, 0.0),
        ("crate_4", (-7.8, 1.5), 0.8, -20.0, 0.0),
    ]
    for name, (x, z), s, rdeg, y0 in crates:
        b = B(name, "wood", R=rot_y(rdeg), T=(x, y0, z))
        b.box((-s / 2, -ov, -s / 2), (s / 2, s, s / 2))
        sc.add(b.finish())

    cfg = {
        "geometry": "courtyard.glb",
        "sun": {"direction": [0.55, 0.58, 0.42], "irradiance": SUN_IRRADIANCE, "angular_diameter_deg": 2.0},
        "sky": {"radiance": SKY_RADIANCE},
        "bake": {"texel_density": 6.0, "samples": 256, "bounces": 6},
        "render": {"size": [320, 240], "exposure": 1.0},
        # entrance: standing in the north doorway looking south, against the sun
        "camera": [
            cam("entrance", [0.0, 1.7, -8.5], [2.0, 1.0, 3.0], 60.0),
            cam("overview", [-13.0, 15.0, 13.0], [0.5, 0.0, -2.5], 50.0),
            cam("arch", [-7.5, 1.6, 1.5], [-2.5, 1.2, -3.0], 60.0),
            cam("table", [0.9, 2.3, -1.5], [-1.0, 0.2, -4.5], 55.0),
        ],
        # dynamic soft shadows: a 10 deg light cone (5 x the sun's 2 deg, as Unreal's capsule
        # shadows pick it); 2.5 m reach: a 1.8 m walker's head shadow lands ~2.2 m away
        "shadows": {"cone_deg": 10.0, "influence": 2.5, "method": "exact"},
        # a walker through the arch (x = -3.4, between its piers; the "arch" camera) and out into
        # the sun in front of the "entrance" camera, passing 1 m south of column_0
        "occluder": [
            {"kind": "character", "path": [[-3.4, 0.0, -4.5], [-3.4, 0.0, 1.5], [1.8, 0.0, 2.0]], "speed": 1.3,
             "height": 1.8},
            # a table pushed slowly across the open ground north of the arch's shadow (the "table"
            # camera); its top's sun shadow lands ~0.9 m north-west of it; 1.5 m of influence
            {"kind": "prop", "mesh": "table.glb", "path": [[-1.6, 0.0, -4.4], [0.0, 0.0, -3.6]], "speed": 0.2,
             "rotation_deg": [0.0, 20.0, 0.0], "influence": 1.5},
        ],
    }
    return sc, cfg, "outdoor ruin (default scene)"
