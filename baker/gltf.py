"""A glTF 2.0 reader that follows the specification, not the habits of one exporter.

glTF 2.0 (Khronos, 2021) is the contract: §3.6 buffers, buffer views and accessors (byteStride,
sparse accessors, normalized integers; KHR_mesh_quantization widens the attribute types), §3.5
nodes (matrix or TRS, the default scene, one mesh placed by several nodes), §3.7 meshes
(primitive modes, missing attributes), §3.9 materials (found by index, every factor at its
default), §3.8 textures (each texture's texCoord set). What the loader does where the file is
silent or unusual, each because the specification says so:

- No NORMAL: flat normals, every triangle's vertices split (§3.7.2.1 "client implementations MUST
  calculate flat normals"); TANGENT is then ignored (it is defined only with NORMAL).
- A node whose matrix has a negative determinant mirrors its mesh: the winding is reversed so the
  front face stays the side the normals point to (§3.7.2.1), and normals go through the inverse
  transpose (non-uniform scale).
- A primitive without a material uses the default material: baseColor 1, metallic 1, roughness 1.
- Points and lines (modes 0-3) are neither drawn nor baked: skipped, with one warning line per file.
- KHR_texture_transform (uv' = offset + R(rotation) S(scale) uv with u' = cos u + sin v,
  v' = -sin u + cos v: the sign that makes the extension's own example, offset [0, 1], rotation
  pi/2, scale 0.5, select "the lower left quadrant"; three.js and the Khronos sample viewer
  agree) is applied to the coordinates of the base colour texture (uv0). All of a material's
  textures share uv0: a texture of the same material that asks for another set or transform is
  sampled with the base colour's, and a warning line says so.
- KHR_materials_specular: specularFactor and specularColorFactor are read; specularTexture and
  specularColorTexture are not sampled (one warning line; the factors still apply).
- emissiveTexture is not sampled per texel: emission = emissiveFactor x the texture's mean (one
  warning line), so a textured emitter keeps its power but not its pattern.
- An extension listed in extensionsRequired that is not in SUPPORTED_EXTENSIONS is an error.
- KHR_lights_punctual directional lights are skipped with a warning: the sun is scene.toml's [sun]
  (a bare glTF given as the scene makes its first one the [sun]: baker/gltfscene.py).

Every malformed input raises DirlightError with one line that names the file and the part.
Coordinates: uv0 and uv1 are returned v-up, (u, 1 - v), and images with row 0 at v = 0 (the image's
bottom row), so texture(uv) samples the texel the file means (OpenGL orientation).
"""

from __future__ import annotations

import base64
import io
import json
import math
import struct
import sys
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from baker.errors import DirlightError
from baker.scenetypes import Light, Material, Mesh, _num

GLB_MAGIC = b"glTF"
GLB_JSON, GLB_BIN = 0x4E4F534A, 0x004E4942
SUPPORTED_EXTENSIONS = frozenset({
    "KHR_lights_punctual", "KHR_materials_emissive_strength", "KHR_materials_specular",
    "KHR_texture_transform", "KHR_mesh_quantization",
})
COMPONENTS = {  # componentType -> (little-endian dtype, divisor of a normalized value or None)
    5120: ("<i1", 127.0), 5121: ("<u1", 255.0), 5122: ("<i2", 32767.0),
    5123: ("<u2", 65535.0), 5125: ("<u4", None), 5126: ("<f4", None),
}
TYPE_SIZES = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
MODE_NAMES = {0: "points", 1: "lines", 2: "line loops", 3: "line strips", 4: "triangles", 5: "triangle strips",
              6: "triangle fans"}
MAX_NODE_DEPTH = 64
NORMAL_EPS = 1e-12  # normals shorter than this are replaced by the face normals around the vertex
TEXTURE_SLOTS = ("baseColorTexture", "metallicRoughnessTexture", "normalTexture", "emissiveTexture", "occlusionTexture")


@dataclass
class TextureRef:
    """A material's textureInfo, resolved: image index, texCoord set and the 3x3 uv transform."""

    image: int | None  # None: no decodable source
    texcoord: int
    transform: np.ndarray  # (3, 3) on homogeneous glTF uv (v down)

    def same_mapping(self, other: TextureRef) -> bool:
        return self.texcoord == other.texcoord and bool(np.allclose(self.transform, other.transform))


@dataclass
class RawMaterial:
    """glTF material JSON with its textures resolved (baker.scene turns it into a Material)."""

    index: int
    json: dict
    textures: dict[str, TextureRef] = field(default_factory=dict)

    @property
    def uv_ref(self) -> TextureRef | None:
        """The texture whose coordinates become uv0: the base colour's, else the first present."""
        for slot in TEXTURE_SLOTS:
            if slot in self.textures:
                return self.textures[slot]
        return None


@dataclass
class Primitive:
    """One node x primitive in world space (arrays as baker.scene.Mesh documents)."""

    name: str
    positions: np.ndarray  # (n, 3) f64
    normals: np.ndarray  # (n, 3) f64 unit
    indices: np.ndarray  # (m, 3) int64
    material: int  # glTF material index, -1 for the default material
    texcoords: dict[int, np.ndarray]  # set -> (n, 2) f64 glTF uv (v down, untransformed)
    tangents: np.ndarray | None  # (n, 4) f64
    colors: np.ndarray | None  # (n, 4) f64


@dataclass
class Gltf:
    """What load() read: primitives, materials, punctual lights, images and the files touched."""

    path: Path
    json: dict
    primitives: list[Primitive]
    materials: list[RawMaterial]
    lights: list[dict]  # {"def": light JSON, "matrix": (4, 4)}
    files: list[Path]
    _images: dict[int, object] = field(default_factory=dict)
    _reader: _Reader | None = None

    def image(self, index: int):
        """A decoded PIL image of the glTF `images[index]` (cached)."""
        if index not in self._images:
            self._images[index] = self._reader.image(index)
        return self._images[index]


def warn(msg: str) -> None:
    print(f"warning: {msg}", file=sys.stderr)


# ---------------------------------------------------------------- container and buffers
def _split_glb(path: Path, data: bytes) -> tuple[bytes, bytes | None]:
    if len(data) < 20:
        raise DirlightError(f"{path}: malformed GLB (truncated header)")
    _, version, length = struct.unpack_from("<III", data, 0)
    if version != 2:
        raise DirlightError(f"{path}: GLB version {version} is not glTF 2.0")
    if length > len(data):
        raise DirlightError(f"{path}: truncated GLB ({len(data)} bytes of {length})")
    chunk_len, kind = struct.unpack_from("<II", data, 12)
    if kind != GLB_JSON or 20 + chunk_len > length:
        raise DirlightError(f"{path}: malformed GLB (first chunk is not JSON)")
    js = data[20:20 + chunk_len]
    offset = 20 + ((chunk_len + 3) & ~3)
    binary = None
    if offset + 8 <= length:
        blen, bkind = struct.unpack_from("<II", data, offset)
        if bkind == GLB_BIN:
            if offset + 8 + blen > length:
                raise DirlightError(f"{path}: truncated GLB binary chunk")
            binary = data[offset + 8:offset + 8 + blen]
    return js, binary


def read_json(path: Path) -> tuple[dict, bytes | None]:
    """The JSON of a .glb or .gltf, and the GLB's binary chunk (None for .gltf)."""
    if not path.is_file():
        raise DirlightError(f"geometry file not found: {path}")
    data = path.read_bytes()
    binary = None
    if data[:4] == GLB_MAGIC:
        data, binary = _split_glb(path, data)
    elif path.suffix.lower() == ".glb":
        raise DirlightError(f"{path}: not a binary glTF file (bad magic)")
    try:
        doc = json.loads(data)
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DirlightError(f"{path}: malformed glTF JSON ({e})") from None
    if not isinstance(doc, dict):
        raise DirlightError(f"{path}: malformed glTF JSON (not an object)")
    version = str(doc.get("asset", {}).get("version", "")) if isinstance(doc.get("asset"), dict) else ""
    if not version.startswith("2"):
        raise DirlightError(f"{path}: asset.version {version!r} is not glTF 2.0")
    return doc, binary


class _Reader:
    """Buffers, buffer views, accessors and images of one file, each checked against its bounds."""

    def __init__(self, path: Path, doc: dict, binary: bytes | None):
        self.path, self.doc, self.binary = path, doc, binary
        self.files: list[Path] = [path]
        self._buffers: dict[int, bytes] = {}

    def _get(self, kind: str, index) -> dict:
        items = self.doc.get(kind, [])
        if isinstance(index, bool) or not isinstance(index, int) or not 0 <= index < len(items):
            raise DirlightError(f"{self.path}: {kind} index {index!r} out of range (the file has {len(items)})")
        if not isinstance(items[index], dict):
            raise DirlightError(f"{self.path}: {kind}[{index}] is not an object")
        return items[index]

    def _uri(self, uri: str, what: str) -> bytes:
        if uri.startswith("data:"):
            head, _, payload = uri.partition(",")
            try:
                return base64.b64decode(payload, validate=False) if head.endswith(";base64") else \
                    urllib.parse.unquote_to_bytes(payload)
            except ValueError as e:
                raise DirlightError(f"{self.path}: {what}: malformed data URI ({e})") from None
        file = (self.path.parent / urllib.parse.unquote(uri)).resolve()
        if not file.is_file():
            raise DirlightError(f"{self.path}: {what}: file not found: {file}")
        self.files.append(file)
        return file.read_bytes()

    def buffer(self, index: int) -> bytes:
        if index not in self._buffers:
            b = self._get("buffers", index)
            length = b.get("byteLength")
            if isinstance(length, bool) or not isinstance(length, int) or length < 0:
                raise DirlightError(f"{self.path}: buffers[{index}].byteLength must be a non-negative integer")
            if "uri" in b:
                data = self._uri(b["uri"], f"buffers[{index}]")
            elif index == 0 and self.binary is not None:
                data = self.binary
            else:
                raise DirlightError(f"{self.path}: buffers[{index}] has no uri and no GLB binary chunk")
            if len(data) < length:
                raise DirlightError(f"{self.path}: buffers[{index}] is truncated ({len(data)} bytes of {length})")
            self._buffers[index] = data[:length]
        return self._buffers[index]

    def view(self, index: int) -> tuple[bytes, int, int, int | None]:
        """bufferViews[index] -> (buffer bytes, byte offset, byte length, byteStride or None)."""
        v = self._get("bufferViews", index)
        data = self.buffer(v.get("buffer"))
        off, length = v.get("byteOffset", 0), v.get("byteLength")
        if not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in (off, length)) or \
                off + length > len(data):
            raise DirlightError(f"{self.path}: bufferViews[{index}] (offset {off}, length {length}) is outside "
                                f"its buffer of {len(data)} bytes")
        stride = v.get("byteStride")
        if stride is not None and (not isinstance(stride, int) or not 4 <= stride <= 252 or stride % 4):
            raise DirlightError(f"{self.path}: bufferViews[{index}].byteStride {stride!r} must be a multiple of 4 in [4, 252]")
        return data, off, length, stride

    def _elements(self, view: int, offset: int, count: int, dtype: str, ncomp: int, what: str,
                  strided: bool = True) -> np.ndarray:
        data, voff, vlen, stride = self.view(view)
        size = np.dtype(dtype).itemsize * ncomp
        stride = stride if strided and stride else size
        if stride < size:
            raise DirlightError(f"{self.path}: {what}: byteStride {stride} is smaller than an element ({size} bytes)")
        need = offset + (count - 1) * stride + size if count else 0
        if offset < 0 or need > vlen:
            raise DirlightError(f"{self.path}: {what} reads past its bufferView ({need} bytes of {vlen})")
        if count == 0:
            return np.zeros((0, ncomp), dtype)
        raw = np.frombuffer(data, np.uint8, count=need - offset, offset=voff + offset)
        if stride != size:
            raw = raw[(np.arange(count)[:, None] * stride + np.arange(size)[None, :])]
        return np.ascontiguousarray(raw).reshape(-1).view(dtype).reshape(count, ncomp)

    def accessor(self, index, what: str) -> np.ndarray:
        """accessors[index] -> (count, components): float64 for float and normalized data (decoded
        as §3.11: signed max(c / (2^(b-1) - 1), -1), unsigned c / (2^b - 1)), int64 otherwise."""
        a = self._get("accessors", index)
        what = f"{what} (accessors[{index}])"
        ctype, kind, count = a.get("componentType"), a.get("type"), a.get("count")
        if ctype not in COMPONENTS or kind not in TYPE_SIZES:
            raise DirlightError(f"{self.path}: {what} has componentType {ctype!r} / type {kind!r}")
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise DirlightError(f"{self.path}: {what}.count must be a non-negative integer")
        dtype, divisor = COMPONENTS[ctype]
        ncomp = TYPE_SIZES[kind]
        if "bufferView" in a:
            out = self._elements(a["bufferView"], a.get("byteOffset", 0), count, dtype, ncomp, what)
        else:
            out = np.zeros((count, ncomp), dtype)
        sparse = a.get("sparse")
        if sparse is not None:
            out = out.copy()
            n = sparse.get("count", 0)
            ind, val = sparse.get("indices", {}), sparse.get("values", {})
            if ind.get("componentType") not in (5121, 5123, 5125):
                raise DirlightError(f"{self.path}: {what}: sparse indices need an unsigned componentType")
            idx = self._elements(ind.get("bufferView"), ind.get("byteOffset", 0), n, COMPONENTS[ind["componentType"]][0],
                                 1, f"{what} sparse indices", strided=False)[:, 0].astype(np.int64)
            if n and idx.max() >= count:
                raise DirlightError(f"{self.path}: {what}: sparse index {int(idx.max())} >= count {count}")
            out[idx] = self._elements(val.get("bufferView"), val.get("byteOffset", 0), n, dtype, ncomp,
                                      f"{what} sparse values", strided=False)
        if divisor is not None and a.get("normalized", False):
            return np.maximum(out.astype(np.float64) / divisor, -1.0)
        return out.astype(np.float64 if ctype == 5126 else np.int64)

    def image(self, index: int):
        from PIL import Image, UnidentifiedImageError

        img = self._get("images", index)
        what = f"images[{index}]" + (f" '{img['name']}'" if isinstance(img.get("name"), str) else "")
        if "uri" in img:
            data = self._uri(img["uri"], what)
        elif "bufferView" in img:
            buf, off, length, _ = self.view(img["bufferView"])
            data = buf[off:off + length]
        else:
            raise DirlightError(f"{self.path}: {what} has neither uri nor bufferView")
        try:
            im = Image.open(io.BytesIO(data))
            im.load()
        except (OSError, ValueError, UnidentifiedImageError) as e:
            raise DirlightError(f"{self.path}: {what}: cannot decode the image ({e})") from None
        return im


# ---------------------------------------------------------------- nodes
def _numbers(value, where: str) -> np.ndarray:
    """A JSON list of numbers -> float64 array; anything else (strings, nesting, bools) one error."""
    if not isinstance(value, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        raise DirlightError(f"{where} must be a list of numbers, got {value!r:.60}")
    return np.asarray(value, np.float64)


def _local_matrix(n: dict, where: str) -> np.ndarray:
    if "matrix" in n:
        m = _numbers(n["matrix"], f"{where}.matrix")
        if m.shape != (16,) or not np.isfinite(m).all():
            raise DirlightError(f"{where}.matrix must be 16 finite numbers")
        return m.reshape(4, 4).T  # column-major in the file
    t = _numbers(n.get("translation", [0, 0, 0]), f"{where}.translation")
    q = _numbers(n.get("rotation", [0, 0, 0, 1]), f"{where}.rotation")
    s = _numbers(n.get("scale", [1, 1, 1]), f"{where}.scale")
    if t.shape != (3,) or q.shape != (4,) or s.shape != (3,) or not np.isfinite(np.concatenate([t, q, s])).all():
        raise DirlightError(f"{where}: translation/rotation/scale must be 3/4/3 finite numbers")
    x, y, z, w = q / max(np.linalg.norm(q), 1e-12)
    r = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])
    m = np.eye(4)
    m[:3, :3] = r * s[None, :]
    m[:3, 3] = t
    return m


def node_matrices(path: Path, doc: dict) -> list[tuple[int, np.ndarray]]:
    """(node index, world matrix) of every node of the default scene in depth-first order: the
    `scene` property, else the first scene, else (no scenes) every node that is no one's child."""
    nodes = doc.get("nodes", [])
    scenes = doc.get("scenes", [])
    if scenes:
        si = doc.get("scene", 0)
        if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(scenes):
            raise DirlightError(f"{path}: scene index {si!r} out of range")
        roots = scenes[si].get("nodes", [])
    else:
        children = {c for n in nodes for c in n.get("children", [])}
        roots = [i for i in range(len(nodes)) if i not in children]
    out: list[tuple[int, np.ndarray]] = []
    seen: set[int] = set()

    def visit(i, parent: np.ndarray, depth: int) -> None:
        if isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < len(nodes):
            raise DirlightError(f"{path}: node index {i!r} out of range")
        if depth > MAX_NODE_DEPTH or i in seen:
            raise DirlightError(f"{path}: the node hierarchy has a cycle, a shared child or is deeper than {MAX_NODE_DEPTH}")
        seen.add(i)
        m = parent @ _local_matrix(nodes[i], f"{path}: nodes[{i}]")
        out.append((i, m))
        for c in nodes[i].get("children", []):
            visit(c, m, depth + 1)

    for r in roots:
        visit(r, np.eye(4), 0)
    return out


# ---------------------------------------------------------------- primitives
def triangles(mode: int, idx: np.ndarray) -> np.ndarray:
    """Vertex indices (k,) of a triangle list, strip or fan (§3.7.2.1) -> (m, 3) int64, triangles
    that repeat a vertex (strip restarts, degenerate input) dropped."""
    k = len(idx)
    if mode == 4:
        tri = idx[: k - k % 3].reshape(-1, 3)
    elif mode == 5:  # p_i = {v_i, v_(i + (1 + i % 2)), v_(i + (2 - i % 2))}
        i = np.arange(max(k - 2, 0))
        tri = np.stack([idx[i], idx[i + 1 + i % 2], idx[i + 2 - i % 2]], 1)
    elif mode == 6:  # p_i = {v_(i + 1), v_(i + 2), v_0}
        i = np.arange(max(k - 2, 0))
        tri = np.stack([idx[i + 1], idx[i + 2], np.full(len(i), idx[0] if k else 0)], 1)
    else:
        raise ValueError(f"mode {mode} is not a triangle mode")
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    return tri[keep].astype(np.int64)


def _face_normals(p: np.ndarray, tri: np.ndarray) -> np.ndarray:
    """(n, 3) positions, (m, 3) triangles -> (m, 3) area-weighted (unnormalised) face normals."""
    return np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]])


def _unit_rows(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    length = np.linalg.norm(v, axis=1)
    ok = length > NORMAL_EPS
    return v / np.where(ok, length, 1.0)[:, None], ok


def _place(attrs: dict[str, np.ndarray], tri: np.ndarray, m: np.ndarray, name: str) -> Primitive:
    """Object-space attributes of one primitive -> world space (positions by m, normals by the
    inverse transpose, tangents by m with w times sign(det)); flat normals where NORMAL is absent."""
    lin = m[:3, :3]
    det = float(np.linalg.det(lin))
    if abs(det) < 1e-30:
        raise DirlightError(f"node of '{name}' has a singular transform (scale 0)")
    if det < 0:
        tri = tri[:, ::-1]
    pos = attrs["POSITION"] @ lin.T + m[:3, 3]
    texcoords = {int(k.split("_")[1]): v for k, v in attrs.items() if k.startswith("TEXCOORD_")}
    colors = attrs.get("COLOR_0")
    tangents = None
    if "NORMAL" not in attrs:  # flat: every corner its own vertex
        flat = tri.reshape(-1)
        pos = pos[flat]
        texcoords = {k: v[flat] for k, v in texcoords.items()}
        colors = None if colors is None else colors[flat]
        tri = np.arange(len(flat), dtype=np.int64).reshape(-1, 3)
        fn, _ = _unit_rows(_face_normals(pos, tri))
        nrm = np.repeat(fn, 3, axis=0)
    else:
        nrm, ok = _unit_rows(attrs["NORMAL"] @ np.linalg.inv(lin))  # n' = (M^-T n), as rows: n M^-1
        if not ok.all():  # zero normals in the file: the face normals around the vertex
            acc = np.zeros_like(pos)
            for c in range(3):
                np.add.at(acc, tri[:, c], _face_normals(pos, tri))
            fix, _ = _unit_rows(acc)
            nrm[~ok] = fix[~ok]
        if "TANGENT" in attrs:
            t = attrs["TANGENT"]
            txyz, _ = _unit_rows(t[:, :3] @ lin.T)
            tangents = np.concatenate([txyz, (np.sign(t[:, 3:4]) + (t[:, 3:4] == 0)) * math.copysign(1.0, det)], 1)
    return Primitive(name=name, positions=pos, normals=nrm, indices=tri, material=-1, texcoords=texcoords,
                     tangents=tangents, colors=colors)


def _attributes(r: _Reader, prim: dict, where: str) -> dict[str, np.ndarray] | None:
    want = {"POSITION": (3,), "NORMAL": (3,), "TANGENT": (4,), "COLOR_0": (3, 4)}
    attrs_json = prim.get("attributes", {})
    if not isinstance(attrs_json, dict) or "POSITION" not in attrs_json:
        return None
    out: dict[str, np.ndarray] = {}
    for key, acc in attrs_json.items():  # every attribute is read and checked, the ones we use kept
        a = r.accessor(acc, f"{where} {key}")
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise DirlightError(f"{r.path}: {where} {key} has NaN or infinite values")
        if key in want or (key.startswith("TEXCOORD_") and key[9:].isdigit()):
            ncomp = want.get(key, (2,))
            if a.shape[1] not in ncomp:
                raise DirlightError(f"{r.path}: {where} {key} has {a.shape[1]} components, expected {' or '.join(map(str, ncomp))}")
            out[key] = a.astype(np.float64)
    n = len(out["POSITION"])
    for key, a in out.items():
        if len(a) != n:
            raise DirlightError(f"{r.path}: {where} {key} has {len(a)} elements, POSITION has {n}")
    if "COLOR_0" in out and out["COLOR_0"].shape[1] == 3:
        out["COLOR_0"] = np.concatenate([out["COLOR_0"], np.ones((n, 1))], 1)
    return out


def _texture_ref(r: _Reader, info, where: str) -> TextureRef | None:
    if not isinstance(info, dict) or "index" not in info:
        raise DirlightError(f"{r.path}: {where} needs an 'index'")
    tex = r._get("textures", info["index"])
    texcoord = info.get("texCoord", 0)
    m = np.eye(3)
    tt = info.get("extensions", {}).get("KHR_texture_transform") if isinstance(info.get("extensions"), dict) else None
    if isinstance(tt, dict):
        ox, oy = tt.get("offset", [0.0, 0.0])
        rot = float(tt.get("rotation", 0.0))
        sx, sy = tt.get("scale", [1.0, 1.0])
        c, s = math.cos(rot), math.sin(rot)
        m = np.array([[1, 0, ox], [0, 1, oy], [0, 0, 1]]) @ np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]]) @ \
            np.diag([sx, sy, 1.0])
        texcoord = tt.get("texCoord", texcoord)
    if isinstance(texcoord, bool) or not isinstance(texcoord, int) or texcoord < 0:
        raise DirlightError(f"{r.path}: {where}.texCoord must be a non-negative integer")
    source = tex.get("source")
    if source is None:
        warn(f"{r.path}: {where}: texture {info['index']} has no PNG/JPEG source (an extension's image?): ignored")
        return TextureRef(None, texcoord, m)
    r._get("images", source)
    return TextureRef(int(source), texcoord, m)


def _material(r: _Reader, index: int) -> RawMaterial:
    mj = r._get("materials", index)
    where = f"materials[{index}]" + (f" '{mj['name']}'" if isinstance(mj.get("name"), str) else "")
    out = RawMaterial(index=index, json=mj)
    pbr = mj.get("pbrMetallicRoughness", {})
    for slot, holder in (("baseColorTexture", pbr), ("metallicRoughnessTexture", pbr), ("normalTexture", mj),
                         ("emissiveTexture", mj), ("occlusionTexture", mj)):
        if isinstance(holder, dict) and slot in holder:
            ref = _texture_ref(r, holder[slot], f"{where}.{slot}")
            if ref is not None:
                out.textures[slot] = ref
    return out


def load(path: Path) -> Gltf:
    """Read a .glb or .gltf: every triangle primitive of the default scene in world space."""
    path = Path(path)
    doc, binary = read_json(path)
    required = doc.get("extensionsRequired", [])
    missing = sorted(set(required) - SUPPORTED_EXTENSIONS) if isinstance(required, list) else ["?"]
    if missing:
        raise DirlightError(f"{path}: requires glTF extension(s) {', '.join(missing)}, which dirlight does not support "
                            f"(supported: {', '.join(sorted(SUPPORTED_EXTENSIONS))})")
    r = _Reader(path, doc, binary)
    materials = [_material(r, i) for i in range(len(doc.get("materials", [])))]
    prims: list[Primitive] = []
    lights: list[dict] = []
    skipped: dict[str, int] = {}
    for ni, m in node_matrices(path, doc):
        node = doc["nodes"][ni]
        ext = node.get("extensions", {})
        if isinstance(ext, dict) and "KHR_lights_punctual" in ext:
            lights.append({"light": ext["KHR_lights_punctual"].get("light"), "matrix": m, "node": ni})
        if "mesh" not in node:
            continue
        mesh = r._get("meshes", node["mesh"])
        base = node.get("name") or mesh.get("name") or f"node {ni}"
        plist = mesh.get("primitives", [])
        for pi, prim in enumerate(plist):
            where = f"meshes[{node['mesh']}].primitives[{pi}]"
            mode = prim.get("mode", 4)
            if mode not in MODE_NAMES:
                raise DirlightError(f"{path}: {where}.mode {mode!r} is not a glTF primitive mode")
            if mode < 4:
                skipped[MODE_NAMES[mode]] = skipped.get(MODE_NAMES[mode], 0) + 1
                continue
            attrs = _attributes(r, prim, where)
            if attrs is None:
                skipped["primitives without POSITION"] = skipped.get("primitives without POSITION", 0) + 1
                continue
            n = len(attrs["POSITION"])
            if "indices" in prim:
                idx = r.accessor(prim["indices"], f"{where} indices")
                if idx.shape[1] != 1 or idx.dtype.kind != "i":
                    raise DirlightError(f"{path}: {where} indices must be unsigned integer scalars")
                idx = idx[:, 0]
                if len(idx) and (idx.max() >= n or idx.min() < 0):
                    raise DirlightError(f"{path}: {where} has index {int(idx.max())} past its {n} vertices")
            else:
                idx = np.arange(n, dtype=np.int64)
            tri = triangles(mode, idx)
            if len(tri) == 0:
                continue
            name = base if len(plist) == 1 else f"{base}/{pi}"
            p = _place(attrs, tri, m, name)
            mat = prim.get("material", -1)
            if mat != -1:
                r._get("materials", mat)
            p.material = mat
            prims.append(p)
    if skipped:
        warn(f"{path}: skipped " + ", ".join(f"{v} {k}" for k, v in skipped.items()) +
             " (only triangles are drawn and baked)")
    g = Gltf(path=path, json=doc, primitives=prims, materials=materials, lights=lights, files=r.files)
    g._reader = r
    return g


# ---------------------------------------------------------------- into the scene's arrays
SRGB_CUTOFF = 0.04045


def srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= SRGB_CUTOFF, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _pixels(img) -> np.ndarray:
    """PIL image -> (H, W, 4) float32 RGBA in [0, 1], row 0 = the image's bottom row (v = 0)."""
    arr = np.asarray(img.convert("RGBA"), dtype=np.float32) / 255.0
    return np.ascontiguousarray(np.flipud(arr))


def _factors(value, n: int, where: str) -> np.ndarray:
    numbers = isinstance(value, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value)
    arr = np.asarray(value, np.float64) if numbers else np.zeros(0)  # not "1" or true: JSON numbers only
    if arr.shape != (n,) or not np.isfinite(arr).all() or (arr < 0).any():
        raise DirlightError(f"{where} must be {n} non-negative numbers, got {value!r}")
    return arr


def _image_has_alpha(img) -> bool:
    return img.mode in ("RGBA", "LA", "PA", "La", "RGBa") or (img.mode == "P" and "transparency" in img.info)


def to_material(g: Gltf, raw: RawMaterial | None):
    """RawMaterial (None: the glTF default material) -> baker.scene.Material, every absent factor
    at the specification's default (§3.9.2: baseColorFactor 1, metallicFactor 1, roughnessFactor 1,
    emissiveFactor 0, alphaMode OPAQUE, alphaCutoff 0.5, doubleSided false, normal scale 1)."""
    mj = raw.json if raw is not None else {}
    name = mj.get("name") if isinstance(mj.get("name"), str) and mj.get("name") else \
        ("default" if raw is None else f"material {raw.index}")
    where = f"{g.path.name}: material {raw.index if raw is not None else 'default'} '{name}'"
    pbr = mj.get("pbrMetallicRoughness", {})
    color = _factors(pbr.get("baseColorFactor", [1.0, 1.0, 1.0, 1.0]), 4, f"{where} baseColorFactor")
    emissive = _factors(mj.get("emissiveFactor", [0.0, 0.0, 0.0]), 3, f"{where} emissiveFactor")
    ext = mj.get("extensions", {}) if isinstance(mj.get("extensions", {}), dict) else {}
    strength = _num(ext.get("KHR_materials_emissive_strength", {}).get("emissiveStrength", 1.0),
                       f"{where} emissiveStrength", 0.0)
    spec_ext = ext.get("KHR_materials_specular", {})
    if not isinstance(spec_ext, dict):
        raise DirlightError(f"{where} KHR_materials_specular must be an object, got {spec_ext!r}")
    # f0_d = min(0.04 specularColorFactor, 1) specularFactor: the colour may exceed 1
    raw_color = spec_ext.get("specularColorFactor", [1.0, 1.0, 1.0])
    if not isinstance(raw_color, list) or any(isinstance(c, bool) or not isinstance(c, (int, float)) for c in raw_color):
        # JSON numbers only: np.asarray in _factors alone would take "1" or true
        raise DirlightError(f"{where} specularColorFactor must be 3 non-negative numbers, got {raw_color!r}")
    specular_color = _factors(raw_color, 3, f"{where} specularColorFactor")
    unsampled = [k for k in ("specularTexture", "specularColorTexture") if k in spec_ext]
    if unsampled:
        warn(f"{where}: KHR_materials_specular {' and '.join(unsampled)} ignored (read as 1; its factors apply)")
    alpha_mode = mj.get("alphaMode", "OPAQUE")
    if alpha_mode not in ("OPAQUE", "MASK", "BLEND"):
        raise DirlightError(f"{where} alphaMode must be OPAQUE, MASK or BLEND, got {alpha_mode!r}")
    textures = raw.textures if raw is not None else {}

    def pixels(slot: str) -> np.ndarray | None:
        ref = textures.get(slot)
        return None if ref is None or ref.image is None else _pixels(g.image(ref.image))

    base = pixels("baseColorTexture")
    alpha_tex = None
    if base is not None and _image_has_alpha(g.image(textures["baseColorTexture"].image)) and (base[..., 3] < 1).any():
        alpha_tex = np.ascontiguousarray(base[..., 3])
    mr = pixels("metallicRoughnessTexture")
    nt = pixels("normalTexture")
    em = pixels("emissiveTexture")
    if em is not None:
        mean = srgb_to_linear(em[..., :3].astype(np.float64)).reshape(-1, 3).mean(0)
        if emissive.max() > 0:
            warn(f"{where}: emissiveTexture is applied as its mean colour {np.round(mean, 3).tolist()}, not per texel")
        emissive = emissive * mean
    normal_info = mj.get("normalTexture", {})
    return Material(
        name=name,
        base_color=color[:3],
        emission=emissive * strength,
        roughness=_num(pbr.get("roughnessFactor", 1.0), f"{where} roughnessFactor", 0.0, 1.0),
        metallic=_num(pbr.get("metallicFactor", 1.0), f"{where} metallicFactor", 0.0, 1.0),
        base_color_texture=None if base is None else srgb_to_linear(base[..., :3]).astype(np.float32),
        normal_texture=None if nt is None else np.ascontiguousarray(nt[..., :3]),
        normal_scale=_num(normal_info.get("scale", 1.0) if isinstance(normal_info, dict) else None,
                             f"{where} normalTexture.scale", -1e3, 1e3),
        # glTF: roughness in G, metallic in B (R is free, often occlusion)
        metallic_roughness_texture=None if mr is None else np.ascontiguousarray(mr[..., 1:3]),
        specular=_num(spec_ext.get("specularFactor", 1.0), f"{where} specularFactor", 0.0, 1.0),
        specular_color=specular_color,
        alpha_mode=alpha_mode,
        alpha_cutoff=_num(mj.get("alphaCutoff", 0.5), f"{where} alphaCutoff", 0.0),
        alpha=float(color[3]),
        alpha_texture=alpha_tex,
        double_sided=bool(mj.get("doubleSided", False)),
        index=-1 if raw is None else raw.index,
    )


def _v_up(uv: np.ndarray) -> np.ndarray:
    return np.stack([uv[:, 0], 1.0 - uv[:, 1]], 1).astype(np.float32)


def _uv0(g: Gltf, p: Primitive, raw: RawMaterial | None, warned: set) -> np.ndarray | None:
    """The material's texture coordinates: its base colour texture's set and transform (else
    its first texture's; no texture: TEXCOORD_0 as it is), v up."""
    ref = raw.uv_ref if raw is not None else None
    if ref is None:
        return _v_up(p.texcoords[0]) if 0 in p.texcoords else None
    others = [s for s, t in raw.textures.items() if not t.same_mapping(ref)]
    if others and raw.index not in warned:
        warned.add(raw.index)
        warn(f"{g.path.name}: material {raw.index}: {', '.join(others)} use another texCoord set or transform than "
             f"its base colour; sampled with the base colour's")
    if ref.texcoord not in p.texcoords:
        if ("uv", raw.index) not in warned:
            warned.add(("uv", raw.index))
            warn(f"{g.path.name}: primitive '{p.name}' has no TEXCOORD_{ref.texcoord} for its material's textures: "
                 "textures ignored there (their mean is used)")
        return None
    uv = p.texcoords[ref.texcoord]
    uv = np.concatenate([uv, np.ones((len(uv), 1))], 1) @ ref.transform.T
    return _v_up(uv[:, :2])


def _light(g: Gltf, entry: dict):
    defs = g.json.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    li = entry["light"]
    if isinstance(li, bool) or not isinstance(li, int) or not 0 <= li < len(defs):
        raise DirlightError(f"{g.path}: node {entry['node']} names KHR_lights_punctual light {li!r}, "
                            f"the file defines {len(defs)}")
    d = defs[li]
    where = f"{g.path.name}: light {d.get('name', li)!r}"
    kind = d.get("type")
    if kind == "directional":
        warn(f"{where}: directional lights are not drawn as lights (the sun is scene.toml's [sun]; "
             "a bare glTF's first directional light becomes it)")
        return None
    if kind not in ("point", "spot"):
        raise DirlightError(f"{where}: type {kind!r} is not a KHR_lights_punctual type")
    m = entry["matrix"]
    spot = d.get("spot", {})
    axis = m[:3, 2]
    return Light(
        kind=kind,
        position=m[:3, 3].copy(),
        direction=-axis / max(float(np.linalg.norm(axis)), 1e-12),
        intensity=_factors(d.get("color", [1, 1, 1]), 3, f"{where} color") * _num(d.get("intensity", 1.0),
                                                                                       f"{where} intensity", 0.0),
        range=_num(d.get("range", math.inf), f"{where} range", 0.0),
        inner_cone=_num(spot.get("innerConeAngle", 0.0), f"{where} innerConeAngle", 0.0, math.pi / 2),
        outer_cone=_num(spot.get("outerConeAngle", math.pi / 4), f"{where} outerConeAngle", 0.0, math.pi / 2),
    )


def to_scene(g: Gltf):
    """Gltf -> (meshes, materials, lights) of baker.scene: one Mesh per node x triangle primitive,
    the materials the meshes use (in glTF index order, then the default material if used)."""
    used = sorted({p.material for p in g.primitives if p.material >= 0})
    slot = {gi: k for k, gi in enumerate(used)}
    materials = [to_material(g, g.materials[gi]) for gi in used]
    if any(p.material < 0 for p in g.primitives):
        slot[-1] = len(materials)
        materials.append(to_material(g, None))
    meshes: list[Mesh] = []
    warned: set = set()
    for p in g.primitives:
        raw = g.materials[p.material] if p.material >= 0 else None
        meshes.append(Mesh(
            name=p.name,
            positions=p.positions.astype(np.float32),
            normals=p.normals.astype(np.float32),
            indices=p.indices.astype(np.int32),
            material=slot[p.material],
            uv0=_uv0(g, p, raw, warned),
            uv1=_v_up(p.texcoords[1]) if 1 in p.texcoords else None,
            tangents=None if p.tangents is None else p.tangents.astype(np.float32),
            colors=None if p.colors is None else p.colors.astype(np.float32),
        ))
    lights = [li for li in (_light(g, e) for e in g.lights) if li is not None]
    return meshes, materials, lights
