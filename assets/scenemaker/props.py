"""The rigid props (docs/props.md): dynamic occluders with a mesh of their own, not in the scene's glb
(they move, so the lightmap never sees them); untextured, so our probe-lit drawing and Mitsuba
shade the same material.  Local frame: standing on y = 0, centred on x = z = 0.  The courtyard's
table and the room's open crate."""

from __future__ import annotations

from .conventions import OVERLAP
from .gltf import Material, SceneData
from .mesh import MeshBuilder

PROP_WOOD = Material("prop_wood", (0.55, 0.42, 0.28), 0.8)


def prop_table():
    """A 1.4 x 0.8 m table, 0.78 m high: a 5 cm top on four 6 cm legs (thin parts, open below)."""
    sc = SceneData("table")
    sc.materials = {"prop_wood": PROP_WOOD}
    b = MeshBuilder("table", "prop_wood")
    tw, td, th, tt, lg = 1.4, 0.8, 0.78, 0.05, 0.06
    b.box((-tw / 2, th - tt, -td / 2), (tw / 2, th, td / 2))
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (tw / 2 - 0.08), sz * (td / 2 - 0.08)
            b.box((cx - lg / 2, 0.0, cz - lg / 2), (cx + lg / 2, th - tt + OVERLAP, cz + lg / 2))
    sc.add(b.finish())
    return sc


def prop_crate():
    """An open crate on two skids: 0.7 x 0.5 x 0.6 m, 3 cm walls, no lid (a concavity), 6 cm of
    air under its floor between the skids (light passes under it)."""
    sc = SceneData("crate")
    sc.materials = {"prop_wood": PROP_WOOD}
    b = MeshBuilder("crate", "prop_wood")
    w, d, h, t, skid = 0.7, 0.6, 0.56, 0.03, 0.06
    x0, x1, z0, z1 = -w / 2, w / 2, -d / 2, d / 2
    b.box((x0, skid, z0), (x1, skid + t, z1))  # floor
    b.box((x0, skid, z0), (x0 + t, h, z1))  # walls
    b.box((x1 - t, skid, z0), (x1, h, z1))
    b.box((x0 + t, skid, z0), (x1 - t, h, z0 + t))
    b.box((x0 + t, skid, z1 - t), (x1 - t, h, z1))
    for sx in (-1, 1):  # skids along z, under the side walls
        b.box((sx * (w / 2 - 0.1) - 0.04, 0.0, z0), (sx * (w / 2 - 0.1) + 0.04, skid + OVERLAP, z1))
    sc.add(b.finish())
    return sc
