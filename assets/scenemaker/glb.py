"""The GLB container (glTF 2.0 binary): write_glb writes the 12-byte header, the JSON chunk and
the BIN chunk; read_glb parses one back; patch_glb_json edits a GLB's JSON in place keeping its
BIN chunk byte for byte, and add_emissive_strength uses it to add
KHR_materials_emissive_strength to named materials."""

from __future__ import annotations

import json
import struct
from pathlib import Path

GLB_MAGIC = 0x46546C67  # 'glTF'
CHUNK_JSON = 0x4E4F534A  # 'JSON'
CHUNK_BIN = 0x004E4942  # 'BIN\0'


def _pad4(data: bytes, fill: bytes) -> bytes:
    return data + fill * ((-len(data)) % 4)


def write_glb(path: Path, gltf: dict, bin_data: bytes) -> None:
    """Write a GLB: 12-byte header, JSON chunk (space padded), BIN chunk (zero padded)."""
    js = _pad4(json.dumps(gltf, separators=(",", ":"), ensure_ascii=True).encode("utf-8"), b" ")
    bn = _pad4(bytes(bin_data), b"\x00")
    if "buffers" in gltf and gltf["buffers"]:
        gltf["buffers"][0]["byteLength"] = len(bin_data)
    total = 12 + 8 + len(js) + (8 + len(bn) if bn else 0)
    out = bytearray()
    out += struct.pack("<III", GLB_MAGIC, 2, total)
    out += struct.pack("<II", len(js), CHUNK_JSON) + js
    if bn:
        out += struct.pack("<II", len(bn), CHUNK_BIN) + bn
    Path(path).write_bytes(bytes(out))


def read_glb(path: Path) -> tuple[dict, bytes]:
    """Parse a GLB file into (gltf JSON dict, BIN chunk bytes)."""
    data = Path(path).read_bytes()
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != GLB_MAGIC or version != 2:
        raise ValueError(f"{path}: not a glTF 2.0 binary")
    off, gltf, bin_data = 12, None, b""
    while off < min(total, len(data)):
        length, ctype = struct.unpack_from("<II", data, off)
        chunk = data[off + 8 : off + 8 + length]
        if ctype == CHUNK_JSON:
            gltf = json.loads(chunk.decode("utf-8"))
        elif ctype == CHUNK_BIN and not bin_data:
            bin_data = chunk
        off += 8 + length
    if gltf is None:
        raise ValueError(f"{path}: no JSON chunk")
    return gltf, bin_data


def patch_glb_json(path: Path, fn) -> dict:
    """Load a GLB, let fn(gltf) edit its JSON in place, write it back. Returns the JSON.

    The BIN chunk is kept byte for byte (so this works on GLBs written by
    trimesh or any other exporter)."""
    gltf, bin_data = read_glb(path)
    fn(gltf)
    if "buffers" in gltf and gltf["buffers"]:
        # keep the declared length (the BIN chunk may carry padding)
        bin_data = bin_data[: gltf["buffers"][0]["byteLength"]]
    write_glb(path, gltf, bin_data)
    return gltf


def add_emissive_strength(path: Path, strengths: dict[str, float]) -> None:
    """Post-process: KHR_materials_emissive_strength on the named materials."""
    ext = "KHR_materials_emissive_strength"

    def fn(gltf):
        found = set()
        for mat in gltf.get("materials", []):
            name = mat.get("name")
            if name in strengths:
                mat.setdefault("extensions", {})[ext] = {"emissiveStrength": float(strengths[name])}
                found.add(name)
        missing = set(strengths) - found
        if missing:
            raise KeyError(f"materials not found: {sorted(missing)}")
        used = gltf.setdefault("extensionsUsed", [])
        if ext not in used:
            used.append(ext)

    patch_glb_json(path, fn)
