"""The two sides of double-sided surfaces as two one-sided meshes (docs/leaks.md).

A glTF doubleSided triangle is a surface on both sides, and the two sides see different light (a
fence lit from the front and looked at from behind). One set of lightmap texels holds one
hemisphere, so `split_double_sided` gives every mesh whose material is double-sided a back copy:
the same vertices with reversed winding, negated normals and negated tangents (xyz and w: the
tangent frame the viewer's flipped-normal path used, so a normal map reads the same from behind),
the same uv0 and COLOR_0, no TEXCOORD_1 (the artist's layout holds the front; the back is charted
by xatlas). Both copies get a one-sided copy of the material, so the atlas charts them apart, the
bake gives each side its own texels and hemisphere, and the viewer culls each copy's back face.

The copies lie in one plane, so the tracer must not see both: Mesh.twin and Mesh.back mark the
pairs, baker.geometry.flatten puts the back copies' triangles last and the tracer traces only the
others (Triangles.traced). The front copy still is a double-sided surface for rays (its back is no
hole and no inside); a ray that hits it from behind reads the light of the back copy's texels at
the same point (Triangles.twin_uv1). Seams never join a front chart to a back chart
(Triangles.back is part of the weld in baker/seams.py).

A closed double-sided mesh (exporters mark whole scenes double-sided) is not split: the back of
a solid is its inside, which nothing outside sees; it stays as it was (a double-sided surface
whose back reads nothing, shaded by the viewer with the flipped normal). Scenes without other
double-sided meshes come back unchanged (the same object), so their bakes do not change. The bake
(baker.bake.prepare), flatten and the viewer (viewer/resources.py) all call this on the loaded
scene (for_atlas: only where the atlas was made for the split scene), so the atlas meshes of a
bake match the meshes the viewer draws. Double-sided emitters still emit from their front only.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from baker.scene import BACK_SUFFIX, Scene
from baker.solids import closed_meshes


def open_double_sided(scene: Scene) -> set[int]:
    """Indices of the meshes to split: double-sided material, not a closed solid."""
    ds = [i for i, m in enumerate(scene.meshes) if getattr(scene.materials[m.material], "double_sided", False)]
    closed = closed_meshes([(scene.meshes[i].positions, scene.meshes[i].indices) for i in ds])
    return {i for i, c in zip(ds, closed, strict=True) if not c}


def for_atlas(scene: Scene, n_atlas: int) -> Scene:
    """The scene as an atlas of `n_atlas` meshes describes it: split (what bakes make) or, for an
    atlas made for the meshes as loaded (older bakes, atlases made by hand), as it is, whose
    double-sided triangles then have one side's texels (the back shaded from the front's)."""
    split = split_double_sided(scene)
    return scene if n_atlas == len(scene.meshes) and n_atlas != len(split.meshes) else split


def split_double_sided(scene: Scene) -> Scene:
    """`scene` with each double-sided mesh as a front and a back copy (module docstring); the
    back copies come after all other meshes. Idempotent: a split scene is returned as it is."""
    split = set() if getattr(scene, "sides_split", False) else open_double_sided(scene)
    if not split:
        return scene
    from baker.tangents import mesh_tangents  # the tangents the viewer draws with, negated for the back

    materials = list(scene.materials)
    one_sided: dict[int, int] = {}
    fronts, backs = [], []
    n = len(scene.meshes)
    for i, mesh in enumerate(scene.meshes):
        if i not in split:
            fronts.append(mesh)
            continue
        mat = scene.materials[mesh.material]
        if mesh.material not in one_sided:
            one_sided[mesh.material] = len(materials)
            materials.append(dataclasses.replace(mat, double_sided=False))
        mi = one_sided[mesh.material]
        twin = n + len(backs)
        fronts.append(dataclasses.replace(mesh, material=mi, twin=twin))
        back = dataclasses.replace(
            mesh, name=mesh.name + BACK_SUFFIX, normals=(-np.asarray(mesh.normals, np.float32)),
            indices=np.ascontiguousarray(np.asarray(mesh.indices)[:, [0, 2, 1]]), material=mi, uv1=None,
            tangents=(-mesh_tangents(mesh)).astype(np.float32), twin=len(fronts) - 1, back=True)
        backs.append(back)
    out = dataclasses.replace(scene, meshes=fronts + backs, materials=materials)
    out.sides_split = True
    return out
