"""The glTF conformance cases (docs/gltf.md): small glTF files, one or more per feature, each written by
an independent writer (the hand writer of handwriter.py, pygltflib, or trimesh's exporter), each
with what the loader must return computed from the case's own description (describe.py).

A case function takes a folder and returns a `Case`. Expected meshes are dicts of per-corner
arrays (m triangles, 3 corners, k values) in front-facing counter-clockwise order:
  positions, normals: (m, 3, 3) world space; uv0, uv1: (m, 3, 2) v up; colors: (m, 3, 4);
  tangents: (m, 3, 4) — a key that is absent is not checked, a None value must be None;
  material: {Material field: expected value} of the mesh's material.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from describe import (
    axis_angle,
    column_major,
    fan,
    image_rows_v_up,
    place,
    snorm,
    srgb_decode,
    strip,
    texture_transform,
    trs,
    unit,
    unorm,
    v_up,
    world_tangents,
)
from handwriter import ARRAY_BUFFER, BYTE, ELEMENT_ARRAY_BUFFER, FLOAT, SHORT, UNSIGNED_BYTE, UNSIGNED_INT, UNSIGNED_SHORT, Gltf, pack


@dataclass
class Case:
    name: str
    feature: str  # the row of docs/gltf.md's table it tests
    writer: str  # "hand", "pygltflib" or "trimesh"
    path: Path
    meshes: list[dict]
    lights: list[dict] | None = None  # expected Light fields, in any order; None: not checked
    warning: str | None = None  # the loader must print exactly one stderr line containing this
    materials: int | None = None  # expected len(materials) where it matters


# ---------------------------------------------------------------- material expectations
GLTF_DEFAULT = {  # glTF 2.0 §5.19 / §5.22 defaults; the material of a primitive without one too
    "base_color": (1.0, 1.0, 1.0), "metallic": 1.0, "roughness": 1.0, "emission": (0.0, 0.0, 0.0),
    "alpha": 1.0, "alpha_mode": "OPAQUE", "alpha_cutoff": 0.5, "double_sided": False, "normal_scale": 1.0,
    "specular": 1.0,
}


def mat(**kw) -> dict:
    """Expected material: glTF defaults overridden by kw."""
    return {**GLTF_DEFAULT, **kw}


def lambert(color) -> dict:
    """The JSON of a pure Lambert material (KHR_materials_specular specularFactor 0)."""
    return {"pbrMetallicRoughness": {"baseColorFactor": [*color, 1.0], "metallicFactor": 0.0, "roughnessFactor": 1.0},
            "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}}


# ---------------------------------------------------------------- geometry of the descriptions
QUAD_P = np.array([(-1, 0, 1), (1, 0, 1), (1, 0, -1), (-1, 0, -1)], float)  # 2 x 2 m, facing +y
QUAD_T = np.array([(0, 1, 2), (0, 2, 3)])
QUAD_N = np.tile([0.0, 1.0, 0.0], (4, 1))
QUAD_UV = np.array([(0, 1), (1, 1), (1, 0), (0, 0)], float)  # glTF v down: v = 0 at the far edge (z = -1)


def box_geometry(lo=(-0.5, 0.0, -0.5), hi=(0.5, 1.0, 0.5)) -> tuple[np.ndarray, np.ndarray]:
    """8 shared corners (index 4 ix + 2 iy + iz) and 12 outward counter-clockwise triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    p = np.array([[(lo, hi)[ix][0], (lo, hi)[iy][1], (lo, hi)[iz][2]]
                  for ix in (0, 1) for iy in (0, 1) for iz in (0, 1)])
    centre = (lo + hi) / 2
    tris = []
    for axis in range(3):
        for side in (0, 1):
            idx = [i for i in range(8) if (i >> (2 - axis)) & 1 == side]
            q = p[idx]
            c = q.mean(0)
            a, b = [k for k in range(3) if k != axis]
            order = np.argsort(np.arctan2(q[:, b] - c[b], q[:, a] - c[a]))  # a loop around the face
            loop = [idx[k] for k in order]
            for t in ((loop[0], loop[1], loop[2]), (loop[0], loop[2], loop[3])):
                n = np.cross(p[t[1]] - p[t[0]], p[t[2]] - p[t[0]])
                tris.append(t if n @ (c - centre) > 0 else (t[0], t[2], t[1]))
    return p, np.array(tris)


BOX_P, BOX_T = box_geometry()


def png(rgba8: np.ndarray) -> bytes:
    from PIL import Image

    arr = np.asarray(rgba8, np.uint8)
    buf = io.BytesIO()
    Image.fromarray(arr, "RGBA" if arr.shape[2] == 4 else "RGB").save(buf, format="PNG")
    return buf.getvalue()


CHECKER_RGBA = np.array([[[255, 0, 0, 255], [0, 255, 0, 40]],
                         [[0, 0, 255, 200], [255, 255, 255, 120]]], np.uint8)  # 2 x 2, row 0 = top


def hand_prim(g: Gltf, p, t=None, n=None, material: int | None = None, mode: int | None = None, **attrs) -> dict:
    """A primitive of float attributes (POSITION with min/max) and UNSIGNED_INT indices."""
    a = {"POSITION": g.accessor(p, "VEC3", minmax=True, target=ARRAY_BUFFER)}
    if n is not None:
        a["NORMAL"] = g.accessor(n, "VEC3", target=ARRAY_BUFFER)
    kinds = {"TANGENT": "VEC4", "TEXCOORD_0": "VEC2", "TEXCOORD_1": "VEC2"}
    for key, value in attrs.items():
        a[key] = g.accessor(value, kinds.get(key, "VEC3" if np.shape(value)[1] == 3 else "VEC4"), target=ARRAY_BUFFER)
    prim: dict = {"attributes": a}
    if t is not None:
        prim["indices"] = g.accessor(np.asarray(t).ravel().tolist(), "SCALAR", UNSIGNED_INT, target=ELEMENT_ARRAY_BUFFER)
    if material is not None:
        prim["material"] = material
    if mode is not None:
        prim["mode"] = mode
    return prim


def hand_single(folder: Path, name: str, prim_fn, materials=(), node=None, ext=(), required=(),
                kind: str = "glb") -> tuple[Gltf, Path]:
    """One primitive in one mesh under one node (node: extra node fields such as a matrix)."""
    g = Gltf()
    for m in materials:
        g.material(**m)
    for e in ext:
        g.extension(e, required=e in required)
    mesh = g.mesh([prim_fn(g)])
    g.scene([g.node(mesh=mesh, **(node or {}))])
    path = folder / f"{name}.{'glb' if kind == 'glb' else 'gltf'}"
    {"glb": g.write_glb, "gltf": g.write_gltf, "datauri": g.write_datauri}[kind](path)
    return g, path


# ---------------------------------------------------------------- pygltflib writer
def pyg_write(path: Path, meshes: list[list[dict]], materials=(), nodes=None, scenes=None, images=(),
              extensions_used=()) -> Path:
    """pygltflib GLTF2 -> .glb. meshes: [[primitive]] with numpy arrays under glTF attribute names,
    'indices', 'material', 'mode'; nodes: pygltflib.Node list (default one per mesh)."""
    import pygltflib as G

    blob = bytearray()
    views, accessors = [], []
    ctypes = {np.dtype("float32"): G.FLOAT, np.dtype("uint32"): G.UNSIGNED_INT, np.dtype("uint16"): G.UNSIGNED_SHORT,
              np.dtype("uint8"): G.UNSIGNED_BYTE}
    kinds = {1: G.SCALAR, 2: G.VEC2, 3: G.VEC3, 4: G.VEC4}

    def view(data: bytes, target=None) -> int:
        blob.extend(b"\0" * (-len(blob) % 4))
        views.append(G.BufferView(buffer=0, byteOffset=len(blob), byteLength=len(data), target=target))
        blob.extend(data)
        return len(views) - 1

    def accessor(arr: np.ndarray, target, minmax=False) -> int:
        arr = np.ascontiguousarray(arr)
        width = 1 if arr.ndim == 1 else arr.shape[1]
        acc = G.Accessor(bufferView=view(arr.tobytes(), target), componentType=ctypes[arr.dtype], count=len(arr),
                         type=kinds[width])
        if minmax:
            acc.min, acc.max = arr.min(0).tolist(), arr.max(0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    gmeshes = []
    for prims in meshes:
        out = []
        for p in prims:
            attrs = G.Attributes()
            for key, value in p.items():
                if key.isupper():
                    setattr(attrs, key, accessor(np.asarray(value, np.float32), G.ARRAY_BUFFER, key == "POSITION"))
            idx = None if p.get("indices") is None else accessor(np.asarray(p["indices"], np.uint32).ravel(),
                                                                   G.ELEMENT_ARRAY_BUFFER)
            out.append(G.Primitive(attributes=attrs, indices=idx, material=p.get("material"), mode=p.get("mode", 4)))
        gmeshes.append(G.Mesh(primitives=out))
    gimages = []
    for data in images:
        gimages.append(G.Image(bufferView=view(data), mimeType="image/png"))
    nodes = nodes if nodes is not None else [G.Node(mesh=i) for i in range(len(gmeshes))]
    gltf = G.GLTF2(asset=G.Asset(version="2.0", generator="pygltflib"), meshes=gmeshes, materials=list(materials),
                   nodes=nodes, scenes=scenes or [G.Scene(nodes=list(range(len(nodes))))], scene=0,
                   images=gimages, textures=[G.Texture(source=i) for i in range(len(gimages))],
                   accessors=accessors, bufferViews=views, buffers=[G.Buffer(byteLength=len(blob))],
                   extensionsUsed=list(extensions_used))
    gltf.set_binary_blob(bytes(blob))
    path.parent.mkdir(parents=True, exist_ok=True)
    gltf.save_binary(str(path))
    return path


def pyg_material(color=(1.0, 1.0, 1.0), metallic=None, roughness=None, name=None, **kw):
    import pygltflib as G

    pbr = G.PbrMetallicRoughness(baseColorFactor=[*color, 1.0])
    if metallic is not None:
        pbr.metallicFactor = metallic
    if roughness is not None:
        pbr.roughnessFactor = roughness
    return G.Material(name=name, pbrMetallicRoughness=pbr, **kw)


# ---------------------------------------------------------------- cases: materials
def materials_unnamed(folder: Path) -> Case:
    """Two unnamed materials on two primitives: found by index (the issue's first fault)."""
    m0, m1 = pyg_material((0.8, 0.2, 0.1), 0.0, 0.5), pyg_material((0.1, 0.3, 0.9), 0.0, 0.25)
    q2 = QUAD_P + [0, 1, 0]
    path = pyg_write(folder / "materials_unnamed.glb",
                     [[{"POSITION": QUAD_P, "NORMAL": QUAD_N, "indices": QUAD_T, "material": 1},
                       {"POSITION": q2, "NORMAL": QUAD_N, "indices": QUAD_T, "material": 0}]],
                     materials=[m0, m1])
    e = np.eye(4)
    return Case("materials_unnamed", "materials by index, unnamed", "pygltflib", path, [
        {**place(e, QUAD_T, QUAD_P, QUAD_N), "material": mat(base_color=(0.1, 0.3, 0.9), metallic=0.0, roughness=0.25,
                                                              index=1)},
        {**place(e, QUAD_T, q2, QUAD_N), "material": mat(base_color=(0.8, 0.2, 0.1), metallic=0.0, roughness=0.5,
                                                          index=0)},
    ])


def materials_duplicate_names(folder: Path) -> Case:
    """Three materials, two of them named 'wall': primitives use materials 2 and 0."""
    g = Gltf()
    g.material(name="wall", pbrMetallicRoughness={"baseColorFactor": [0.9, 0.1, 0.1, 1], "metallicFactor": 0})
    g.material(name="floor", pbrMetallicRoughness={"baseColorFactor": [0.5, 0.5, 0.5, 1]})
    g.material(name="wall", pbrMetallicRoughness={"baseColorFactor": [0.1, 0.9, 0.1, 1], "metallicFactor": 0.5})
    q2 = QUAD_P + [0, 0, -3]
    mesh = g.mesh([hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=2), hand_prim(g, q2, QUAD_T, QUAD_N, material=0)])
    g.scene([g.node(mesh=mesh)])
    path = g.write_glb(folder / "materials_duplicate_names.glb")
    e = np.eye(4)
    return Case("materials_duplicate_names", "materials by index, duplicate names", "hand", path, [
        {**place(e, QUAD_T, QUAD_P, QUAD_N), "material": mat(base_color=(0.1, 0.9, 0.1), metallic=0.5, index=2)},
        {**place(e, QUAD_T, q2, QUAD_N), "material": mat(base_color=(0.9, 0.1, 0.1), metallic=0.0, index=0)},
    ])


def material_defaults(folder: Path) -> Case:
    """An empty material {}: every factor takes the specification's default (metallic 1)."""
    _, path = hand_single(folder, "material_defaults", lambda g: hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0),
                          materials=[{}])
    return Case("material_defaults", "material factor defaults", "hand", path,
                [{**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N), "material": mat(index=0)}])


def no_material(folder: Path) -> Case:
    """A primitive without a material gets glTF's default material."""
    path = pyg_write(folder / "no_material.glb", [[{"POSITION": QUAD_P, "NORMAL": QUAD_N, "indices": QUAD_T}]])
    return Case("no_material", "primitive without material", "pygltflib", path,
                [{**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N), "material": mat(index=-1)}])


def material_factors(folder: Path) -> Case:
    """Explicit factors, emissive strength, KHR_materials_specular, BLEND, doubleSided."""
    m = {"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.25, 0.125, 0.4], "metallicFactor": 0.3,
                                  "roughnessFactor": 0.7},
         "emissiveFactor": [1.0, 0.5, 0.25], "alphaMode": "BLEND", "doubleSided": True,
         "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 4.0},
                        "KHR_materials_specular": {"specularFactor": 0.25}}}
    _, path = hand_single(folder, "material_factors", lambda g: hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0),
                          materials=[m], ext=["KHR_materials_emissive_strength", "KHR_materials_specular"])
    return Case("material_factors", "factors, emissive strength, specular, BLEND, doubleSided", "hand", path, [
        {**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N),
         "material": mat(base_color=(0.5, 0.25, 0.125), alpha=0.4, metallic=0.3, roughness=0.7, emission=(4.0, 2.0, 1.0),
                         specular=0.25, alpha_mode="BLEND", double_sided=True, index=0)}])


def alpha_mask_texture(folder: Path) -> Case:
    """MASK + alphaCutoff + an RGBA base colour texture in the .glb's buffer: the alpha channel
    becomes alpha_texture (linear, row 0 at v = 0), the colour is sRGB-decoded."""
    tex = CHECKER_RGBA

    def prim(g):
        g.texture_png(png(tex))
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV)

    m = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0},
         "alphaMode": "MASK", "alphaCutoff": 0.3}
    _, path = hand_single(folder, "alpha_mask_texture", prim, materials=[m])
    rows = image_rows_v_up(tex)
    return Case("alpha_mask_texture", "alphaMode MASK, alphaCutoff, alpha texture", "hand", path, [
        {**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(QUAD_UV)),
         "material": mat(metallic=0.0, alpha_mode="MASK", alpha_cutoff=0.3, index=0,
                         alpha_texture=rows[..., 3] / 255.0, base_color_texture=srgb_decode(rows[..., :3] / 255.0))}])


def normal_texture_scale(folder: Path) -> Case:
    """normalTexture.scale -> Material.normal_scale; the map is linear data, row 0 at v = 0."""
    tex = np.array([[[128, 128, 255, 255], [200, 128, 230, 255]], [[128, 60, 240, 255], [90, 170, 220, 255]]], np.uint8)

    def prim(g):
        g.texture_png(png(tex))
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV,
                         TANGENT=np.tile([1.0, 0.0, 0.0, 1.0], (4, 1)))

    m = {"pbrMetallicRoughness": {"metallicFactor": 0}, "normalTexture": {"index": 0, "scale": 0.6}}
    _, path = hand_single(folder, "normal_texture_scale", prim, materials=[m])
    return Case("normal_texture_scale", "normalTexture.scale", "hand", path, [
        {**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(QUAD_UV)),
         "material": mat(metallic=0.0, normal_scale=0.6, index=0, normal_texture=image_rows_v_up(tex)[..., :3] / 255.0)}])


# ---------------------------------------------------------------- cases: normals and tangents
def flat_box_indexed(folder: Path) -> Case:
    """A box of 8 shared corners without NORMAL: flat normals, the vertices split."""
    _, path = hand_single(folder, "flat_box_indexed", lambda g: hand_prim(g, BOX_P, BOX_T, material=0),
                          materials=[lambert((0.6, 0.6, 0.6))], ext=["KHR_materials_specular"])
    return Case("flat_box_indexed", "no NORMAL: flat normals", "hand", path,
                [{**place(np.eye(4), BOX_T, BOX_P), "material": mat(base_color=(0.6,) * 3, metallic=0.0, specular=0.0)}])


def flat_box_trimesh(folder: Path) -> Case:
    """The issue's first scene: a box exported by trimesh without normals, unnamed material."""
    import trimesh

    tm = trimesh.Trimesh(vertices=BOX_P, faces=BOX_T, process=False)
    tm.visual = trimesh.visual.TextureVisuals(material=trimesh.visual.material.PBRMaterial(
        baseColorFactor=[204, 51, 51, 255], metallicFactor=0.0, roughnessFactor=1.0))
    scene = trimesh.Scene()
    scene.add_geometry(tm, node_name="box", geom_name="box")
    data = trimesh.exchange.gltf.export_glb(scene, include_normals=False)
    path = folder / "flat_box_trimesh.glb"
    path.write_bytes(data)
    doc = json.loads(data[20 : 20 + int.from_bytes(data[12:16], "little")])
    assert all("NORMAL" not in p["attributes"] for m in doc["meshes"] for p in m["primitives"]), "the writer wrote normals"
    return Case("flat_box_trimesh", "no NORMAL: flat normals", "trimesh", path,
                [{**place(np.eye(4), BOX_T, BOX_P), "material": mat(base_color=(0.8, 0.2, 0.2), metallic=0.0)}])


def normals_kept(folder: Path) -> Case:
    """Written (smooth, non-face) normals are used as written, unit length."""
    p = np.array([(-1, 0, 1), (1, 0, 1), (1, 0.5, -1), (-1, 0.5, -1)], float)
    n = unit(np.array([(-0.3, 1, 0.2), (0.3, 1, 0.2), (0.3, 1, 0.5), (-0.3, 1, 0.5)]))
    path = pyg_write(folder / "normals_kept.glb", [[{"POSITION": p, "NORMAL": n, "indices": QUAD_T}]])
    return Case("normals_kept", "NORMAL used as written", "pygltflib", path, [place(np.eye(4), QUAD_T, p, n)])


def tangents_rotated(folder: Path) -> Case:
    """TANGENT under a rotating node: world-space tangents, w kept."""
    r = axis_angle((0, 1, 0), math.pi / 2)
    tan = np.array([(1, 0, 0, 1), (1, 0, 0, 1), (1, 0, 0, -1), (1, 0, 0, -1)], float)
    _, path = hand_single(folder, "tangents_rotated",
                          lambda g: hand_prim(g, QUAD_P, QUAD_T, QUAD_N, TANGENT=tan, TEXCOORD_0=QUAD_UV),
                          node={"rotation": r})
    m = trs(r=r)
    return Case("tangents_rotated", "TANGENT", "hand", path,
                [place(m, QUAD_T, QUAD_P, QUAD_N, tangents=world_tangents(m, tan))])


def tangents_mirrored(folder: Path) -> Case:
    """TANGENT under a mirroring node: xyz mirrored, w negated, winding flipped."""
    tan = np.tile([1.0, 0.0, 0.0, 1.0], (4, 1))
    _, path = hand_single(folder, "tangents_mirrored",
                          lambda g: hand_prim(g, QUAD_P, QUAD_T, QUAD_N, TANGENT=tan, TEXCOORD_0=QUAD_UV),
                          node={"scale": [-1, 1, 1]})
    m = trs(s=(-1, 1, 1))
    return Case("tangents_mirrored", "TANGENT", "hand", path,
                [place(m, QUAD_T, QUAD_P, QUAD_N, tangents=world_tangents(m, tan))])


def tangent_without_normal(folder: Path) -> Case:
    """TANGENT without NORMAL: tangents are ignored, normals flat."""
    tan = np.tile([1.0, 0.0, 0.0, 1.0], (len(BOX_P), 1))
    _, path = hand_single(folder, "tangent_without_normal", lambda g: hand_prim(g, BOX_P, BOX_T, TANGENT=tan))
    return Case("tangent_without_normal", "TANGENT ignored without NORMAL", "hand", path,
                [{**place(np.eye(4), BOX_T, BOX_P), "tangents": None}])


def no_tangent(folder: Path) -> Case:
    """No TANGENT: Mesh.tangents is None (the loader computes none itself)."""
    _, path = hand_single(folder, "no_tangent", lambda g: hand_prim(g, QUAD_P, QUAD_T, QUAD_N, TEXCOORD_0=QUAD_UV))
    return Case("no_tangent", "TANGENT", "hand", path,
                [{**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(QUAD_UV)), "tangents": None, "uv1": None,
                  "colors": None}])


# ---------------------------------------------------------------- cases: nodes
WEDGE_P = np.array([(0, 0, 0), (2, 0, 0), (0, 1, 0), (0, 0, -1)], float)  # a corner tetrahedron, no symmetry


def outward(p: np.ndarray, tris) -> np.ndarray:
    """Triangles of a convex solid, each ordered counter-clockwise seen from outside."""
    c = p.mean(0)
    out = []
    for t in tris:
        n = np.cross(p[t[1]] - p[t[0]], p[t[2]] - p[t[0]])
        out.append(t if n @ (p[list(t)].mean(0) - c) > 0 else (t[0], t[2], t[1]))
    return np.array(out)


WEDGE_T = outward(WEDGE_P, [(0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3)])
WEDGE_N = unit(WEDGE_P - WEDGE_P.mean(0))  # radial "smooth" normals: each face's corners lean outward


def node_matrix(folder: Path) -> Case:
    """node.matrix (column-major): rotation 30 deg about z, scale 2, translation (1, 2, 3)."""
    m = trs(t=(1, 2, 3), r=axis_angle((0, 0, 1), math.radians(30)), s=(2, 2, 2))
    _, path = hand_single(folder, "node_matrix", lambda g: hand_prim(g, WEDGE_P, WEDGE_T), node={"matrix": column_major(m)})
    return Case("node_matrix", "node matrix", "hand", path, [place(m, WEDGE_T, WEDGE_P)])


def node_trs_chain(folder: Path) -> Case:
    """A parent chain of TRS nodes: world = parent x child x grandchild."""
    import pygltflib as G

    a = dict(t=(0, 1, 0), r=axis_angle((0, 1, 0), 0.7))
    b = dict(t=(2, 0, 0), s=(1, 2, 1))
    c = dict(t=(0, 0, -1), r=axis_angle((1, 0, 0), -0.4))
    nodes = [G.Node(translation=list(a["t"]), rotation=a["r"], children=[1]),
             G.Node(translation=list(b["t"]), scale=list(b["s"]), children=[2]),
             G.Node(translation=list(c["t"]), rotation=c["r"], mesh=0)]
    n = WEDGE_N
    path = pyg_write(folder / "node_trs_chain.glb", [[{"POSITION": WEDGE_P, "NORMAL": n, "indices": WEDGE_T}]],
                     nodes=nodes, scenes=[G.Scene(nodes=[0])])
    m = trs(**a) @ trs(**b) @ trs(**c)
    return Case("node_trs_chain", "node TRS, parent chains", "pygltflib", path, [place(m, WEDGE_T, WEDGE_P, n)])


def node_nonuniform_scale(folder: Path) -> Case:
    """Non-uniform scale (3, 1, 0.5) on a sloped quad: normals through the inverse transpose."""
    p = np.array([(-1, 0, 1), (1, 0, 1), (1, 1, -1), (-1, 1, -1)], float)
    n = np.tile(unit(np.array([0.0, 2.0, 1.0])), (4, 1))  # the slope's normal
    _, path = hand_single(folder, "node_nonuniform_scale", lambda g: hand_prim(g, p, QUAD_T, n),
                          node={"scale": [3, 1, 0.5]})
    return Case("node_nonuniform_scale", "non-uniform scale", "hand", path, [place(trs(s=(3, 1, 0.5)), QUAD_T, p, n)])


def node_negative_scale(folder: Path) -> Case:
    """Scale (-1, 1, 1): the winding flips so the front stays counter-clockwise; normals mirrored."""
    n = WEDGE_N
    _, path = hand_single(folder, "node_negative_scale", lambda g: hand_prim(g, WEDGE_P, WEDGE_T, n),
                          node={"scale": [-1, 1, 1], "translation": [0.5, 0, 0]})
    return Case("node_negative_scale", "negative scale", "hand", path,
                [place(trs(t=(0.5, 0, 0), s=(-1, 1, 1)), WEDGE_T, WEDGE_P, n)])


def node_double_mirror(folder: Path) -> Case:
    """Parent scale (-1, 1, 1), child scale (1, -1, 1): det > 0, no flip; no NORMAL (flat)."""
    g = Gltf()
    mesh = g.mesh([hand_prim(g, WEDGE_P, WEDGE_T)])
    child = g.node(mesh=mesh, scale=[1, -1, 1])
    g.scene([g.node(scale=[-1, 1, 1], children=[child])])
    path = g.write_glb(folder / "node_double_mirror.glb")
    return Case("node_double_mirror", "negative scale", "hand", path,
                [place(trs(s=(-1, 1, 1)) @ trs(s=(1, -1, 1)), WEDGE_T, WEDGE_P)])


def default_scene(folder: Path) -> Case:
    """Two scenes and "scene": 1: only scene 1's nodes (and no orphan node) are loaded."""
    g = Gltf()
    quad = g.mesh([hand_prim(g, QUAD_P, QUAD_T, QUAD_N)])
    box = g.mesh([hand_prim(g, BOX_P, BOX_T)])
    a = g.node(mesh=quad)
    b = g.node(mesh=box, translation=[0, 0, -4])
    g.node(mesh=quad, translation=[9, 9, 9])  # in no scene
    g.scene([a], default=False)
    g.scene([b], default=True)
    path = g.write_glb(folder / "default_scene.glb")
    return Case("default_scene", "the default scene", "hand", path, [place(trs(t=(0, 0, -4)), BOX_T, BOX_P)])


def instancing(folder: Path) -> Case:
    """One mesh placed by three nodes: three Meshes."""
    import pygltflib as G

    spots = [(0, 0, 0), (3, 0, 0), (0, 0, -3)]
    nodes = [G.Node(mesh=0, translation=list(map(float, t))) for t in spots]
    path = pyg_write(folder / "instancing.glb", [[{"POSITION": QUAD_P, "NORMAL": QUAD_N, "indices": QUAD_T,
                                                   "material": 0}]],
                     materials=[pyg_material((0.3, 0.6, 0.9), 0.0)], nodes=nodes)
    return Case("instancing", "one mesh, several nodes", "pygltflib", path,
                [{**place(trs(t=t), QUAD_T, QUAD_P, QUAD_N), "material": mat(base_color=(0.3, 0.6, 0.9), metallic=0.0,
                                                                              index=0)} for t in spots])


def instancing_trimesh(folder: Path) -> Case:
    """trimesh's exporter: one geometry under two nodes (one rotated), without normals."""
    import trimesh

    tm = trimesh.Trimesh(vertices=WEDGE_P, faces=WEDGE_T, process=False)
    scene = trimesh.Scene()
    m1 = trs(t=(-2, 0, 0))
    m2 = trs(t=(2, 0, 1), r=axis_angle((0, 1, 0), 1.0))
    scene.add_geometry(tm, geom_name="wedge", node_name="a", transform=m1)
    scene.add_geometry(tm, geom_name="wedge", node_name="b", transform=m2)
    path = folder / "instancing_trimesh.glb"
    path.write_bytes(trimesh.exchange.gltf.export_glb(scene, include_normals=False))
    return Case("instancing_trimesh", "one mesh, several nodes", "trimesh", path,
                [place(m1, WEDGE_T, WEDGE_P), place(m2, WEDGE_T, WEDGE_P)])


# ---------------------------------------------------------------- cases: primitives and accessors
def non_indexed(folder: Path) -> Case:
    """mode 4 without indices: every 3 vertices are a triangle."""
    p = QUAD_P[QUAD_T.ravel()]
    path = pyg_write(folder / "non_indexed.glb", [[{"POSITION": p, "NORMAL": np.tile([0, 1, 0], (6, 1))}]])
    return Case("non_indexed", "non-indexed primitive", "pygltflib", path, [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N)])


def triangle_strip(folder: Path) -> Case:
    """mode 5, indexed, 6 vertices zig-zagging along x, no NORMAL: 4 triangles facing +y."""
    p = np.array([(x, 0.0, i % 2 - 1) for i, x in enumerate([0, 0, 1, 1, 2, 2])], float)
    order = [0, 1, 2, 3, 4, 5]
    _, path = hand_single(folder, "triangle_strip", lambda g: hand_prim(g, p, order, mode=5))
    tri = strip(6)
    expected = place(np.eye(4), tri, p)
    assert np.all(expected["normals"][..., 1] > 0.99), "the description's strip must face +y"
    return Case("triangle_strip", "triangle strips", "hand", path, [expected])


def triangle_fan(folder: Path) -> Case:
    """mode 6, non-indexed: a hexagon fanned from its centre, with NORMAL."""
    ang = np.linspace(0, 2 * math.pi, 7)
    rim = np.stack([np.cos(ang), np.zeros(7), -np.sin(ang)], 1)  # counter-clockwise seen from +y
    p = np.concatenate([[[0.0, 0.0, 0.0]], rim])  # centre, then 7 rim points (the last closes the loop)
    n = np.tile([0.0, 1.0, 0.0], (len(p), 1))
    _, path = hand_single(folder, "triangle_fan", lambda g: hand_prim(g, p, None, n, mode=6))
    tri = fan(len(p))
    expected = place(np.eye(4), tri, p, n)
    assert np.all(np.cross(expected["positions"][:, 1] - expected["positions"][:, 0],
                           expected["positions"][:, 2] - expected["positions"][:, 0])[:, 1] > 0)
    return Case("triangle_fan", "triangle fans", "hand", path, [expected])


def points_lines_skipped(folder: Path) -> Case:
    """Modes 0-3 beside one triangle primitive: only the triangles load, one warning line."""
    g = Gltf()
    prims = [hand_prim(g, QUAD_P, [0, 1, 2, 3], mode=k) for k in (0, 1, 2, 3)]
    prims.append(hand_prim(g, QUAD_P, QUAD_T, QUAD_N))
    g.scene([g.node(mesh=g.mesh(prims))])
    path = g.write_glb(folder / "points_lines_skipped.glb")
    return Case("points_lines_skipped", "points and lines skipped", "hand", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N)], warning="")


def sparse_accessor(folder: Path) -> Case:
    """Sparse POSITION (a base bufferView, 2 vertices substituted) and sparse TEXCOORD_0 without
    a bufferView (zeros, 2 vertices substituted)."""
    g = Gltf()
    base = QUAD_P * 0.5
    moved = {1: (1.0, 0.0, 1.0), 3: (-1.0, 0.0, -1.0)}
    pos = base.copy()
    for i, v in moved.items():
        pos[i] = v
    sp_idx = g.raw_view(pack(list(moved), UNSIGNED_SHORT))
    sp_val = g.raw_view(pack([c for v in moved.values() for c in v], FLOAT))
    acc_pos = g.add_accessor({"bufferView": g.raw_view(pack(base.ravel(), FLOAT)), "componentType": FLOAT, "count": 4,
                              "type": "VEC3", "min": pos.min(0).tolist(), "max": pos.max(0).tolist(),
                              "sparse": {"count": 2, "indices": {"bufferView": sp_idx, "componentType": UNSIGNED_SHORT},
                                         "values": {"bufferView": sp_val}}})
    uv = np.zeros((4, 2))
    uv[0], uv[2] = (0.25, 0.75), (0.5, 0.125)
    uv_idx = g.raw_view(pack([0, 2], UNSIGNED_BYTE))
    uv_val = g.raw_view(pack([0.25, 0.75, 0.5, 0.125], FLOAT))
    acc_uv = g.add_accessor({"componentType": FLOAT, "count": 4, "type": "VEC2",
                             "sparse": {"count": 2, "indices": {"bufferView": uv_idx, "componentType": UNSIGNED_BYTE},
                                        "values": {"bufferView": uv_val}}})
    nrm = g.accessor(QUAD_N, "VEC3")
    idx = g.accessor(QUAD_T.ravel().tolist(), "SCALAR", UNSIGNED_SHORT)
    g.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})
    g.texture_png(png(CHECKER_RGBA))
    mesh = g.mesh([{"attributes": {"POSITION": acc_pos, "NORMAL": nrm, "TEXCOORD_0": acc_uv}, "indices": idx,
                    "material": 0}])
    g.scene([g.node(mesh=mesh)])
    path = g.write_glb(folder / "sparse_accessor.glb")
    return Case("sparse_accessor", "sparse accessors", "hand", path,
                [place(np.eye(4), QUAD_T, pos, QUAD_N, uv0=v_up(uv))])


def byte_stride_interleaved(folder: Path) -> Case:
    """POSITION, NORMAL, TEXCOORD_0 interleaved in one bufferView (byteStride 36, 4 bytes of
    padding per vertex), UNSIGNED_BYTE indices."""
    g = Gltf()
    p = QUAD_P + [0, 0.25, 0]
    n = unit(np.array([(0, 1, 0.1), (0.1, 1, 0), (0, 1, -0.1), (-0.1, 1, 0)]))
    uv = QUAD_UV * 0.5 + 0.25
    data = b"".join(pack([*p[i], *n[i], *uv[i], 0.0], FLOAT) for i in range(4))
    view = g.raw_view(data, stride=36, target=ARRAY_BUFFER)
    a = {"POSITION": g.add_accessor({"bufferView": view, "byteOffset": 0, "componentType": FLOAT, "count": 4,
                                     "type": "VEC3", "min": p.min(0).tolist(), "max": p.max(0).tolist()}),
         "NORMAL": g.add_accessor({"bufferView": view, "byteOffset": 12, "componentType": FLOAT, "count": 4,
                                   "type": "VEC3"}),
         "TEXCOORD_0": g.add_accessor({"bufferView": view, "byteOffset": 24, "componentType": FLOAT, "count": 4,
                                       "type": "VEC2"})}
    idx = g.accessor(QUAD_T.ravel().tolist(), "SCALAR", UNSIGNED_BYTE)
    g.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})
    g.texture_png(png(CHECKER_RGBA))
    g.scene([g.node(mesh=g.mesh([{"attributes": a, "indices": idx, "material": 0}]))])
    path = g.write_glb(folder / "byte_stride_interleaved.glb")
    return Case("byte_stride_interleaved", "byteStride", "hand", path,
                [place(np.eye(4), QUAD_T, p, n, uv0=v_up(uv))])


def quantized(folder: Path) -> Case:
    """KHR_mesh_quantization (required): POSITION as SHORT (not normalized) under a node scale of
    1/100, NORMAL as BYTE normalized, TEXCOORD_0 as UNSIGNED_SHORT normalized; each VEC3 padded
    to a 4-byte stride as glTF's alignment rule asks."""
    g = Gltf()
    g.extension("KHR_mesh_quantization", required=True)
    pq = np.array([(-100, 0, 100), (100, 0, 100), (100, 50, -100), (-100, 50, -100)])
    nq = np.array([(0, 114, 57), (10, 114, 57), (0, 127, -128), (-5, 114, 57)])  # -128 decodes to -1 (clamped)
    tq = np.array([(0, 65535), (65535, 65535), (65535, 0), (13107, 26214)])
    pos = g.raw_view(b"".join(pack([*v, 0], SHORT) for v in pq), stride=8, target=ARRAY_BUFFER)
    nrm = g.raw_view(b"".join(pack([*v, 0], BYTE) for v in nq), stride=4, target=ARRAY_BUFFER)
    tex = g.raw_view(pack(tq.ravel(), UNSIGNED_SHORT), target=ARRAY_BUFFER)
    a = {"POSITION": g.add_accessor({"bufferView": pos, "componentType": SHORT, "count": 4, "type": "VEC3",
                                     "min": pq.min(0).tolist(), "max": pq.max(0).tolist()}),
         "NORMAL": g.add_accessor({"bufferView": nrm, "componentType": BYTE, "normalized": True, "count": 4,
                                   "type": "VEC3"}),
         "TEXCOORD_0": g.add_accessor({"bufferView": tex, "componentType": UNSIGNED_SHORT, "normalized": True, "count": 4,
                                       "type": "VEC2"})}
    idx = g.accessor(QUAD_T.ravel().tolist(), "SCALAR", UNSIGNED_SHORT)
    g.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})
    g.texture_png(png(CHECKER_RGBA))
    g.scene([g.node(mesh=g.mesh([{"attributes": a, "indices": idx, "material": 0}]), scale=[0.01, 0.01, 0.01])])
    path = g.write_glb(folder / "quantized.glb")
    m = trs(s=(0.01, 0.01, 0.01))
    return Case("quantized", "KHR_mesh_quantization", "hand", path,
                [place(m, QUAD_T, pq.astype(float), snorm(nq, 8), uv0=v_up(unorm(tq, 16)))])


# ---------------------------------------------------------------- cases: textures and colour
def texcoord_set(folder: Path) -> Case:
    """baseColorTexture.texCoord = 1: uv0 is TEXCOORD_1's set; uv1 is TEXCOORD_1 too."""
    import pygltflib as G

    uv0 = QUAD_UV
    uv1 = QUAD_UV * 0.5 + [0.5, 0.0]
    m = pyg_material(metallic=0.0)
    m.pbrMetallicRoughness.baseColorTexture = G.TextureInfo(index=0, texCoord=1)
    path = pyg_write(folder / "texcoord_set.glb",
                     [[{"POSITION": QUAD_P, "NORMAL": QUAD_N, "TEXCOORD_0": uv0, "TEXCOORD_1": uv1, "indices": QUAD_T,
                        "material": 0}]], materials=[m], images=[png(CHECKER_RGBA)])
    return Case("texcoord_set", "texCoord set of a texture", "pygltflib", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(uv1), uv1=v_up(uv1))])


TT = {"offset": [0.25, 0.5], "rotation": 0.5, "scale": [2.0, 0.5]}


def texture_transform_case(folder: Path) -> Case:
    """KHR_texture_transform (offset, rotation, scale) on the base colour texture, required."""
    m = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": TT}},
                                  "metallicFactor": 0}}

    def prim(g):
        g.texture_png(png(CHECKER_RGBA))
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV)

    _, path = hand_single(folder, "texture_transform", prim, materials=[m], ext=["KHR_texture_transform"],
                          required=["KHR_texture_transform"])
    return Case("texture_transform", "KHR_texture_transform", "hand", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(texture_transform(QUAD_UV, **TT)))])


def texture_transform_texcoord(folder: Path) -> Case:
    """KHR_texture_transform.texCoord = 1 overrides textureInfo.texCoord = 0."""
    t = {"texCoord": 1, "rotation": -math.pi / 2}
    m = {"pbrMetallicRoughness": {"baseColorTexture": {"index": 0, "texCoord": 0,
                                                       "extensions": {"KHR_texture_transform": t}}}}
    uv1 = np.array([(0.1, 0.2), (0.9, 0.2), (0.9, 0.7), (0.1, 0.7)])

    def prim(g):
        g.texture_png(png(CHECKER_RGBA))
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV, TEXCOORD_1=uv1)

    _, path = hand_single(folder, "texture_transform_texcoord", prim, materials=[m], ext=["KHR_texture_transform"])
    return Case("texture_transform_texcoord", "KHR_texture_transform", "hand", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(texture_transform(uv1, rotation=-math.pi / 2)),
                       uv1=v_up(uv1))])


COLORS_RGB = np.array([(1.0, 0.2, 0.1), (0.1, 1.0, 0.2), (0.2, 0.1, 1.0), (0.5, 0.5, 0.5)])


def color0_vec3_float(folder: Path) -> Case:
    """COLOR_0 float VEC3: RGBA with alpha 1."""
    path = pyg_write(folder / "color0_vec3_float.glb",
                     [[{"POSITION": QUAD_P, "NORMAL": QUAD_N, "COLOR_0": COLORS_RGB, "indices": QUAD_T}]])
    rgba = np.concatenate([COLORS_RGB, np.ones((4, 1))], 1)
    return Case("color0_vec3_float", "COLOR_0", "pygltflib", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, colors=rgba)])


def color0_vec4_ubyte(folder: Path) -> Case:
    """COLOR_0 normalized UNSIGNED_BYTE VEC4: c / 255 (glTF vertex colours are linear)."""
    c8 = np.array([(255, 51, 0, 255), (0, 255, 102, 128), (10, 20, 255, 0), (128, 128, 128, 64)])

    def prim(g):
        p = hand_prim(g, QUAD_P, QUAD_T, QUAD_N)
        p["attributes"]["COLOR_0"] = g.add_accessor({"bufferView": g.raw_view(pack(c8.ravel(), UNSIGNED_BYTE)),
                                                     "componentType": UNSIGNED_BYTE, "normalized": True, "count": 4,
                                                     "type": "VEC4"})
        return p

    _, path = hand_single(folder, "color0_vec4_ubyte", prim)
    return Case("color0_vec4_ubyte", "COLOR_0", "hand", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, colors=unorm(c8, 8))])


def color0_vec4_ushort(folder: Path) -> Case:
    """COLOR_0 normalized UNSIGNED_SHORT VEC4, in a .gltf with an external .bin: c / 65535."""
    c16 = np.array([(65535, 13107, 0, 65535), (0, 65535, 26214, 32768), (1000, 2000, 65535, 0), (30000, 30000, 30000, 5)])

    def prim(g):
        p = hand_prim(g, QUAD_P, QUAD_T, QUAD_N)
        p["attributes"]["COLOR_0"] = g.add_accessor({"bufferView": g.raw_view(pack(c16.ravel(), UNSIGNED_SHORT)),
                                                     "componentType": UNSIGNED_SHORT, "normalized": True, "count": 4,
                                                     "type": "VEC4"})
        return p

    _, path = hand_single(folder, "color0_vec4_ushort", prim, kind="gltf")
    return Case("color0_vec4_ushort", "COLOR_0", "hand", path,
                [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, colors=unorm(c16, 16))])


# ---------------------------------------------------------------- cases: lights
def lights_punctual(folder: Path) -> Case:
    """KHR_lights_punctual: a point light and a spot light on nodes (the spot rotated, it points
    along the node's -Z)."""
    g = Gltf()
    g.extension("KHR_lights_punctual")
    g.doc["extensions"] = {"KHR_lights_punctual": {"lights": [
        {"type": "point", "color": [1.0, 0.5, 0.25], "intensity": 8.0},
        {"type": "spot", "intensity": 3.0, "range": 20.0, "spot": {"innerConeAngle": 0.2, "outerConeAngle": 0.6}}]}}
    mesh = g.mesh([hand_prim(g, QUAD_P, QUAD_T, QUAD_N)])
    r = axis_angle((1, 0, 0), -math.pi / 2)  # -Z turned to -Y: the spot points down
    parent_t = (0.0, 1.0, 0.0)
    spot = g.node(translation=[0, 2, 0], rotation=r, extensions={"KHR_lights_punctual": {"light": 1}})
    g.scene([g.node(mesh=mesh), g.node(translation=[1, 2, 3], extensions={"KHR_lights_punctual": {"light": 0}}),
             g.node(translation=list(parent_t), children=[spot])])
    path = g.write_glb(folder / "lights_punctual.glb")
    d = (trs(t=parent_t) @ trs(t=(0, 2, 0), r=r))[:3, :3] @ [0, 0, -1]
    return Case("lights_punctual", "KHR_lights_punctual", "hand", path, [place(np.eye(4), QUAD_T, QUAD_P, QUAD_N)],
                lights=[{"kind": "point", "position": (1, 2, 3), "intensity": (8.0, 4.0, 2.0)},
                        {"kind": "spot", "position": (0, 3, 0), "direction": unit(d), "intensity": (3.0, 3.0, 3.0),
                         "range": 20.0, "inner_cone": 0.2, "outer_cone": 0.6}])


# ---------------------------------------------------------------- cases: files
def file_gltf_external(folder: Path) -> Case:
    """.gltf + external .bin + an external PNG image: the texture is read (sRGB-decoded)."""
    tex = np.array([[[255, 128, 0], [0, 64, 255]], [[30, 200, 90], [255, 255, 255]]], np.uint8)

    def prim(g):
        g.texture_png(png(tex), where="file", name="albedo.png")
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV)

    _, path = hand_single(folder / "external", "file_gltf_external", prim,
                          materials=[{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}}}], kind="gltf")
    return Case("file_gltf_external", ".gltf + .bin + image files", "hand", path,
                [{**place(np.eye(4), QUAD_T, QUAD_P, QUAD_N, uv0=v_up(QUAD_UV)),
                  "material": mat(index=0, base_color_texture=srgb_decode(image_rows_v_up(tex) / 255.0))}])


def file_datauri(folder: Path) -> Case:
    """.gltf with the buffer and the image as data URIs."""
    tex = np.array([[[10, 20, 30, 255], [200, 100, 50, 255]], [[0, 0, 0, 255], [255, 255, 255, 255]]], np.uint8)

    def prim(g):
        g.texture_png(png(tex), where="datauri")
        return hand_prim(g, WEDGE_P, WEDGE_T, material=0, TEXCOORD_0=np.array([(0, 0), (1, 0), (0, 1), (1, 1)], float))

    _, path = hand_single(folder, "file_datauri", prim, materials=[{"pbrMetallicRoughness": {"baseColorTexture":
                                                                                           {"index": 0}}}],
                          kind="datauri")
    return Case("file_datauri", ".gltf with data URIs", "hand", path,
                [{**place(np.eye(4), WEDGE_T, WEDGE_P, uv0=v_up([(0, 0), (1, 0), (0, 1), (1, 1)])),
                  "material": mat(index=0, base_color_texture=srgb_decode(image_rows_v_up(tex)[..., :3] / 255.0))}])


CASES: dict[str, Callable[[Path], Case]] = {f.__name__.removesuffix("_case"): f for f in [
    materials_unnamed, materials_duplicate_names, material_defaults, no_material, material_factors,
    alpha_mask_texture, normal_texture_scale,
    flat_box_indexed, flat_box_trimesh, normals_kept, tangents_rotated, tangents_mirrored, tangent_without_normal,
    no_tangent,
    node_matrix, node_trs_chain, node_nonuniform_scale, node_negative_scale, node_double_mirror, default_scene,
    instancing, instancing_trimesh,
    non_indexed, triangle_strip, triangle_fan, points_lines_skipped, sparse_accessor, byte_stride_interleaved, quantized,
    texcoord_set, texture_transform_case, texture_transform_texcoord, color0_vec3_float, color0_vec4_ubyte,
    color0_vec4_ushort,
    lights_punctual, file_gltf_external, file_datauri,
]}
