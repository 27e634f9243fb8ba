"""glTF assembly: Material (the glTF PBR subset the scenes use), SceneData (a scene's meshes,
materials and texture sets) and build_gltf, which lays them out as glTF JSON and one binary
buffer (accessors, buffer views, embedded PNG images stored once each, materials, one node per
mesh)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .mesh import Mesh


@dataclass
class Material:
    name: str
    base_color: tuple = (0.8, 0.8, 0.8)
    roughness: float = 0.9
    texture: str | None = None  # TextureSet name (albedo + normal)
    emissive: tuple | None = None  # linear radiance (W/m^2/sr); normalised on write
    normal_scale: float = 1.0
    specular: float = 1.0  # KHR_materials_specular specularFactor; written only when not 1


@dataclass
class SceneData:
    name: str
    meshes: list = field(default_factory=list)
    materials: dict = field(default_factory=dict)
    textures: dict = field(default_factory=dict)

    def add(self, mesh: Mesh):
        assert mesh.material in self.materials, mesh.material
        assert all(m.name != mesh.name for m in self.meshes), mesh.name
        self.meshes.append(mesh)


def _r(x, nd=6):
    return [round(float(v), nd) for v in x]


def build_gltf(scene: SceneData):
    blob = bytearray()
    views, accessors = [], []

    def add_view(data: bytes, target=None):
        while len(blob) % 4:
            blob.append(0)
        v = {"buffer": 0, "byteOffset": len(blob), "byteLength": len(data)}
        if target is not None:
            v["target"] = target
        blob.extend(data)
        views.append(v)
        return len(views) - 1

    def add_accessor(arr, ctype, typ, target, minmax=False):
        arr = np.ascontiguousarray(arr)
        view = add_view(arr.tobytes(), target)
        acc = {"bufferView": view, "componentType": ctype, "count": int(arr.shape[0]), "type": typ}
        if minmax:
            acc["min"] = _r(arr.min(axis=0))
            acc["max"] = _r(arr.max(axis=0))
        accessors.append(acc)
        return len(accessors) - 1

    # textures (albedo, normal, roughness per texture set), only those used; identical PNGs
    # (the varnished planks' albedo is the planks') are stored once
    used_tex = [n for n in dict.fromkeys(m.texture for m in scene.materials.values()) if n]
    images, textures, tex_index, image_of_png = [], [], {}, {}
    for tname in used_tex:
        ts = scene.textures[tname]
        for kind, png in ts.pngs().items():
            if png not in image_of_png:
                view = add_view(png)
                images.append({"name": f"{tname}_{kind}", "mimeType": "image/png", "bufferView": view})
                image_of_png[png] = len(images) - 1
            textures.append({"name": f"{tname}_{kind}", "sampler": 0, "source": image_of_png[png]})
            tex_index[(tname, kind)] = len(textures) - 1

    mat_list = [m for m in scene.materials.values() if any(x.material == m.name for x in scene.meshes)]
    mat_index = {m.name: i for i, m in enumerate(mat_list)}
    materials = []
    for m in mat_list:
        assert 0.2 <= m.roughness <= 1.0
        pbr = {
            "baseColorFactor": [float(c) for c in m.base_color] + [1.0],  # exact: cornell_box() has 7 digits
            "metallicFactor": 0.0,
            "roughnessFactor": float(m.roughness),
        }
        g = {"name": m.name, "pbrMetallicRoughness": pbr, "doubleSided": False}
        if m.texture:
            if (m.texture, "albedo") in tex_index:
                pbr["baseColorTexture"] = {"index": tex_index[(m.texture, "albedo")], "texCoord": 0}
            if (m.texture, "roughness") in tex_index:
                assert m.roughness == 1.0, f"{m.name}: the roughness texture holds the values"
                pbr["metallicRoughnessTexture"] = {"index": tex_index[(m.texture, "roughness")], "texCoord": 0}
            g["normalTexture"] = {
                "index": tex_index[(m.texture, "normal")],
                "texCoord": 0,
                "scale": float(m.normal_scale),
            }
        if m.emissive is not None:
            e = np.asarray(m.emissive, float)
            g["emissiveFactor"] = _r(e / e.max())
        if m.specular != 1.0:
            g["extensions"] = {"KHR_materials_specular": {"specularFactor": float(m.specular)}}
        materials.append(g)

    meshes, nodes = [], []
    for mesh in scene.meshes:
        attrs = {
            "POSITION": add_accessor(mesh.positions.astype(np.float32), 5126, "VEC3", 34962, minmax=True),
            "NORMAL": add_accessor(mesh.normals.astype(np.float32), 5126, "VEC3", 34962),
            "TANGENT": add_accessor(mesh.tangents.astype(np.float32), 5126, "VEC4", 34962),
            "TEXCOORD_0": add_accessor(mesh.uvs.astype(np.float32), 5126, "VEC2", 34962),
        }
        ind = add_accessor(mesh.faces.astype(np.uint32).ravel(), 5125, "SCALAR", 34963)
        meshes.append(
            {
                "name": mesh.name,
                "primitives": [{"attributes": attrs, "indices": ind, "material": mat_index[mesh.material], "mode": 4}],
            }
        )
        nodes.append({"name": mesh.name, "mesh": len(meshes) - 1})

    gltf = {
        "asset": {"version": "2.0", "generator": "dirlight assets/make_scenes.py"},
        "scene": 0,
        "scenes": [{"name": scene.name, "nodes": list(range(len(nodes)))}],
        "nodes": nodes,
        "meshes": meshes,
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob)}],
    }
    if any(m.specular != 1.0 for m in mat_list):
        gltf["extensionsUsed"] = ["KHR_materials_specular"]
    if textures:
        gltf["images"] = images
        gltf["textures"] = textures
        gltf["samplers"] = [{"magFilter": 9729, "minFilter": 9987, "wrapS": 10497, "wrapT": 10497}]
    return gltf, bytes(blob)
