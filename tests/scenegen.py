"""Tiny scenes written to disk for tests: boxes and quads -> .glb + scene.toml."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def box(center, size, name: str, color=(0.5, 0.5, 0.5), inward: bool = False):
    """A trimesh box with flat normals (24 vertices); inward flips it to face its inside."""
    import trimesh

    m = trimesh.creation.box(extents=size)
    tri = m.triangles.reshape(-1, 3)  # one vertex per corner: flat normals
    faces = np.arange(len(tri)).reshape(-1, 3)
    if inward:
        faces = faces[:, ::-1]
    out = trimesh.Trimesh(tri + np.asarray(center, float), faces, process=False)
    out.visual = trimesh.visual.TextureVisuals(material=_material(name, color))
    out.metadata["name"] = name
    return out


def quad(center, size, normal_axis: int, name: str, color=(0.5, 0.5, 0.5), sign: float = 1.0,
         emission=None):
    """An axis-aligned rectangle facing +/- axis `normal_axis`, split in 2 triangles."""
    import trimesh

    a, b = [i for i in range(3) if i != normal_axis]
    c = np.asarray(center, float)
    corners = []
    for u, v in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = c.copy()
        p[a] += u * size[0] / 2
        p[b] += v * size[1] / 2
        corners.append(p)
    corners = np.array(corners)
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    n = np.cross(corners[1] - corners[0], corners[2] - corners[0])
    if np.sign(n[normal_axis]) != np.sign(sign):
        faces = faces[:, ::-1]
    m = trimesh.Trimesh(corners, faces, process=False)
    m.visual = trimesh.visual.TextureVisuals(material=_material(name, color, emission))
    return m


def _material(name, color, emission=None):
    import trimesh

    kw = {}
    if emission is not None:
        e = np.asarray(emission, float)
        kw["emissiveFactor"] = e / e.max()
    mat = trimesh.visual.material.PBRMaterial(name=name, baseColorFactor=[*color, 1.0], metallicFactor=0.0,
                                              roughnessFactor=1.0, **kw)
    mat.emissive_strength = float(np.max(emission)) if emission is not None else 1.0
    mat.exact_color = tuple(color)
    return mat


def write_scene(folder: Path, meshes: dict, toml: str) -> Path:
    """meshes: name -> trimesh.Trimesh. Writes scene.glb (+ emissive strength) and scene.toml."""
    import trimesh

    folder.mkdir(parents=True, exist_ok=True)
    sc = trimesh.Scene()
    exact = {}
    for name, m in meshes.items():
        sc.add_geometry(m, geom_name=name, node_name=name)
        mat = m.visual.material
        exact[mat.name] = (getattr(mat, "exact_color", None), getattr(mat, "emissive_strength", 1.0))
    glb = _patch_glb(sc.export(file_type="glb"), exact)
    (folder / "scene.glb").write_bytes(glb)
    (folder / "scene.toml").write_text('geometry = "scene.glb"\n' + toml)
    return folder / "scene.toml"


def _split_glb(glb: bytes) -> tuple[dict, bytes]:
    """GLB bytes -> (JSON document, the chunks after the JSON chunk)."""
    import json
    import struct

    length = struct.unpack_from("<I", glb, 12)[0]
    return json.loads(glb[20 : 20 + length]), glb[20 + length :]


def _join_glb(doc: dict, rest: bytes) -> bytes:
    import json
    import struct

    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + rest
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _patch_glb(glb: bytes, exact: dict) -> bytes:
    """trimesh writes colour factors rounded to 8 bits and no emissive strength: set both exactly."""
    doc, rest = _split_glb(glb)
    for m in doc.get("materials", []):
        color, s = exact.get(m.get("name"), (None, 1.0))
        if color is not None:
            m.setdefault("pbrMetallicRoughness", {})["baseColorFactor"] = [*map(float, color), 1.0]
        if s != 1.0:
            m.setdefault("extensions", {})["KHR_materials_emissive_strength"] = {"emissiveStrength": s}
    doc.setdefault("extensionsUsed", []).append("KHR_materials_emissive_strength")
    return _join_glb(doc, rest)


def add_point_light(glb_path: Path, position, intensity, color=(1.0, 1.0, 1.0)) -> None:
    """Add a KHR_lights_punctual point light node to a .glb written by write_scene."""
    doc, rest = _split_glb(glb_path.read_bytes())
    lights = doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})["lights"]
    lights.append({"type": "point", "intensity": float(intensity), "color": [float(c) for c in color]})
    doc.setdefault("nodes", []).append({"name": f"light_{len(lights) - 1}", "translation": [float(p) for p in position],
                                        "extensions": {"KHR_lights_punctual": {"light": len(lights) - 1}}})
    doc["scenes"][doc.get("scene", 0)]["nodes"].append(len(doc["nodes"]) - 1)
    doc.setdefault("extensionsUsed", []).append("KHR_lights_punctual")
    glb_path.write_bytes(_join_glb(doc, rest))


def sphere(center, radius: float, name: str, color=(0.5, 0.5, 0.5), subdivisions: int = 3):
    """A smooth-shaded icosphere (shared vertices: smooth normals), so xatlas must cut it into
    charts whose seams cross continuous shading."""
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    m.apply_translation(np.asarray(center, float))
    m.visual = trimesh.visual.TextureVisuals(material=_material(name, color))
    return m


def write_quad_gltf(folder: Path, material: dict, image_uris: list[str], toml_extra: str = "") -> Path:
    """A .gltf quad in the z = 0 plane, x, y in [-1, 1], facing +Z, with one material and one
    texture per image URI (texture i = image i). glTF uv (0, 0) is the image's top-left corner,
    so the top-left vertex (-1, 1) has uv (0, 0). Writes quad.gltf and a scene.toml (white sky,
    camera "front" at z = 4, plus toml_extra); returns the scene.toml path."""
    import base64
    import json

    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    nrm = np.tile([0, 0, 1], (4, 1)).astype(np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v down
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = pos.tobytes() + nrm.tobytes() + uv.tobytes() + idx.tobytes()
    gltf = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                                    "indices": 3, "material": 0}]}],
        "materials": [material],
        "textures": [{"source": i} for i in range(len(image_uris))],
        "images": [{"uri": u} for u in image_uris],
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in
                        [(0, 48), (48, 48), (96, 32), (128, 12)]],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    folder = Path(folder)
    (folder / "quad.gltf").write_text(json.dumps(gltf))
    toml = folder / "scene.toml"
    toml.write_text('geometry = "quad.gltf"\n[sky]\nradiance = [1.0, 1.0, 1.0]\n'
                    '[[camera]]\nname = "front"\nposition = [0, 0, 4]\ntarget = [0, 0, 0]\n' + toml_extra)
    return toml


def add_directional_light(glb_path: Path, rotation, intensity, color=(1.0, 1.0, 1.0)) -> None:
    """Add a KHR_lights_punctual directional light node (rotation: a glTF quaternion x, y, z, w;
    the light shines along the node's -Z) to a .glb written by write_scene."""
    doc, rest = _split_glb(glb_path.read_bytes())
    lights = doc.setdefault("extensions", {}).setdefault("KHR_lights_punctual", {"lights": []})["lights"]
    lights.append({"type": "directional", "name": "sun", "intensity": float(intensity),
                   "color": [float(c) for c in color]})
    doc.setdefault("nodes", []).append({"name": f"light_{len(lights) - 1}", "rotation": [float(q) for q in rotation],
                                        "extensions": {"KHR_lights_punctual": {"light": len(lights) - 1}}})
    doc["scenes"][doc.get("scene", 0)]["nodes"].append(len(doc["nodes"]) - 1)
    doc.setdefault("extensionsUsed", []).append("KHR_lights_punctual")
    glb_path.write_bytes(_join_glb(doc, rest))
