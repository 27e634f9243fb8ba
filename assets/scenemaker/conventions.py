"""The numbers the scenes share: the sun's irradiance and the sky's radiance of the sunlit scenes,
and OVERLAP, how far a solid reaches into what it rests on or abuts."""

SUN_IRRADIANCE = [3.0, 2.8, 2.5]
# Solids never just touch (courtyard, room): a face lying on another solid's face
# leaves T-junctions (one mesh's edges in the middle of the other's face) and the
# rasteriser leaves pixel cracks along them, through which hidden faces (with
# unrelated lightmap texels) shine.  So every solid that rests on or abuts another
# reaches INTO it by OVERLAP (walls / pillars / crates start below the ground,
# walls go up into the ceiling slab, wall ends into the wall they meet, ...), and
# no two solids have coplanar overlapping faces (check_scenes.py checks both).
OVERLAP = 0.03
SKY_RADIANCE = [0.25, 0.32, 0.45]
