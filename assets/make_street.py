#!/usr/bin/env python3
"""Generate the `street` scene: a modular street corner, written the way another tool's exporter would.

    python assets/make_street.py            # writes assets/scenes/street/{street.glb,scene.toml}

A shipped scene that the project's own writer (assets/make_scenes.py) did not make, so that the
loader is measured on the habits of other exporters rather than on ours. This
script shares no code with make_scenes.py: the glTF goes through pygltflib, and it has what
artists' files have and ours never had:

  * materials without a `name`; metallicFactor 0 written on every dielectric, as exporters do,
    and absent (the glTF default, 1) on the one genuinely metal part, the lamp posts' iron;
  * box pieces (wall modules, window and door frames, cornices, posts, crates, lamp posts) and
    the ground quad without NORMAL: glTF 2.0 §3.7.2.1 says the client computes flat normals. The
    untextured ones share 8 vertices per box, so a loader that does not split them shades them
    like spheres;
  * a picket fence and two shrubs as quads with an RGBA texture: alphaMode MASK, alphaCutoff 0.5,
    doubleSided true (these quads do carry NORMAL, as foliage cards do);
  * one mesh, the low garden wall, with its own TEXCOORD_1 lightmap layout: one chart per face,
    all at one texel scale, not overlapping, inside [0, 1], PAD_UV apart and from the border;
    it is placed by one node only (instances of it would share one lightmap region);
  * parts instanced by several nodes with TRS: wall, window and door modules (the west facade's
    turned 90 degrees), posts (one turned 45 degrees), lamp posts, crates (turned, stacked, one
    non-uniformly scaled, one mirrored by a negative scale), and a mirrored door module;
  * the ground's texture tiled by KHR_texture_transform (scale), listed in extensionsUsed.

Conventions: metres, +Y up, triangles counter-clockwise seen from the front; TEXCOORD_n in glTF's
convention (origin at the image's top-left). Every solid that rests on or abuts another reaches
into it by OVERLAP, as in the other scenes, so no two faces lie on each other; modules in a row
share their edges exactly (same vertex positions after the transforms).
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np
import pygltflib as g
from PIL import Image

HERE = Path(__file__).resolve().parent
OUT_DIR = HERE / "scenes" / "street"
TEX_RES = 256  # texture width and height, pixels
OVERLAP = 0.03  # metres solids reach into what they rest on or abut
STOREY = 3.2  # metres between floor levels of the facades
MODULE_W = 2.0  # width of a facade module, metres
MODULE_D = 0.4  # depth of a facade module, metres
# TEXCOORD_1 gap between charts and to the border, UV units: baker/lightmapuv.py needs 2-4 texels
# between charts; 0.1 passes its check from 4 texels/m (draft, 35 px) up (70 px at the scene's 8)
PAD_UV = 0.1

SUN_DIRECTION = [-0.5, 0.6, 0.5]  # towards the sun: south-west; the west facade is in shade and shades the street
SUN_IRRADIANCE = [3.0, 2.8, 2.5]
SKY_RADIANCE = [0.25, 0.32, 0.45]

FLOAT, USHORT, UINT = 5126, 5123, 5125
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
LINEAR, LINEAR_MIPMAP_LINEAR, REPEAT, CLAMP = 9729, 9987, 10497, 33071


# ---------------------------------------------------------------- textures (sRGB PNG)
def srgb8(linear: np.ndarray) -> np.ndarray:
    c = np.clip(linear, 0.0, 1.0)
    s = np.where(c <= 0.0031308, 12.92 * c, 1.055 * c ** (1 / 2.4) - 0.055)
    return np.round(s * 255).astype(np.uint8)


def png(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr).save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def smooth_noise(rng: np.random.Generator, n: int, cells: int) -> np.ndarray:
    """Tileable value noise in [0, 1]: a cells x cells random grid, bilinear, periodic."""
    grid = rng.random((cells, cells))
    x = np.arange(n) * cells / n
    i0 = np.floor(x).astype(int)
    f = x - i0
    f = f * f * (3 - 2 * f)
    i1 = (i0 + 1) % cells
    rows = grid[i0] * (1 - f)[:, None] + grid[i1] * f[:, None]
    return rows[:, i0] * (1 - f)[None, :] + rows[:, i1] * f[None, :]


def tex_cobbles(rng) -> np.ndarray:
    """Grey-brown setts in running rows, darker joints; one tile = 2 m of street."""
    n = TEX_RES
    y, x = np.mgrid[0:n, 0:n] / n
    rows = 8
    r = np.floor(y * rows)
    xs = x * 5 + 0.5 * (r % 2)
    fx, fy = xs % 1.0, (y * rows) % 1.0
    joint = np.minimum(np.minimum(fx, 1 - fx) * 2.2, np.minimum(fy, 1 - fy) * 1.4)
    stone = np.clip(joint * 12, 0, 1)
    cell = (np.floor(xs) * 7 + r * 13) % 11 / 11.0
    tone = 0.20 + 0.08 * cell + 0.05 * smooth_noise(rng, n, 32)
    rgb = tone[..., None] * np.array([1.0, 0.94, 0.85])
    rgb = rgb * stone[..., None] + (1 - stone[..., None]) * np.array([0.07, 0.065, 0.06])
    return srgb8(rgb)


def tex_plaster(rng) -> np.ndarray:
    """Warm lime plaster, blotchy; one tile = 2 m."""
    n = TEX_RES
    v = 0.6 * smooth_noise(rng, n, 8) + 0.4 * smooth_noise(rng, n, 32)
    rgb = (0.48 + 0.12 * v)[..., None] * np.array([1.0, 0.82, 0.62])
    return srgb8(rgb)


def tex_planks(rng) -> np.ndarray:
    """Horizontal boards with a stencil bar at the top left (so a mirrored crate reads mirrored)."""
    n = TEX_RES
    y, x = np.mgrid[0:n, 0:n] / n
    board = np.floor(y * 5)
    fy = (y * 5) % 1.0
    grain = 0.5 + 0.5 * np.sin(2 * math.pi * (x * 3 + 0.3 * smooth_noise(rng, n, 16) + board * 0.37) * 4)
    tone = 0.36 + 0.06 * ((board * 5) % 3) / 2 + 0.05 * grain
    tone = np.where(np.minimum(fy, 1 - fy) < 0.04, 0.12, tone)
    rgb = tone[..., None] * np.array([1.0, 0.72, 0.45])
    mark = (x > 0.1) & (x < 0.45) & (y > 0.08) & (y < 0.14)
    rgb[mark] = [0.05, 0.05, 0.05]
    return srgb8(rgb)


def tex_fence() -> np.ndarray:
    """RGBA pickets for one 2 m x 1.4 m panel: 5 pickets 0.2 m wide with 0.2 m gaps, pointed tops,
    two rails; alpha 0 in the gaps (row 0 = top of the panel, glTF's v = 0)."""
    n = TEX_RES
    v, u = (np.mgrid[0:n, 0:n] + 0.5) / n
    xm, ym = u * 2.0, (1 - v) * 1.4  # metres across the panel, up from its bottom
    c = (xm % 0.4) - 0.2  # metres from the middle of the nearest picket
    picket = (np.abs(c) < 0.1) & (ym < 1.25 + 0.15 * (1 - np.abs(c) / 0.1))
    rail = (np.abs(ym - 0.3) < 0.05) | (np.abs(ym - 1.0) < 0.05)
    solid = picket | rail
    rgba = np.zeros((n, n, 4), np.uint8)
    rgba[..., :3] = srgb8(np.where(rail[..., None], [0.55, 0.56, 0.52], [0.62, 0.63, 0.60]))
    rgba[..., 3] = np.where(solid, 255, 0)
    return rgba


def tex_leaves(rng) -> np.ndarray:
    """RGBA shrub card: a rounded mass of leaf blobs with holes between them, a stem below."""
    n = TEX_RES
    v, u = (np.mgrid[0:n, 0:n] + 0.5) / n
    cov = np.zeros((n, n))
    for _ in range(140):
        cx, cy = rng.normal(0.5, 0.17), rng.normal(0.42, 0.15)
        rad = rng.uniform(0.03, 0.06)
        cov = np.maximum(cov, 1 - np.hypot(u - cx, (v - cy) * 1.3) / rad)
    inside = np.hypot(u - 0.5, (v - 0.45) * 1.1) < 0.42
    leaf = (cov > 0.0) & inside
    stem = (np.abs(u - 0.5) < 0.02) & (v > 0.6)
    tone = 0.18 + 0.10 * smooth_noise(rng, n, 16)
    rgb = tone[..., None] * np.array([0.55, 1.0, 0.35])
    rgb[stem] = [0.20, 0.13, 0.07]
    rgba = np.zeros((n, n, 4), np.uint8)
    rgba[..., :3] = srgb8(rgb)
    rgba[..., 3] = np.where(leaf | stem, 255, 0)
    return rgba


# ---------------------------------------------------------------- pieces (local coordinates)
# Box faces: outward normal axis, sign, and the two in-face axes (u axis, v axis) picked so that
# (u x v) points out: triangles (0,1,2), (0,2,3) of the corners below are counter-clockwise.
_FACES = [(0, +1, 2, 1), (0, -1, 2, 1), (1, +1, 0, 2), (1, -1, 0, 2), (2, +1, 0, 1), (2, -1, 0, 1)]


def _face_quad(lo, hi, axis, sign, a, b):
    """4 corners of a box face, counter-clockwise seen from outside, and (s, t) metres in-face."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    p = np.empty((4, 3))
    p[:, axis] = hi[axis] if sign > 0 else lo[axis]
    st = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    for k, (s, t) in enumerate(st):
        p[k, a] = lo[a] + s * (hi[a] - lo[a])
        p[k, b] = lo[b] + t * (hi[b] - lo[b])
    n = np.zeros(3)
    n[axis] = sign
    if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), n) < 0:
        p = p[[0, 3, 2, 1]]
    return p


class Prim:
    """One primitive being built: positions, optional uv0 / uv1 / normals, triangles, a material."""

    def __init__(self, material: int, textured: bool, normals: bool = False):
        self.material, self.textured, self.with_normals = material, textured, normals
        self.P, self.UV, self.N, self.T = [], [], [], []
        self.UV1: list | None = None

    def _add(self, pts, uv=None, n=None, tris=((0, 1, 2), (0, 2, 3))):
        base = sum(len(p) for p in self.P)
        self.P.append(np.asarray(pts, float))
        if uv is not None:
            self.UV.append(np.asarray(uv, float))
        if n is not None:
            self.N.append(np.tile(n, (len(pts), 1)))
        self.T.append(np.asarray(tris, int) + base)

    def box(self, lo, hi, tile=1.0):
        """A closed box. Textured: 24 vertices, each face mapped in metres / tile with the image
        upright on walls. Untextured: 8 shared corners (what an exporter writes for a cube that
        has neither normals nor UVs)."""
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        if not self.textured:
            c = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            tris = []
            for axis, sign, a, b in _FACES:
                quad = _face_quad(lo, hi, axis, sign, a, b)
                idx = [int(np.argmin(np.abs(c - q).sum(1))) for q in quad]
                tris += [(idx[0], idx[1], idx[2]), (idx[0], idx[2], idx[3])]
            self._add(c, tris=tris)
            return
        for axis, sign, a, b in _FACES:
            quad = _face_quad(lo, hi, axis, sign, a, b)
            n = np.zeros(3)
            n[axis] = sign
            # image "up" is +Y on vertical faces, -Z on horizontal ones; "right" = up x n
            up = np.array([0.0, 1.0, 0.0]) if axis != 1 else np.array([0.0, 0.0, -1.0])
            right = np.cross(up, n)
            uv = np.stack([quad @ right / tile, -(quad @ up) / tile], axis=1)
            self._add(quad, uv)

    def quad(self, corners, uv, normal):
        self._add(corners, uv, np.asarray(normal, float))

    def arrays(self):
        P = np.concatenate(self.P).astype(np.float32)
        T = np.concatenate(self.T).astype(np.uint32)
        UV = np.concatenate(self.UV).astype(np.float32) if self.UV else None
        N = np.concatenate(self.N).astype(np.float32) if self.N else None
        return P, T, UV, N


# ---------------------------------------------------------------- the writer (pygltflib)
class Writer:
    def __init__(self):
        self.gltf = g.GLTF2(asset=g.Asset(generator="make_street.py via pygltflib", version="2.0"),
                            scene=0, scenes=[g.Scene(nodes=[])])
        self.blob = bytearray()

    def _view(self, data: bytes, target=None) -> int:
        while len(self.blob) % 4:
            self.blob += b"\0"
        self.gltf.bufferViews.append(g.BufferView(buffer=0, byteOffset=len(self.blob), byteLength=len(data),
                                                  target=target))
        self.blob += data
        return len(self.gltf.bufferViews) - 1

    def _accessor(self, arr: np.ndarray, ctype: int, typ: str, target: int, minmax: bool = False) -> int:
        view = self._view(arr.tobytes(), target)
        acc = g.Accessor(bufferView=view, componentType=ctype, count=len(arr), type=typ)
        if minmax:
            acc.min = [float(x) for x in arr.min(0)]
            acc.max = [float(x) for x in arr.max(0)]
        self.gltf.accessors.append(acc)
        return len(self.gltf.accessors) - 1

    def texture(self, image: np.ndarray, clamp: bool = False) -> int:
        view = self._view(png(image))
        self.gltf.images.append(g.Image(bufferView=view, mimeType="image/png"))
        wrap = CLAMP if clamp else REPEAT
        self.gltf.samplers.append(g.Sampler(magFilter=LINEAR, minFilter=LINEAR_MIPMAP_LINEAR, wrapS=wrap, wrapT=wrap))
        self.gltf.textures.append(g.Texture(source=len(self.gltf.images) - 1, sampler=len(self.gltf.samplers) - 1))
        return len(self.gltf.textures) - 1

    def material(self, color=(1.0, 1.0, 1.0), roughness=0.9, metallic: float | None = 0.0, texture=None,
                 transform=None, mask=False) -> int:
        """An unnamed material. metallic None leaves metallicFactor out (glTF default 1)."""
        info = None
        if texture is not None:
            info = g.TextureInfo(index=texture)
            if transform is not None:
                info.extensions = {"KHR_texture_transform": transform}
        pbr = g.PbrMetallicRoughness(baseColorFactor=[*map(float, color), 1.0], metallicFactor=metallic,
                                     roughnessFactor=float(roughness), baseColorTexture=info)
        mat = g.Material(pbrMetallicRoughness=pbr)
        if mask:
            mat.alphaMode, mat.alphaCutoff, mat.doubleSided = "MASK", 0.5, True
        self.gltf.materials.append(mat)
        return len(self.gltf.materials) - 1

    def mesh(self, name: str, prims: list[Prim], uv1: np.ndarray | None = None) -> int:
        out = []
        for k, pr in enumerate(prims):
            P, T, UV, N = pr.arrays()
            attrs = g.Attributes(POSITION=self._accessor(P, FLOAT, "VEC3", ARRAY_BUFFER, minmax=True))
            if N is not None:
                attrs.NORMAL = self._accessor(N, FLOAT, "VEC3", ARRAY_BUFFER)
            if UV is not None:
                attrs.TEXCOORD_0 = self._accessor(UV, FLOAT, "VEC2", ARRAY_BUFFER)
            if uv1 is not None and k == 0:
                attrs.TEXCOORD_1 = self._accessor(uv1.astype(np.float32), FLOAT, "VEC2", ARRAY_BUFFER)
            small = T.max() < 65536
            idx = T.reshape(-1).astype(np.uint16 if small else np.uint32)
            out.append(g.Primitive(attributes=attrs, material=pr.material, mode=4,
                                   indices=self._accessor(idx, USHORT if small else UINT, "SCALAR",
                                                          ELEMENT_ARRAY_BUFFER)))
        self.gltf.meshes.append(g.Mesh(name=name, primitives=out))
        return len(self.gltf.meshes) - 1

    def node(self, name: str, mesh: int, t=(0, 0, 0), yaw_deg=0.0, s=(1, 1, 1)) -> int:
        h = math.radians(yaw_deg) / 2  # quaternion (x, y, z, w) of a turn about +Y
        n = g.Node(name=name, mesh=mesh, translation=[float(x) for x in t],
                   rotation=[0.0, math.sin(h), 0.0, math.cos(h)], scale=[float(x) for x in s])
        self.gltf.nodes.append(n)
        self.gltf.scenes[0].nodes.append(len(self.gltf.nodes) - 1)
        return len(self.gltf.nodes) - 1

    def save(self, path: Path) -> None:
        used = sorted({e for m in self.gltf.materials for e in _texture_extensions(m)})
        if used:
            self.gltf.extensionsUsed = used
        self.gltf.buffers = [g.Buffer(byteLength=len(self.blob))]
        self.gltf.set_binary_blob(bytes(self.blob))
        self.gltf.save_binary(str(path))


def _texture_extensions(m: g.Material):
    info = m.pbrMetallicRoughness.baseColorTexture if m.pbrMetallicRoughness else None
    return list(info.extensions) if info is not None and info.extensions else []


# ---------------------------------------------------------------- TEXCOORD_1 layout
def garden_wall(length: float, height: float, depth: float, material: int, tile: float):
    """A low wall box (x in [0, length], y in [-OVERLAP, height], z in [-depth/2, depth/2]) with
    24 vertices and its own lightmap layout: each face one chart, shelf-packed at one scale."""
    pr = Prim(material, textured=True)
    lo, hi = np.array([0.0, -OVERLAP, -depth / 2]), np.array([length, height, depth / 2])
    pr.box(lo, hi, tile)
    # faces in Prim.box's order (_FACES); their extents in metres along (a, b)
    sizes = [(hi[a] - lo[a], hi[b] - lo[b]) for _, _, a, b in _FACES]
    order = sorted(range(6), key=lambda i: -sizes[i][1])
    # shelves: fill rows left to right in metres, then scale everything by one factor
    width = max(w for w, _ in sizes)
    pad_m = 0.0  # found below: padding in metres at the final scale
    for _ in range(20):  # pad depends on the scale and the scale on the pad: iterate
        x = y = row_h = 0.0
        place = {}
        for i in order:
            w, h = sizes[i]
            if x > 0 and x + w + pad_m > width + 1e-9:
                x, y, row_h = 0.0, y + row_h + pad_m, 0.0
            place[i] = (x, y)
            x += w + pad_m
            row_h = max(row_h, h)
        extent = max(width, y + row_h)
        scale = (1 - 2 * PAD_UV) / extent
        new_pad = PAD_UV / scale
        if abs(new_pad - pad_m) < 1e-9:
            break
        pad_m = new_pad
    uv1 = []
    for i, (axis, sign, a, b) in enumerate(_FACES):
        quad = _face_quad(lo, hi, axis, sign, a, b)
        s = (quad[:, a] - lo[a]) * scale + PAD_UV + place[i][0] * scale
        t = (quad[:, b] - lo[b]) * scale + PAD_UV + place[i][1] * scale
        uv1.append(np.stack([s, 1.0 - t], axis=1))  # glTF v grows downwards
    return pr, np.concatenate(uv1)


def check_uv1(uv1: np.ndarray, min_gap: float) -> None:
    """The layout is inside [min_gap, 1 - min_gap] and its face charts are min_gap apart."""
    assert uv1.min() >= min_gap - 1e-6 and uv1.max() <= 1 - min_gap + 1e-6, (uv1.min(), uv1.max())
    boxes = [(uv1[k:k + 4].min(0), uv1[k:k + 4].max(0)) for k in range(0, len(uv1), 4)]
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            gap = np.maximum(boxes[i][0] - boxes[j][1], boxes[j][0] - boxes[i][1]).max()
            assert gap >= min_gap - 1e-6, (i, j, gap)


# ---------------------------------------------------------------- the scene
def build() -> tuple[Writer, dict]:
    rng = np.random.default_rng(12)
    w = Writer()
    t_cobble = w.texture(tex_cobbles(rng))
    t_plaster = w.texture(tex_plaster(rng))
    t_planks = w.texture(tex_planks(rng))
    t_fence = w.texture(tex_fence(), clamp=True)
    t_leaves = w.texture(tex_leaves(rng), clamp=True)

    m_ground = w.material(texture=t_cobble, roughness=0.95, transform={"scale": [10.0, 10.0]})
    m_plaster = w.material(texture=t_plaster, roughness=0.9)
    m_plaster_b = w.material(color=(0.75, 0.85, 0.95), texture=t_plaster, roughness=0.9)
    m_stone = w.material(color=(0.52, 0.50, 0.46), roughness=0.8)
    m_curb = w.material(color=(0.40, 0.40, 0.39), roughness=0.9)
    m_glass = w.material(color=(0.04, 0.05, 0.06), roughness=0.25)
    m_door = w.material(color=(0.18, 0.08, 0.05), roughness=0.6)
    m_wood = w.material(texture=t_planks, roughness=0.8)
    m_iron = w.material(color=(0.30, 0.30, 0.31), roughness=0.55, metallic=None)  # metal: factor absent
    m_concrete = w.material(color=(0.45, 0.44, 0.42), roughness=0.95)
    m_fence = w.material(texture=t_fence, roughness=0.8, mask=True)
    m_leaves = w.material(texture=t_leaves, roughness=0.9, mask=True)
    m_wall = w.material(texture=t_cobble, color=(1.3, 1.25, 1.2), roughness=0.9)

    # ground: one 20 m x 20 m quad without NORMAL (a slab's hidden underside would only cost
    # texels); UV0 in [0, 1] over it, image up = -z, tiled 10x by KHR_texture_transform
    ground = Prim(m_ground, textured=True)
    ground._add([[-10, 0, 10], [10, 0, 10], [10, 0, -10], [-10, 0, -10]], [[0, 1], [1, 1], [1, 0], [0, 0]])
    walk = Prim(m_curb, textured=False)
    walk.box((-6.4, -OVERLAP, -6.05), (10.0, 0.12, -4.6))
    walk.box((-6.05, -OVERLAP, -6.05), (-4.6, 0.15, 10.0))  # a higher kerb: no coplanar tops

    # facade modules: local x in [0, 2], y in [0, STOREY + overlap], front face at z = 0
    hgt = STOREY + 2 * OVERLAP
    z0, z1 = -MODULE_D, 0.0

    def module(kind: str, plaster: int) -> int:
        pl = Prim(plaster, textured=True)
        parts = [Prim(m_stone, textured=False)]
        if kind == "wall":
            pl.box((0, 0, z0), (MODULE_W, hgt, z1), tile=2.0)
        elif kind == "window":
            pl.box((0, 0, z0), (0.5, hgt, z1), tile=2.0)
            pl.box((1.5, 0, z0), (2.0, hgt, z1), tile=2.0)
            pl.box((0.5 - OVERLAP, 0, z0), (1.5 + OVERLAP, 0.9, z1 - OVERLAP), tile=2.0)
            pl.box((0.5 - OVERLAP, 2.4, z0), (1.5 + OVERLAP, hgt, z1 - OVERLAP), tile=2.0)
            parts[0].box((0.4, 0.84, -0.3), (1.6, 0.94, 0.1))  # sill
            glass = Prim(m_glass, textured=False)
            glass.box((0.5 - OVERLAP, 0.9 - OVERLAP, -0.32), (1.5 + OVERLAP, 2.4 + OVERLAP, -0.24))
            parts.append(glass)
        else:  # door: off-centre opening, so the mirrored instance reads mirrored
            pl.box((0, 0, z0), (0.4, hgt, z1), tile=2.0)
            pl.box((1.4, 0, z0), (2.0, hgt, z1), tile=2.0)
            pl.box((0.4 - OVERLAP, 2.3, z0), (1.4 + OVERLAP, hgt, z1 - OVERLAP), tile=2.0)
            door = Prim(m_door, textured=False)
            door.box((0.4 - OVERLAP, 0, -0.3), (1.4 + OVERLAP, 2.3 + OVERLAP, -0.22))
            parts[0].box((0.3, 0.0, -0.25), (1.5, 0.2, 0.25))  # step
            parts.append(door)
        return w.mesh(f"Facade_{kind}", [pl, *(q for q in parts if q.P)])

    mods = {(k, p): module(k, m) for k in ("wall", "window", "door") for p, m in (("a", m_plaster), ("b", m_plaster_b))}
    cornice = Prim(m_stone, textured=False)
    cornice.box((0, 0, -MODULE_D - 0.05), (MODULE_W, 0.3, 0.3))
    mesh_cornice = w.mesh("Cornice", [cornice])

    # north facade (front at z = -6, facing +z): 8 modules from x = -6.4
    north = [["wall", "window", "door", "window", "window", "door", "window", "wall"],
             ["window", "window", "wall", "window", "window", "wall", "window", "window"]]
    for floor, row in enumerate(north):
        for i, kind in enumerate(row):
            x = -6.4 + MODULE_W * i
            y = floor * STOREY - OVERLAP
            if kind == "door" and i == 5:  # the second door is the first one mirrored
                w.node(f"N{floor}_{i}_mirrored", mods[(kind, "a")], t=(x + MODULE_W, y, -6.0), s=(-1, 1, 1))
            else:
                w.node(f"N{floor}_{i}", mods[(kind, "a")], t=(x, y, -6.0))
    for i in range(8):
        w.node(f"N_cornice_{i}", mesh_cornice, t=(-6.4 + MODULE_W * i, 2 * STOREY - OVERLAP, -6.0))

    # west facade (front at x = -6, facing +x): modules turned +90 degrees about Y, so local +x
    # runs along world -z; 7 modules from z = 8 - OVERLAP towards the corner, the last reaching
    # OVERLAP into the north facade
    west = [["window", "wall", "door", "window", "window", "door", "wall"],
            ["window", "window", "window", "wall", "window", "window", "window"]]
    for floor, row in enumerate(west):
        for i, kind in enumerate(row):
            z = 8.0 - OVERLAP - MODULE_W * i
            w.node(f"W{floor}_{i}", mods[(kind, "b")], t=(-6.0, floor * STOREY - OVERLAP, z), yaw_deg=90.0)
    for i in range(7):
        w.node(f"W_cornice_{i}", mesh_cornice, t=(-6.0, 2 * STOREY - OVERLAP, 8.0 - OVERLAP - MODULE_W * i),
               yaw_deg=90.0)
    w.node("Ground", w.mesh("Ground", [ground]))
    w.node("Sidewalks", w.mesh("Sidewalk", [walk]))

    # fence along z = 1 from x = -4.5 to 5.5: posts every 2 m, picket panels between (one missing: a gate)
    post = Prim(m_concrete, textured=False)
    post.box((-0.09, -OVERLAP, -0.09), (0.09, 1.55, 0.09))
    post.box((-0.13, 1.55 - OVERLAP, -0.13), (0.13, 1.65, 0.13))
    mesh_post = w.mesh("Post", [post])
    panel = Prim(m_fence, textured=True, normals=True)
    panel.quad([[0, 0.05, 0], [2, 0.05, 0], [2, 1.45, 0], [0, 1.45, 0]], [[0, 1], [1, 1], [1, 0], [0, 0]], [0, 0, 1])
    mesh_panel = w.mesh("FencePanel", [panel])
    posts_x = [-4.5, -2.5, -0.5, 1.5, 3.5, 5.5]
    for i, x in enumerate(posts_x):
        w.node(f"Post_{i}", mesh_post, t=(x, 0, 1.0), yaw_deg=45.0 if i == 2 else 0.0)
    for i, x in enumerate(posts_x[:-1]):
        if i == 3:
            continue  # the gate
        w.node(f"Fence_{i}", mesh_panel, t=(x, 0, 1.0))

    # shrubs: two crossed cards, 1.3 m wide and tall, planted south of the fence
    shrub = Prim(m_leaves, textured=True, normals=True)
    for ang in (0.0, 90.0):
        c, s = math.cos(math.radians(ang)), math.sin(math.radians(ang))
        ax = np.array([c, 0, -s]) * 0.65
        q = [-ax, ax, ax + [0, 1.3, 0], -ax + [0, 1.3, 0]]
        q = [np.asarray(p) + [0, -0.02, 0] for p in q]
        shrub.quad(q, [[0, 1], [1, 1], [1, 0], [0, 0]], np.cross(ax, [0, 1, 0]) / 0.65)
    mesh_shrub = w.mesh("Shrub", [shrub])
    w.node("Shrub_0", mesh_shrub, t=(-3.0, 0, 3.0), yaw_deg=20.0)
    w.node("Shrub_1", mesh_shrub, t=(0.7, 0, 3.2), yaw_deg=-35.0, s=(1.2, 1.1, 1.2))

    # the low garden wall with its own TEXCOORD_1 (one node)
    wall_prim, uv1 = garden_wall(5.0, 0.9, 0.35, m_wall, tile=1.0)
    check_uv1(uv1, PAD_UV)
    w.node("GardenWall", w.mesh("GardenWall", [wall_prim], uv1=uv1), t=(-4.0, 0, 5.0))

    # crates: turned, stacked, squashed, mirrored
    crate = Prim(m_wood, textured=True)
    crate.box((-0.35, 0, -0.35), (0.35, 0.7, 0.35), tile=0.7)
    mesh_crate = w.mesh("Crate", [crate])
    top = 0.12 - OVERLAP
    w.node("Crate_0", mesh_crate, t=(2.4, top, -5.25), yaw_deg=10.0)
    w.node("Crate_1_mirrored", mesh_crate, t=(3.25, top, -5.2), yaw_deg=-25.0, s=(-1, 1, 1))
    w.node("Crate_2_stacked", mesh_crate, t=(2.45, top + 0.7 - OVERLAP, -5.25), yaw_deg=35.0)
    w.node("Crate_3_squashed", mesh_crate, t=(-1.5, -OVERLAP, -2.5), yaw_deg=60.0, s=(1.4, 0.6, 1.0))

    # lamp posts: concrete foot, iron pole, arm and lantern box
    foot = Prim(m_concrete, textured=False)
    foot.box((-0.2, -OVERLAP, -0.2), (0.2, 0.4, 0.2))
    iron = Prim(m_iron, textured=False)
    iron.box((-0.06, 0.4 - OVERLAP, -0.06), (0.06, 3.6, 0.06))
    iron.box((-0.04, 3.45, -0.04), (0.04, 3.53, 0.7))
    iron.box((-0.15, 3.2, 0.55), (0.15, 3.5, 0.85))
    mesh_lamp = w.mesh("LampPost", [foot, iron])
    for i, x in enumerate((-3.4, 1.6, 7.6)):  # between facade modules
        w.node(f"Lamp_{i}", mesh_lamp, t=(x, 0.12 - OVERLAP, -4.9))
    w.node("Lamp_3", mesh_lamp, t=(-4.9, 0.15 - OVERLAP, 4.5), yaw_deg=90.0)

    # bollards along the west sidewalk (instances of one box)
    bollard = Prim(m_stone, textured=False)
    bollard.box((-0.12, -OVERLAP, -0.12), (0.12, 0.8, 0.12))
    mesh_bollard = w.mesh("Bollard", [bollard])
    for i, z in enumerate((-2.0, 0.0, 2.0, 6.5)):
        w.node(f"Bollard_{i}", mesh_bollard, t=(-4.9, 0.15 - OVERLAP, z), yaw_deg=15.0 * i)

    toml = {
        "geometry": "street.glb",
        "sun": {"direction": SUN_DIRECTION, "irradiance": SUN_IRRADIANCE, "angular_diameter_deg": 1.0},
        "sky": {"radiance": SKY_RADIANCE},
        "bake": {"texel_density": 8.0, "samples": 256, "bounces": 6, "lightmap_uv": "auto"},
        "render": {"size": [320, 240], "exposure": 1.0},
        "camera": [
            {"name": "street", "position": [7.5, 1.7, 7.0], "target": [-2.0, 1.2, -3.0], "fov_y_deg": 60.0},
            {"name": "fence", "position": [2.5, 1.6, -3.6], "target": [-0.5, 0.3, 1.5], "fov_y_deg": 65.0},
            {"name": "overview", "position": [12.0, 11.0, 11.0], "target": [-1.0, 0.5, -1.0], "fov_y_deg": 55.0},
        ],
    }
    return w, toml


def _tv(v) -> str:
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_tv(x) for x in v) + "]"
    return repr(round(float(v), 6)) if isinstance(v, float) else str(v)


def write_toml(path: Path, doc: dict) -> None:
    lines = ["# street: a modular street corner exported by another writer (pygltflib): unnamed materials,",
             "# boxes without normals, an alpha-masked fence and shrubs, one TEXCOORD_1 layout, instanced nodes",
             "# GENERATED by assets/make_street.py -- edit that script and re-run it, not this file.", "",
             f"geometry = {_tv(doc['geometry'])}"]
    for section in ("sun", "sky", "bake", "render"):
        lines += ["", f"[{section}]"] + [f"{k} = {_tv(v)}" for k, v in doc[section].items()]
    for cam in doc["camera"]:
        lines += ["", "[[camera]]"] + [f"{k} = {_tv(v)}" for k, v in cam.items()]
    path.write_text("\n".join(lines) + "\n")


# ---------------------------------------------------------------- independent reading + preview
def world_triangles(path: Path) -> list[dict]:
    """The file read back with pygltflib alone (not baker/scene.py): per placed primitive the
    world positions (T, 3, 3) counter-clockwise, flat or given normals, uv0 / uv1 per corner, the
    material dict. TRS only (this file has no matrices or hierarchy)."""
    gl = g.GLTF2().load_binary(str(path))
    blob = gl.binary_blob()

    def read(i):
        a = gl.accessors[i]
        v = gl.bufferViews[a.bufferView]
        dt = {FLOAT: np.float32, USHORT: np.uint16, UINT: np.uint32}[a.componentType]
        k = {"SCALAR": 1, "VEC2": 2, "VEC3": 3}[a.type]
        return np.frombuffer(blob, dt, a.count * k, v.byteOffset + (a.byteOffset or 0)).reshape(a.count, k)

    out = []
    for node in gl.nodes:
        x, y, z, qw = node.rotation
        R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * qw), 2 * (x * z + y * qw)],
                      [2 * (x * y + z * qw), 1 - 2 * (x * x + z * z), 2 * (y * z - x * qw)],
                      [2 * (x * z - y * qw), 2 * (y * z + x * qw), 1 - 2 * (x * x + y * y)]])
        M = R * np.asarray(node.scale)[None, :]
        for prim in gl.meshes[node.mesh].primitives:
            idx = read(prim.indices).reshape(-1, 3).astype(int)
            if np.linalg.det(M) < 0:
                idx = idx[:, [0, 2, 1]]
            P = read(prim.attributes.POSITION) @ M.T + np.asarray(node.translation)
            tri = P[idx]
            if prim.attributes.NORMAL is not None:
                N = read(prim.attributes.NORMAL) @ np.linalg.inv(M)
                N = (N / np.linalg.norm(N, axis=1, keepdims=True))[idx]
            else:
                fn = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
                N = np.repeat((fn / np.linalg.norm(fn, axis=1, keepdims=True))[:, None], 3, axis=1)
            uv0 = read(prim.attributes.TEXCOORD_0)[idx] if prim.attributes.TEXCOORD_0 is not None else None
            uv1 = read(prim.attributes.TEXCOORD_1)[idx] if prim.attributes.TEXCOORD_1 is not None else None
            out.append({"node": node.name, "tri": tri, "normal": N, "uv0": uv0, "uv1": uv1,
                        "material": gl.materials[prim.material], "gltf": gl})
    return out


def _texture_rgba(gl: g.GLTF2, index: int) -> np.ndarray:
    img = gl.images[gl.textures[index].source]
    v = gl.bufferViews[img.bufferView]
    data = gl.binary_blob()[v.byteOffset:v.byteOffset + v.byteLength]
    return np.asarray(Image.open(io.BytesIO(data)).convert("RGBA"), np.float32) / 255


def preview(folder: Path, out: Path, size=(160, 120), spp=32) -> None:
    """Quick Mitsuba renders of every camera from world_triangles (Lambert, mask, two-sided where
    the file says so), to look at the composition; not the accuracy reference."""
    import tomllib

    import mitsuba as mi

    mi.set_variant("scalar_rgb")
    doc = tomllib.loads((folder / "scene.toml").read_text())
    parts = world_triangles(folder / doc["geometry"])
    shapes = {}
    for k, p in enumerate(parts):
        mat = p["material"]
        pbr = mat.pbrMetallicRoughness
        col = np.asarray(pbr.baseColorFactor[:3], np.float32)
        info = pbr.baseColorTexture
        uv = p["uv0"]
        if info is not None:
            tex = _texture_rgba(p["gltf"], info.index)
            rgb = np.where(tex[..., :3] <= 0.04045, tex[..., :3] / 12.92, ((tex[..., :3] + 0.055) / 1.055) ** 2.4)
            refl = {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(rgb * col)), "raw": True}
            tr = (info.extensions or {}).get("KHR_texture_transform")
            if tr:
                uv = uv * np.asarray(tr.get("scale", [1, 1]), np.float32)
        else:
            refl = {"type": "rgb", "value": col.tolist()}
        bsdf = {"type": "diffuse", "reflectance": refl}
        if mat.doubleSided:
            bsdf = {"type": "twosided", "bsdf": bsdf}
        if mat.alphaMode == "MASK":
            cut = (tex[..., 3:4] >= mat.alphaCutoff).astype(np.float32)
            bsdf = {"type": "mask", "opacity": {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(cut)),
                                                "raw": True, "filter_type": "nearest"}, "bsdf": bsdf}
        n = len(p["tri"])
        props = mi.Properties()
        props["bsdf"] = mi.load_dict(bsdf)
        m = mi.Mesh(f"m{k}", 3 * n, n, has_vertex_normals=True, has_vertex_texcoords=uv is not None, props=props)
        params = mi.traverse(m)
        params["vertex_positions"] = p["tri"].astype(np.float32).ravel()
        params["vertex_normals"] = p["normal"].astype(np.float32).ravel()
        params["faces"] = np.arange(3 * n, dtype=np.uint32)
        if uv is not None:
            params["vertex_texcoords"] = uv.astype(np.float32).ravel()
        params.update()
        shapes[f"m{k}"] = m
    out.mkdir(parents=True, exist_ok=True)
    sun = doc["sun"]
    for cam in doc["camera"]:
        d = {"type": "scene", "integrator": {"type": "path", "max_depth": 8},
             "sky": {"type": "constant", "radiance": {"type": "rgb", "value": doc["sky"]["radiance"]}},
             "sun": {"type": "directional", "direction": [-float(c) for c in sun["direction"]],
                     "irradiance": {"type": "rgb", "value": sun["irradiance"]}},
             "sensor": {"type": "perspective", "fov": cam["fov_y_deg"], "fov_axis": "y",
                        "to_world": mi.ScalarTransform4f().look_at(origin=cam["position"], target=cam["target"],
                                                                   up=[0, 1, 0]),
                        "film": {"type": "hdrfilm", "width": size[0], "height": size[1]},
                        "sampler": {"type": "independent", "sample_count": spp}}}
        d.update(shapes)
        img = np.asarray(mi.render(mi.load_dict(d)))
        ldr = np.clip(img * doc["render"]["exposure"], 0, 1) ** (1 / 2.2)
        Image.fromarray((ldr * 255).astype(np.uint8)).save(out / f"{cam['name']}.png")
        print(f"{cam['name']}: mean {img.mean(axis=(0, 1))}")


def check_loader(folder: Path) -> int:
    """The project's loader (baker/scene.py) against world_triangles: same placed primitives in
    the same order, the same corners, flat normals where the file has none, materials by index
    (metallic 1 where metallicFactor is absent), alpha and sidedness, TEXCOORD_1 on the garden
    wall only. Prints one line per failed check; returns their count."""
    import sys

    sys.path.insert(0, str(HERE.parent))
    from baker.scene import load_scene

    scene = load_scene(folder / "scene.toml")
    parts = world_triangles(folder / "street.glb")
    bad = 0

    def fail(msg):
        nonlocal bad
        bad += 1
        print("FAIL", msg)

    if len(scene.meshes) != len(parts):
        fail(f"{len(scene.meshes)} meshes loaded, {len(parts)} placed primitives in the file")
    for mesh, part in zip(scene.meshes, parts, strict=False):
        tri = mesh.positions[mesh.indices].astype(np.float64)
        if tri.shape != part["tri"].shape:
            fail(f"{part['node']}: {len(tri)} triangles, the file has {len(part['tri'])}")
            continue
        # the same triangles with the same orientation; a mirrored node may start at another corner
        err = np.stack([np.abs(np.roll(tri, r, axis=1) - part["tri"]).max(axis=(1, 2)) for r in range(3)])
        if err.min(axis=0).max() > 1e-5:
            fail(f"{part['node']}: corners differ")
            continue
        roll = err.argmin(axis=0)
        pick = (np.arange(3)[None, :] - roll[:, None]) % 3  # corner k of the file's = corner pick[k] of ours
        nrm = np.take_along_axis(mesh.normals[mesh.indices].astype(np.float64), pick[..., None], axis=1)
        if np.abs(nrm - part["normal"]).max() > 1e-4:
            fail(f"{part['node']}: normals differ by {np.abs(nrm - part['normal']).max():.3g}")
        mat = scene.materials[mesh.material]
        src = part["material"]
        want_metal = 1.0 if src.pbrMetallicRoughness.metallicFactor is None else src.pbrMetallicRoughness.metallicFactor
        if abs(mat.metallic - want_metal) > 1e-6:
            fail(f"{part['node']}: metallic {mat.metallic}, the file says {want_metal}")
        if np.abs(np.asarray(mat.base_color[:3]) - src.pbrMetallicRoughness.baseColorFactor[:3]).max() > 1e-6:
            fail(f"{part['node']}: base colour {mat.base_color}, the file says {src.pbrMetallicRoughness.baseColorFactor}")
        if (mat.alpha_mode, bool(mat.double_sided)) != (src.alphaMode, bool(src.doubleSided)):
            fail(f"{part['node']}: alpha {mat.alpha_mode} / double-sided {mat.double_sided}")
        info = src.pbrMetallicRoughness.baseColorTexture
        if info is not None:
            tr = (info.extensions or {}).get("KHR_texture_transform", {})
            want = part["uv0"] * np.asarray(tr.get("scale", [1.0, 1.0]))  # this file uses scale only
            want[..., 1] = 1 - want[..., 1]  # v up
            got = np.take_along_axis(mesh.uv0[mesh.indices], pick[..., None], axis=1) if mesh.uv0 is not None else None
            if got is None or np.abs(got - want).max() > 1e-4:
                fail(f"{part['node']}: uv0 {'missing' if got is None else 'differs'}")
        if src.alphaMode == "MASK" and (mat.alpha_texture is None or abs(mat.alpha_cutoff - src.alphaCutoff) > 1e-6):
            fail(f"{part['node']}: MASK without its alpha texture or cutoff")
        if (mesh.uv1 is not None) != (part["uv1"] is not None):
            fail(f"{part['node']}: uv1 {'present' if mesh.uv1 is not None else 'missing'}")
        elif mesh.uv1 is not None:
            got = np.take_along_axis(mesh.uv1[mesh.indices], pick[..., None], axis=1)
            want = np.stack([part["uv1"][..., 0], 1 - part["uv1"][..., 1]], axis=-1)  # v up
            if np.abs(got - want).max() > 1e-6:
                fail(f"{part['node']}: uv1 differs")
    print(f"loader check: {len(parts)} placed primitives, {bad} failures")
    return bad


def _grid4(im: np.ndarray) -> np.ndarray:
    """(H, W) -> (4, 4) means over a 4 x 4 grid of blocks of H/4 x W/4 pixels."""
    h, w = (im.shape[0] // 4) * 4, (im.shape[1] // 4) * 4
    return im[:h, :w].reshape(4, h // 4, 4, w // 4).mean(axis=(1, 3))


def _noise(r: dict) -> str:
    if "noise_floor_rel_mae" not in r:
        return "-"
    return f"{r['noise_floor_rel_mae']:.4f} / {r['noise_floor_rel_mae_block4']:.4f} / {r['noise_floor_flip']:.4f}"


def table(folders: list[Path]) -> int:
    """Markdown rows from `dirlight compare --outdir FOLDER` results (one camera per folder): the
    metrics compare wrote, plus the mean luminance ratio ours / reference and the worst 4x4-block
    ratios on a 4 x 4 grid of image blocks (H/4 x W/4 pixels each; (row, col) from the top-left)."""
    import sys

    sys.path.insert(0, str(HERE.parent))
    from viewer.imageio import read_exr
    from viewer.metrics import luminance

    print("| camera | bake (samples, bounces, texels/m) | ref spp | mean ours/ref | rel. MAE | rel. MAE 4x4 "
          "| rel. MSE | FLIP | grid-block ratio min / max (row, col) | ref. noise: MAE / MAE 4x4 / FLIP |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for folder in folders:
        for js in sorted(Path(folder).glob("*.json")):
            r = json.loads(js.read_text())
            stem = str(js)[:-len(".json")]
            ours = luminance(read_exr(Path(stem + ".ours.exr"))[0])
            ref = luminance(read_exr(Path(stem + ".ref.exr"))[0])
            ratio = _grid4(ours) / np.maximum(_grid4(ref), 1e-12)
            lo, hi = np.unravel_index(ratio.argmin(), ratio.shape), np.unravel_index(ratio.argmax(), ratio.shape)
            b = r["bake_settings"]
            print(f"| {r['camera']} | {b['samples']}, {b['bounces']}, {b['texel_density']:g} | {r['spp']} "
                  f"| {ours.mean() / ref.mean():.4f} | {r['rel_mae']:.4f} | {r['rel_mae_block4']:.4f} "
                  f"| {r['rel_mse']:.5f} | {r['flip_mean']:.4f} "
                  f"| {ratio.min():.3f} at {tuple(map(int, lo))} / {ratio.max():.3f} at {tuple(map(int, hi))} "
                  f"| {_noise(r)} |")
    return 0


def main() -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--preview", type=Path, help="also write quick Mitsuba renders of each camera here")
    ap.add_argument("--check", action="store_true",
                    help="only compare the project's loader with this script's own reading of the file")
    ap.add_argument("--table", type=Path, nargs="+", metavar="FOLDER",
                    help="only print accuracy rows from `dirlight compare --outdir FOLDER` results")
    args = ap.parse_args()
    if args.table:
        return table(args.table)
    if args.check:
        return 1 if check_loader(OUT_DIR) else 0
    w, doc = build()
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    w.save(OUT_DIR / "street.glb")
    write_toml(OUT_DIR / "scene.toml", doc)
    ntri = sum(w.gltf.accessors[p.indices].count // 3 * sum(1 for n in w.gltf.nodes if n.mesh == i)
               for i, m in enumerate(w.gltf.meshes) for p in m.primitives)
    print(f"wrote {OUT_DIR}: {len(w.gltf.nodes)} nodes, {len(w.gltf.meshes)} meshes, {len(w.gltf.materials)} "
          f"materials, {ntri} triangles placed")
    if args.preview:
        preview(OUT_DIR, args.preview)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
