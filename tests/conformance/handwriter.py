"""The hand writer: glTF 2.0 JSON written as dicts, buffers packed with `struct` (no numpy
`tobytes`, no glTF library), saved as .glb, as .gltf + external .bin (and image files), or as
.gltf with data URIs. Independent of baker/ and of every glTF library."""

from __future__ import annotations

import base64
import json
import struct
from pathlib import Path

# glTF componentType -> (struct code, bytes)
BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
COMPONENT = {BYTE: ("b", 1), UNSIGNED_BYTE: ("B", 1), SHORT: ("h", 2), UNSIGNED_SHORT: ("H", 2),
             UNSIGNED_INT: ("I", 4), FLOAT: ("f", 4)}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963


def pack(values, ctype: int) -> bytes:
    """Flat list of numbers -> little-endian bytes of componentType `ctype`."""
    code, _ = COMPONENT[ctype]
    flat = [float(v) if ctype == FLOAT else int(v) for v in values]
    return struct.pack(f"<{len(flat)}{code}", *flat)


def flatten(rows) -> list:
    out = []
    for r in rows:
        if hasattr(r, "__len__"):  # lists, tuples, numpy rows
            out.extend(flatten(list(r)))
        else:
            out.append(r)
    return out


class Gltf:
    """A glTF document under construction with one binary buffer."""

    def __init__(self) -> None:
        self.doc: dict = {"asset": {"version": "2.0", "generator": "dirlight conformance hand writer"}}
        self.bin = bytearray()
        self.files: dict[str, bytes] = {}  # external files (images) written beside the .gltf

    def _add(self, key: str, item: dict) -> int:
        items = self.doc.setdefault(key, [])
        items.append(item)
        return len(items) - 1

    def raw_view(self, data: bytes, stride: int | None = None, target: int | None = None) -> int:
        while len(self.bin) % 4:
            self.bin.append(0)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if stride:
            view["byteStride"] = stride
        if target:
            view["target"] = target
        self.bin.extend(data)
        return self._add("bufferViews", view)

    def accessor(self, rows, kind: str, ctype: int = FLOAT, normalized: bool = False, target: int | None = None,
                 minmax: bool = False) -> int:
        """rows: list of tuples (or scalars) -> a tightly packed accessor in its own bufferView."""
        flat = flatten(rows)
        data = pack(flat, ctype)
        view = self.raw_view(data, target=target)
        acc = {"bufferView": view, "componentType": ctype, "count": len(flat) // WIDTH[kind], "type": kind}
        if normalized:
            acc["normalized"] = True
        if minmax:
            w = WIDTH[kind]
            cols = [flat[i::w] for i in range(w)]
            acc["min"] = [min(c) for c in cols]
            acc["max"] = [max(c) for c in cols]
        return self._add("accessors", acc)

    def add_accessor(self, acc: dict) -> int:
        return self._add("accessors", acc)

    def mesh(self, primitives: list[dict], name: str | None = None) -> int:
        m = {"primitives": primitives}
        if name:
            m["name"] = name
        return self._add("meshes", m)

    def node(self, **kw) -> int:
        return self._add("nodes", kw)

    def material(self, **kw) -> int:
        return self._add("materials", kw)

    def scene(self, nodes: list[int], default: bool = True) -> int:
        i = self._add("scenes", {"nodes": nodes})
        if default:
            self.doc["scene"] = i
        return i

    def texture_png(self, png: bytes, where: str = "buffer", name: str = "tex.png") -> int:
        """An image + sampler-less texture; where = "buffer" (a bufferView), "file" (an external
        file `name` beside the .gltf) or "datauri"."""
        if where == "buffer":
            img = {"bufferView": self.raw_view(png), "mimeType": "image/png"}
        elif where == "file":
            self.files[name] = png
            img = {"uri": name}
        else:
            img = {"uri": "data:image/png;base64," + base64.b64encode(png).decode()}
        image = self._add("images", img)
        return self._add("textures", {"source": image})

    def extension(self, name: str, required: bool = False) -> None:
        used = self.doc.setdefault("extensionsUsed", [])
        if name not in used:
            used.append(name)
        if required:
            req = self.doc.setdefault("extensionsRequired", [])
            if name not in req:
                req.append(name)

    # ------------------------------------------------------------ output
    def _finish(self, uri: str | None) -> dict:
        doc = json.loads(json.dumps(self.doc))
        if self.bin:
            buf = {"byteLength": len(self.bin)}
            if uri is not None:
                buf["uri"] = uri
            doc["buffers"] = [buf]
        return doc

    def write_glb(self, path: Path, bin_override: bytes | None = None) -> Path:
        """.glb; bin_override replaces the BIN chunk's payload (for truncated-buffer cases)."""
        doc = self._finish(None)
        js = json.dumps(doc).encode()
        js += b" " * (-len(js) % 4)
        payload = bytes(self.bin) if bin_override is None else bin_override
        chunks = struct.pack("<II", len(js), 0x4E4F534A) + js
        if payload or self.bin:
            pad = payload + b"\0" * (-len(payload) % 4)
            chunks += struct.pack("<II", len(pad), 0x004E4942) + pad
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(chunks)) + chunks)
        return path

    def write_gltf(self, path: Path, bin_name: str | None = None) -> Path:
        """.gltf with an external .bin (bin_name, default PATH.bin) and external image files."""
        path.parent.mkdir(parents=True, exist_ok=True)
        bin_name = bin_name or path.with_suffix(".bin").name
        doc = self._finish(bin_name if self.bin else None)
        if self.bin:
            (path.parent / bin_name).write_bytes(bytes(self.bin))
        for name, data in self.files.items():
            (path.parent / name).write_bytes(data)
        path.write_text(json.dumps(doc, indent=1))
        return path

    def write_datauri(self, path: Path) -> Path:
        """.gltf with the buffer (and images) embedded as base64 data URIs."""
        path.parent.mkdir(parents=True, exist_ok=True)
        uri = "data:application/octet-stream;base64," + base64.b64encode(bytes(self.bin)).decode()
        path.write_text(json.dumps(self._finish(uri if self.bin else None)))
        return path
