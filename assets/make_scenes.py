#!/usr/bin/env python3
"""Generate the dirlight test scenes (deterministic).

    python assets/make_scenes.py            # writes assets/scenes/{cornell,courtyard,room}/

Each scene directory gets
    scene.toml   sun / sky / bake / render / camera settings for the loader
    NAME.glb     glTF 2.0 binary: one node + one mesh per object, named
                 materials, embedded PNG textures (albedo sRGB, normal map linear)

Conventions (all of them are relied on by the baker / viewer):
  * metres, +Y up, right-handed; every vertex is already in world space
    (all node transforms are identity).
  * Triangles are counter-clockwise seen from the front side.  Closed solids
    (ground slab, walls, boxes, pillars, arch) face outwards; the Cornell box
    rectangles are one-sided and face into the box exactly like Mitsuba's.
  * NORMAL is flat per face on hard-edged parts (a box has 24 vertices) and
    smooth on curved parts (prism sides, arch intrados / extrados).
  * TEXCOORD_0 is in glTF convention (origin top-left, v grows downwards in
    the image) and tiles in world units: u = dot(p, T) / tile, v = -dot(p, B)
    / tile, where T / B are the face's tangent / "image up" axes picked per
    face from its local box-map axis (walls: B = +Y, so textures stand
    upright).  trimesh flips v on load (v_trimesh = 1 - v_gltf), which is the
    OpenGL bottom-left convention; both describe the same image placement.
  * TANGENT (xyz + handedness w) is written for every mesh; w = +1 everywhere
    (no mirrored mappings), bitangent = cross(N, T) * w = image "up" = +Y of
    the normal map (OpenGL / glTF convention).  trimesh ignores TANGENT.
  * Materials: baseColorFactor is the linear albedo; a baseColorTexture, when
    present, is the albedo (sRGB PNG) and the factor is left at 1.  metallic 0
    (dielectrics), roughness in [0.2, 1]; glossy ones (0.3-0.5) and one
    metallicRoughnessTexture (G = roughness, varnished floor boards, factor 1).
    The Cornell box's materials carry KHR_materials_specular specularFactor 0
    (pure Lambert, as Mitsuba's cornell_box() `diffuse`).
  * Normal maps (normalTexture, 8-bit linear PNG, TEXCOORD_0): glTF / OpenGL
    tangent space, +X = +u, +Y = image up, +Z out, made from smooth reliefs
    (rounded block edges, pillowed flagstones, eased board edges, plaster bumps)
    whose slopes reach 10-25 degrees over features several texels wide.  Emission: emissiveFactor has max 1 and the real
    strength is in KHR_materials_emissive_strength (added by patch_glb_json).
  * Samplers: linear / trilinear, REPEAT in both directions.
  * NOTE trimesh quantises baseColorFactor to uint8 on load (and on export,
    which is why this script writes the GLB itself); read exact factors from
    the raw glTF JSON (read_glb below).
"""

from __future__ import annotations

import io
import json
import math
import struct
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial import cKDTree

HERE = Path(__file__).resolve().parent
OUT_DIR = HERE / "scenes"
TEX_RES = 256

# --------------------------------------------------------------------------
# GLB container helpers
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# colour + procedural textures
# --------------------------------------------------------------------------


def linear_to_srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_to_linear(x):
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def srgb8(rgb):
    """sRGB 0..255 triple -> linear float triple."""
    return srgb_to_linear(np.asarray(rgb, dtype=np.float64) / 255.0)


def periodic_noise(rng, n, sigma_u, sigma_v=None):
    """Tileable gaussian-filtered white noise (std 1). sigma in pixels (u = columns)."""
    sigma_v = sigma_u if sigma_v is None else sigma_v
    white = rng.standard_normal((n, n))
    f = np.fft.fftfreq(n)
    fv, fu = np.meshgrid(f, f, indexing="ij")
    filt = np.exp(-2.0 * math.pi**2 * ((fu * sigma_u) ** 2 + (fv * sigma_v) ** 2))
    out = np.real(np.fft.ifft2(np.fft.fft2(white) * filt))
    out -= out.mean()
    return out / (out.std() + 1e-12)


def fbm(rng, n, sigma, octaves=4, gain=0.5, aniso=1.0):
    acc = np.zeros((n, n))
    amp, tot = 1.0, 0.0
    for _ in range(octaves):
        acc += amp * periodic_noise(rng, n, sigma * aniso, sigma)
        tot += amp
        amp *= gain
        sigma *= 0.5
    return acc / tot


def smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


@dataclass
class TextureSet:
    """One material's maps. albedo None: a normal map only (the material's baseColorFactor is
    its colour); roughness not None: a glTF metallicRoughnessTexture (G = roughness, B = metallic
    = 0, R = 1: no occlusion) whose material sets roughnessFactor 1."""

    name: str
    albedo: np.ndarray | None  # (H, W, 3) linear
    height: np.ndarray  # (H, W) metres: the relief the normal map is made from
    tile_m: float  # metres per texture repeat
    roughness: np.ndarray | None = None  # (H, W) perceptual roughness in [0, 1]

    def albedo_png(self) -> bytes:
        return png_bytes(np.round(linear_to_srgb(self.albedo) * 255).astype(np.uint8))

    def normal_png(self) -> bytes:
        return png_bytes(height_to_normal(self.height, self.tile_m / self.height.shape[0]))

    def roughness_png(self) -> bytes:
        g = np.round(np.clip(self.roughness, 0.0, 1.0) * 255).astype(np.uint8)
        return png_bytes(np.stack([np.full_like(g, 255), g, np.zeros_like(g)], axis=-1))

    def pngs(self) -> dict[str, bytes]:
        out = {} if self.albedo is None else {"albedo": self.albedo_png()}
        out["normal"] = self.normal_png()
        if self.roughness is not None:
            out["roughness"] = self.roughness_png()
        return out

    def mean_albedo(self):
        return None if self.albedo is None else self.albedo.reshape(-1, 3).mean(axis=0)


def scale_relief(h, texel_m, tilt99_deg):
    """Scale a relief (any units) so that 99 % of its texels tilt the normal by at most
    tilt99_deg (the grooves' and bevels' slopes; the flat tops stay flat)."""
    gx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / (2 * texel_m)
    gy = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / (2 * texel_m)
    slope = np.percentile(np.hypot(gx, gy), 99)
    return h * (math.tan(math.radians(tilt99_deg)) / max(slope, 1e-12))


def height_to_normal(h, texel_m):
    """Height field (metres, row 0 = top of image) -> tangent-space normal map (uint8).

    glTF / OpenGL convention: +X = image right (+u), +Y = image up, +Z out."""
    dh_dx = (np.roll(h, -1, axis=1) - np.roll(h, 1, axis=1)) / (2 * texel_m)
    dh_drow = (np.roll(h, -1, axis=0) - np.roll(h, 1, axis=0)) / (2 * texel_m)
    dh_dup = -dh_drow  # rows grow downwards
    n = np.stack([-dh_dx, -dh_dup, np.ones_like(h)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return np.round((n * 0.5 + 0.5) * 255).astype(np.uint8)


def png_bytes(arr: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(arr, mode="RGB").save(buf, format="PNG", optimize=True, compress_level=9)
    return buf.getvalue()


def _quantise(x, step):
    return np.round(x / step) * step


def tex_running_bond(
    name, seed, tile_m, rows, cols, mortar_px, bevel_px, base_srgb, mortar_srgb, tint_var, noise_amp,
    relief_bevel_px, tilt99_deg,
):
    """Blocks / bricks in running bond (rows x cols per tile, every other row shifted by half).

    The normal map's relief: block edges rounded over relief_bevel_px (wide enough to read at
    render resolution), each block's edges +-15 % higher or lower, a gentle undulation; no
    per-texel noise (it would only alias)."""
    n = TEX_RES
    rng = np.random.default_rng(seed)
    bh, bw = n / rows, n / cols
    r = np.arange(n)[:, None] + 0.5
    c = np.arange(n)[None, :] + 0.5
    row = np.floor(r / bh).astype(int) % rows
    shift = (row % 2) * (bw / 2)
    cc = (c + shift) % n
    col = np.floor(cc / bw).astype(int) % cols
    dy = r - row * bh
    dx = cc - col * bw
    edge = np.minimum(np.minimum(dx, bw - dx), np.minimum(dy, bh - dy))
    tint = 1.0 + tint_var * rng.uniform(-1, 1, size=(rows, cols))
    hue = rng.uniform(-0.04, 0.04, size=(rows, cols, 3))
    block_tint = tint[row, col][..., None] * (1 + hue[row, col])
    coarse = fbm(rng, n, 10.0, octaves=3)
    fine = periodic_noise(rng, n, 1.2)
    body = smoothstep(mortar_px, mortar_px + bevel_px, edge)
    base = srgb8(base_srgb)[None, None, :] * block_tint
    base = base * (1 + noise_amp * _quantise(0.7 * coarse + 0.3 * fine, 0.25)[..., None])
    base *= (0.82 + 0.18 * body)[..., None]  # darker chipped edges
    mortar = srgb8(mortar_srgb)[None, None, :] * (1 + 0.05 * coarse[..., None])
    inside = (edge > mortar_px)[..., None]
    albedo = np.where(inside, base, mortar)
    texel_m = tile_m / n
    rounded = smoothstep(mortar_px, mortar_px + relief_bevel_px, edge)
    trng = np.random.default_rng(seed + 1000)  # its own stream: the albedo stays as it was
    rounded *= 1.0 + 0.15 * trng.uniform(-1, 1, size=(rows, cols))[row, col]
    height = scale_relief(rounded + 0.08 * coarse * rounded, texel_m, tilt99_deg)
    return TextureSet(name, np.clip(albedo, 0.02, 0.95), height, tile_m)


def tex_stone_blocks():
    return tex_running_bond(
        "stone_blocks",
        101,
        1.0,
        rows=4,
        cols=2,
        mortar_px=2.0,
        bevel_px=5.0,
        base_srgb=(196, 182, 158),
        mortar_srgb=(150, 144, 134),
        tint_var=0.12,
        noise_amp=0.10,
        relief_bevel_px=10.0,  # 4 cm
        tilt99_deg=25.0,
    )


def tex_bricks():
    return tex_running_bond(
        "bricks",
        202,
        1.0,
        rows=16,
        cols=4,
        mortar_px=1.5,
        bevel_px=2.0,
        base_srgb=(200, 128, 98),
        mortar_srgb=(178, 170, 158),
        tint_var=0.15,
        noise_amp=0.08,
        relief_bevel_px=3.0,  # 1.2 cm: bricks are small
        tilt99_deg=20.0,
    )


def tex_flagstones():
    """Irregular flagstones (periodic Voronoi), 2 m per repeat."""
    n = TEX_RES
    rng = np.random.default_rng(303)
    g = 6  # 6 x 6 jittered seeds per tile -> ~0.33 m stones
    gy, gx = np.meshgrid(np.arange(g), np.arange(g), indexing="ij")
    seeds = (np.stack([gy, gx], -1).reshape(-1, 2) + 0.5 + rng.uniform(-0.35, 0.35, (g * g, 2))) * (n / g)
    seeds %= n
    tree = cKDTree(seeds, boxsize=n)
    pr, pc = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5, indexing="ij")
    d, idx = tree.query(np.stack([pr.ravel(), pc.ravel()], -1), k=2)
    edge = ((d[:, 1] - d[:, 0]) * 0.5).reshape(n, n)  # ~distance to the cell border, px
    cell = idx[:, 0].reshape(n, n)
    gap, bevel = 1.6, 4.0
    body = smoothstep(gap, gap + bevel, edge)
    tint = 1.0 + 0.18 * rng.uniform(-1, 1, g * g)
    hue = rng.uniform(-0.05, 0.05, (g * g, 3))
    coarse = fbm(rng, n, 8.0, octaves=3)
    fine = periodic_noise(rng, n, 1.0)
    base = srgb8((172, 166, 152))[None, None, :] * (tint[cell][..., None] * (1 + hue[cell]))
    base = base * (1 + 0.12 * _quantise(0.7 * coarse + 0.3 * fine, 0.25)[..., None])
    base *= (0.80 + 0.20 * body)[..., None]
    dirt = srgb8((110, 100, 82))[None, None, :] * (1 + 0.08 * coarse[..., None])
    albedo = np.where((edge > gap)[..., None], base, dirt)
    dome = np.clip(edge / 20.0, 0, 1)
    # relief: pillowed stones (edges rounded over 8 texels = 6 cm) in sunken joints
    pillow = smoothstep(gap, gap + 8.0, edge)
    height = scale_relief(pillow + 0.3 * dome + 0.06 * coarse * pillow, 2.0 / n, 22.0)
    return TextureSet("flagstones", np.clip(albedo, 0.02, 0.95), height, 2.0)


def tex_wood_planks():
    """Floor boards along u: 8 boards of 0.125 m per metre, one butt joint per board per tile."""
    n = TEX_RES
    rng = np.random.default_rng(404)
    boards = 8
    bh = n / boards
    r = np.arange(n)[:, None] + 0.5
    c = np.arange(n)[None, :] + 0.5
    row = np.floor(r / bh).astype(int) % boards
    joint = rng.uniform(0, n, boards)
    cc = (c - joint[row]) % n  # distance along the board from its joint
    dy = r - row * bh
    edge_v = np.minimum(dy, bh - dy)
    edge_u = np.minimum(cc, n - cc)
    edge = np.minimum(edge_v, edge_u)
    gap, bevel = 0.8, 1.5
    body = smoothstep(gap, gap + bevel, edge)
    grain = fbm(rng, n, 2.0, octaves=3, aniso=14.0)  # long streaks along u
    wobble = periodic_noise(rng, n, 30.0, 6.0)
    rings = 0.5 + 0.5 * np.sin(2 * math.pi * (dy / bh * 3.0 + 0.8 * wobble + 0.25 * grain))
    tint = 1.0 + 0.16 * rng.uniform(-1, 1, boards)
    base = srgb8((204, 162, 116))[None, None, :] * tint[row][..., None]
    streak = _quantise(0.10 * grain + 0.10 * (rings - 0.5), 0.02)
    base = base * (1 + streak[..., None])
    base *= (0.75 + 0.25 * body)[..., None]
    albedo = np.where((edge > gap)[..., None], base, srgb8((60, 42, 28))[None, None, :])
    # relief: boards with edges eased over 4 texels (1.6 cm) and a faint grain along them
    eased = smoothstep(gap, gap + 4.0, edge)
    height = scale_relief(eased + 0.02 * grain, 1.0 / n, 14.0)
    return TextureSet("wood_planks", np.clip(albedo, 0.02, 0.95), height, 1.0)


def tex_varnished_planks(planks: TextureSet):
    """The wood planks, varnished: glossy boards (roughness 0.28-0.42 per board) worn rougher in
    streaks along them, rough joints (0.8): the scenes' metallicRoughnessTexture."""
    n = TEX_RES
    rng = np.random.default_rng(505)
    boards = 8
    bh = n / boards
    r = np.arange(n)[:, None] + 0.5
    row = np.floor(r / bh).astype(int) % boards
    dy = r - row * bh
    joints = smoothstep(0.0, 3.0, np.minimum(dy, bh - dy))  # across-board joints only; butt joints stay glossy
    base = rng.uniform(0.28, 0.42, boards)[row]
    wear = smoothstep(0.3, 1.5, periodic_noise(rng, n, 40.0, 4.0))  # streaks along u
    rough = base + 0.2 * wear
    rough = 0.8 + (rough - 0.8) * joints
    return TextureSet("varnished_planks", planks.albedo, planks.height, planks.tile_m,
                      roughness=np.broadcast_to(rough, (n, n)).copy())


def tex_plaster_bumps():
    """Hand-troweled plaster: a normal map only (bumps ~10 cm across, up to ~10 degrees)."""
    n = TEX_RES
    rng = np.random.default_rng(606)
    relief = fbm(rng, n, 10.0, octaves=2, gain=0.4)
    return TextureSet("plaster_bumps", None, scale_relief(relief, 1.0 / n, 10.0), 1.0)


# --------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------


def rot_axis(axis, deg):
    """Right-handed rotation matrix (counter-clockwise about axis), like Mitsuba's rotate()."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    t = math.radians(deg)
    c, s = math.cos(t), math.sin(t)
    x, y, z = a
    return np.array(
        [
            [c + x * x * (1 - c), x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
            [y * x * (1 - c) + z * s, c + y * y * (1 - c), y * z * (1 - c) - x * s],
            [z * x * (1 - c) - y * s, z * y * (1 - c) + x * s, c + z * z * (1 - c)],
        ]
    )


def rot_y(deg):
    return rot_axis([0, 1, 0], deg)


def affine(R=None, T=(0, 0, 0), S=(1, 1, 1)):
    """4x4 matrix translate(T) * R * scale(S)."""
    M = np.eye(4)
    M[:3, :3] = (np.eye(3) if R is None else np.asarray(R)) @ np.diag(np.broadcast_to(np.asarray(S, float), 3))
    M[:3, 3] = T
    return M


# box-map axes: dominant local normal axis -> (tangent = +u direction, image-up direction)
# chosen so that cross(T, B) = N (no mirroring).
_BOXMAP = {
    (0, +1): ((0, 0, -1), (0, 1, 0)),
    (0, -1): ((0, 0, 1), (0, 1, 0)),
    (1, +1): ((1, 0, 0), (0, 0, -1)),
    (1, -1): ((1, 0, 0), (0, 0, 1)),
    (2, +1): ((1, 0, 0), (0, 1, 0)),
    (2, -1): ((-1, 0, 0), (0, 1, 0)),
}


class MeshBuilder:
    """Collects one object's triangles in a local frame; finish() moves them to world.

    world = R @ local * S + T (S only for the Cornell boxes).  UVs are computed
    from 'map' coordinates = local + R^T T (i.e. world position rotated back into
    the object's axes), divided by the material's texture tile size."""

    def __init__(self, name, material, tile_m=1.0, R=None, T=(0, 0, 0), S=(1, 1, 1), M=None):
        self.name, self.material = name, material
        self.tile = float(tile_m)
        if M is None:
            M = affine(R, T, S)
        self.M = np.asarray(M, dtype=np.float64)
        A = self.M[:3, :3]
        # rigid part for the uv offset (exact for rigid transforms)
        self.uv_offset = np.linalg.solve(A, self.M[:3, 3]) if abs(np.linalg.det(A)) > 0 else np.zeros(3)
        self.P, self.N, self.UV, self.F = [], [], [], []
        self.nv = 0

    # -- low level -------------------------------------------------------
    def _emit(self, P, N, UV, tris):
        P, N, UV = np.asarray(P, float), np.asarray(N, float), np.asarray(UV, float)
        self.P.append(P)
        self.N.append(N)
        self.UV.append(UV)
        self.F.append(np.asarray(tris, dtype=np.int64) + self.nv)
        self.nv += len(P)

    def _planar_uv(self, P, n):
        ax = int(np.argmax(np.abs(n)))
        t, b = _BOXMAP[(ax, 1 if n[ax] > 0 else -1)]
        q = P + self.uv_offset
        return np.stack([q @ np.array(t, float), -(q @ np.array(b, float))], -1) / self.tile

    # -- primitives ------------------------------------------------------
    def flat_poly(self, pts, normal=None, centre_fan=None):
        """Convex planar polygon (any cyclic order); oriented to face `normal`."""
        P = np.asarray(pts, dtype=np.float64)
        newell = np.zeros(3)
        for i in range(len(P)):
            a, b = P[i], P[(i + 1) % len(P)]
            newell += np.cross(a, b)
        if normal is None:
            normal = newell
        normal = np.asarray(normal, float)
        normal = normal / np.linalg.norm(normal)
        if np.dot(newell, normal) < 0:
            P = P[::-1]
        k = len(P)
        if centre_fan is None:
            centre_fan = k > 4
        if centre_fan:
            P = np.vstack([P, P.mean(axis=0)])
            tris = [(k, i, (i + 1) % k) for i in range(k)]
        else:
            tris = [(0, i, i + 1) for i in range(1, k - 1)]
        N = np.repeat(normal[None], len(P), 0)
        self._emit(P, N, self._planar_uv(P, normal), tris)

    def holed_poly(self, outer, inner, normal):
        """Planar convex polygon `outer` with one convex hole `inner` (same number of
        corners), oriented to face `normal`: the ring between them as quads
        outer[i] -> outer[i+1] -> inner[i+1] -> inner[i].  Conforming: its only
        vertices are the given corners (no T-junctions with neighbouring faces
        that share those corners)."""
        n = np.asarray(normal, float)
        n = n / np.linalg.norm(n)
        po, pi = np.asarray(outer, float), np.asarray(inner, float)
        assert len(po) == len(pi)
        t = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        t /= np.linalg.norm(t)
        b = np.cross(n, t)
        c = po.mean(axis=0)

        def ccw(Q):
            ang = np.arctan2((Q - c) @ b, (Q - c) @ t)
            return Q[np.argsort(ang)]

        po, pi = ccw(po), ccw(pi)
        k = len(po)
        shift = int(np.argmin(np.linalg.norm(pi - po[0], axis=1)))
        pi = np.roll(pi, -shift, axis=0)
        P = np.vstack([po, pi])
        tris = []
        for i in range(k):
            j = (i + 1) % k
            tris += [(i, j, k + j), (i, k + j, k + i)]
        N = np.repeat(n[None], len(P), 0)
        self._emit(P, N, self._planar_uv(P, n), tris)

    def grid(self, P, N, UV):
        """Smooth quad grid, P/N (nu+1, nv+1, 3), UV (nu+1, nv+1, 2) in tile units.

        Quads (i,j)->(i+1,j)->(i+1,j+1)->(i,j+1) must be counter-clockwise from
        the side N points to."""
        nu, nv = P.shape[0] - 1, P.shape[1] - 1
        idx = np.arange((nu + 1) * (nv + 1)).reshape(nu + 1, nv + 1)
        tris = []
        for i in range(nu):
            for j in range(nv):
                a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
                tris += [(a, b, c), (a, c, d)]
        self._emit(P.reshape(-1, 3), N.reshape(-1, 3), UV.reshape(-1, 2), tris)

    def box(self, lo, hi):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        for ax in range(3):
            for sgn in (-1, 1):
                u, v = [a for a in range(3) if a != ax]
                val = hi[ax] if sgn > 0 else lo[ax]
                pts = []
                for cu, cv in ((lo[u], lo[v]), (hi[u], lo[v]), (hi[u], hi[v]), (lo[u], hi[v])):
                    p = np.zeros(3)
                    p[ax], p[u], p[v] = val, cu, cv
                    pts.append(p)
                n = np.zeros(3)
                n[ax] = sgn
                self.flat_poly(pts, n)

    def prism(self, cx, cz, radius, y0, y1, sides=16):
        """Vertical regular prism, smooth sides, flat caps."""
        phi = np.linspace(0.0, 2 * math.pi, sides + 1)
        phi[-1] = 2 * math.pi
        # position p(phi) = (sin phi, ., cos phi): d/dphi x up = outward normal
        ring = np.stack([np.sin(phi), np.zeros_like(phi), np.cos(phi)], -1)
        ys = np.array([y0, y1])
        P = np.array([[[cx + radius * r[0], y, cz + radius * r[2]] for y in ys] for r in ring])
        N = np.repeat(ring[:, None, :], 2, axis=1)
        k = max(1, round(2 * math.pi * radius / self.tile))  # integer repeats -> no seam
        U = (phi / (2 * math.pi) * k)[:, None].repeat(2, 1)
        V = -(ys[None, :].repeat(sides + 1, 0) + self.uv_offset[1]) / self.tile
        self.grid(P, N, np.stack([U, V], -1))
        cap = [np.array([cx + radius * r[0], 0.0, cz + radius * r[2]]) for r in ring[:-1]]
        for y, n in ((y1, (0, 1, 0)), (y0, (0, -1, 0))):
            self.flat_poly([c + [0, y, 0] for c in cap], n, centre_fan=True)

    def skyline_wall(self, xs, heights, thickness, y0=0.0):
        """Broken wall as ONE closed solid: local x along the wall, z across it,
        columns [xs[i], xs[i+1]] of height heights[i] (stepped ruin top)."""
        xs = [float(x) for x in xs]
        hs = [float(h) for h in heights]
        assert len(xs) == len(hs) + 1
        t = thickness / 2
        m = len(hs)
        for zs, n in ((t, (0, 0, 1)), (-t, (0, 0, -1))):
            for i in range(m):
                x0, x1, h = xs[i], xs[i + 1], hs[i]
                ring = [(x0, y0), (x1, y0)]
                if i + 1 < m and hs[i + 1] < h:
                    ring.append((x1, y0 + hs[i + 1]))
                ring += [(x1, y0 + h), (x0, y0 + h)]
                if i > 0 and hs[i - 1] < h:
                    ring.append((x0, y0 + hs[i - 1]))
                self.flat_poly([(x, y, zs) for x, y in ring], n, centre_fan=len(ring) > 4)
        for i in range(m):
            x0, x1, h = xs[i], xs[i + 1], y0 + hs[i]
            self.flat_poly([(x0, h, -t), (x1, h, -t), (x1, h, t), (x0, h, t)], (0, 1, 0))
            self.flat_poly([(x0, y0, -t), (x1, y0, -t), (x1, y0, t), (x0, y0, t)], (0, -1, 0))
        for i in range(m - 1):
            x = xs[i + 1]
            lo, hi = sorted((hs[i], hs[i + 1]))
            if hi - lo < 1e-9:
                continue
            n = (1, 0, 0) if hs[i] > hs[i + 1] else (-1, 0, 0)
            self.flat_poly([(x, y0 + lo, -t), (x, y0 + hi, -t), (x, y0 + hi, t), (x, y0 + lo, t)], n)
        self.flat_poly([(xs[0], y0, -t), (xs[0], y0 + hs[0], -t), (xs[0], y0 + hs[0], t), (xs[0], y0, t)], (-1, 0, 0))
        self.flat_poly(
            [(xs[-1], y0, -t), (xs[-1], y0 + hs[-1], -t), (xs[-1], y0 + hs[-1], t), (xs[-1], y0, t)], (1, 0, 0)
        )

    def arch_ring(self, r_in, r_out, depth, y_spring, segments=12, leg=0.0):
        """Semicircular ring in the local xy plane (centre (0, y_spring)), extruded over
        z in [-depth/2, depth/2]; one closed solid, smooth intrados / extrados.
        leg > 0: both feet continue straight down to y_spring - leg (to sink them
        into the piers they stand on)."""
        th = np.linspace(0.0, math.pi, segments + 1)
        d = depth / 2
        radial = np.stack([np.cos(th), np.sin(th), np.zeros_like(th)], -1)
        zs = np.array([-d, d])
        for r, sgn in ((r_out, 1.0), (r_in, -1.0)):
            P = np.array([[[r * c[0], y_spring + r * c[1], z] for z in zs] for c in radial])
            N = np.repeat(sgn * radial[:, None, :], 2, axis=1)
            U = (r * th / self.tile)[:, None].repeat(2, 1)
            if leg > 0:  # straight feet below the springing line, same (horizontal) normals
                foot0 = P[:1] - np.array([0.0, leg, 0.0])
                foot1 = P[-1:] - np.array([0.0, leg, 0.0])
                P = np.concatenate([foot0, P, foot1])
                N = np.concatenate([N[:1], N, N[-1:]])
                U = np.concatenate([U[:1] - leg / self.tile, U, U[-1:] + leg / self.tile])
            V = ((zs + self.uv_offset[2]) / self.tile)[None, :].repeat(len(P), 0)
            if sgn < 0:  # flip the parameter order so the quads face the centre
                P, N, U, V = P[:, ::-1], N[:, ::-1], U[:, ::-1], V[:, ::-1]
            self.grid(P, N, np.stack([U, V], -1))
        for z, n in ((d, (0, 0, 1)), (-d, (0, 0, -1))):
            for k in range(segments):
                a, b = radial[k], radial[k + 1]
                self.flat_poly(
                    [
                        (r_in * a[0], y_spring + r_in * a[1], z),
                        (r_out * a[0], y_spring + r_out * a[1], z),
                        (r_out * b[0], y_spring + r_out * b[1], z),
                        (r_in * b[0], y_spring + r_in * b[1], z),
                    ],
                    n,
                )
            if leg > 0:
                for x0, x1 in ((r_in, r_out), (-r_out, -r_in)):
                    yl = y_spring - leg
                    self.flat_poly([(x0, yl, z), (x1, yl, z), (x1, y_spring, z), (x0, y_spring, z)], n)
        yb = y_spring - max(leg, 0.0)
        for x0, x1 in ((r_in, r_out), (-r_out, -r_in)):
            self.flat_poly([(x0, yb, -d), (x1, yb, -d), (x1, yb, d), (x0, yb, d)], (0, -1, 0))

    # -- output ----------------------------------------------------------
    def finish(self, world_boxmap=False):
        """Transform to world.  world_boxmap: recompute uvs by box-mapping the world
        positions with the world normals (for non-rigid transforms, e.g. Cornell)."""
        P = np.vstack(self.P)
        N = np.vstack(self.N)
        UV = np.vstack(self.UV)
        F = np.vstack(self.F)
        A = self.M[:3, :3]
        Pw = P @ A.T + self.M[:3, 3]
        Nw = N @ np.linalg.inv(A)  # inverse transpose
        Nw /= np.linalg.norm(Nw, axis=1, keepdims=True)
        if world_boxmap:
            UV = _world_boxmap(Pw, Nw, self.tile)
        return Mesh(self.name, self.material, Pw, Nw, UV, F)


@dataclass
class Mesh:
    name: str
    material: str
    positions: np.ndarray
    normals: np.ndarray
    uvs: np.ndarray  # glTF convention
    faces: np.ndarray
    tangents: np.ndarray = None

    def __post_init__(self):
        self._fix_mirroring()
        self.tangents = compute_tangents(self.positions, self.normals, self.uvs, self.faces)

    def _fix_mirroring(self):
        """Per connected uv patch: flip u if the mapping is mirrored (w would be -1)."""
        w = _tri_handedness(self.positions, self.normals, self.uvs, self.faces)
        if np.all(w > 0):
            return
        # patches: vertices never shared across flat_poly/grid calls -> group by faces
        bad = np.unique(self.faces[w < 0])
        self.uvs[bad, 0] *= -1.0
        w = _tri_handedness(self.positions, self.normals, self.uvs, self.faces)
        assert np.all(w > 0), f"{self.name}: mixed uv handedness"

    @property
    def area(self):
        p = self.positions[self.faces]
        return 0.5 * np.linalg.norm(np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]), axis=1).sum()


def _tri_frames(P, UV, F):
    p0, p1, p2 = P[F[:, 0]], P[F[:, 1]], P[F[:, 2]]
    t0, t1, t2 = UV[F[:, 0]], UV[F[:, 1]], UV[F[:, 2]]
    e1, e2 = p1 - p0, p2 - p0
    du1, dv1 = t1[:, 0] - t0[:, 0], t1[:, 1] - t0[:, 1]
    du2, dv2 = t2[:, 0] - t0[:, 0], t2[:, 1] - t0[:, 1]
    det = du1 * dv2 - du2 * dv1
    det = np.where(np.abs(det) < 1e-14, 1e-14, det)
    dpdu = (e1 * dv2[:, None] - e2 * dv1[:, None]) / det[:, None]
    dpdv = (e2 * du1[:, None] - e1 * du2[:, None]) / det[:, None]
    return dpdu, dpdv


def _tri_handedness(P, N, UV, F):
    dpdu, dpdv = _tri_frames(P, UV, F)
    n = N[F].mean(axis=1)
    up = -dpdv  # glTF: image up = decreasing v
    return np.sign(np.einsum("ij,ij->i", np.cross(n, dpdu), up))


def compute_tangents(P, N, UV, F):
    dpdu, _ = _tri_frames(P, UV, F)
    T = np.zeros_like(P)
    for k in range(3):
        np.add.at(T, F[:, k], dpdu)
    T -= N * np.einsum("ij,ij->i", T, N)[:, None]
    T /= np.linalg.norm(T, axis=1, keepdims=True)
    w = np.ones((len(P), 1))
    return np.hstack([T, w])


# --------------------------------------------------------------------------
# glTF assembly
# --------------------------------------------------------------------------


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


# --------------------------------------------------------------------------
# scene.toml
# --------------------------------------------------------------------------


def _tv(v):
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return repr(round(v, 6))
    return "[" + ", ".join(_tv(float(x) if isinstance(x, (float, np.floating)) else x) for x in v) + "]"


def write_toml(path: Path, cfg: dict, comment: str):
    lines = [
        f"# {path.parent.name}: {comment}",
        "# GENERATED by assets/make_scenes.py -- edit that script and re-run it, not this file.",
        "",
    ]
    lines.append(f"geometry = {_tv(cfg['geometry'])}")
    for section in ("sun", "sky", "bake", "render", "shadows"):
        if section in cfg:
            lines += ["", f"[{section}]"]
            lines += [f"{k} = {_tv(v)}" for k, v in cfg[section].items()]
    for table in ("camera", "occluder"):
        for entry in cfg.get(table, []):
            lines += ["", f"[[{table}]]"]
            lines += [f"{k} = {_tv(v)}" for k, v in entry.items()]
    path.write_text("\n".join(lines) + "\n")


def cam(name, position, target, fov_y_deg):
    return {
        "name": name,
        "position": [float(x) for x in position],
        "target": [float(x) for x in target],
        "fov_y_deg": float(fov_y_deg),
    }


# --------------------------------------------------------------------------
# scenes
# --------------------------------------------------------------------------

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


def _rect_corners():
    """Mitsuba 'rectangle': [-1,1]^2 in local xy, facing +z."""
    return [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)]


def _mitsuba_cornell_transforms():
    """to_world matrices of mitsuba.cornell_box(), replicated with numpy."""
    T = lambda t, R=None, S=(1, 1, 1): affine(R, t, S)
    rx = lambda d: rot_axis([1, 0, 0], d)
    ry = lambda d: rot_axis([0, 1, 0], d)
    return {
        "light": T([0.0, 0.99, 0.01], rx(90), [0.23, 0.19, 0.19]),
        "floor": T([0.0, -1.0, 0.0], rx(-90)),
        "ceiling": T([0.0, 1.0, 0.0], rx(90)),
        "back": T([0.0, 0.0, -1.0]),
        "green_wall": T([1.0, 0.0, 0.0], ry(-90)),
        "red_wall": T([-1.0, 0.0, 0.0], ry(90)),
        "small_box": T([0.335, -0.7, 0.38], ry(-17), 0.3),
        "large_box": T([-0.33, -0.4, -0.28], ry(18.25), [0.3, 0.61, 0.3]),
    }


def _check_against_mitsuba(mats):
    try:
        import mitsuba as mi

        mi.set_variant("scalar_rgb")
    except Exception:
        return False
    d = mi.cornell_box()
    names = {"green_wall": "green-wall", "red_wall": "red-wall", "small_box": "small-box", "large_box": "large-box"}
    for k, M in mats.items():
        ref = np.array(d[names.get(k, k)]["to_world"].matrix, dtype=np.float64)
        if not np.allclose(ref, M, atol=1e-6):
            raise AssertionError(f"cornell transform mismatch for {k}:\n{ref}\n{M}")
    return True


def scene_cornell():
    sc = SceneData("cornell")
    white = (0.885809, 0.698859, 0.666422)
    # cornell_box() is pure Lambert (`diffuse`): specularFactor 0 removes the GGX lobe
    sc.materials = {
        "white": Material("white", white, 1.0, specular=0.0),
        "green": Material("green", (0.105421, 0.37798, 0.076425), 1.0, specular=0.0),
        "red": Material("red", (0.570068, 0.0430135, 0.0443706), 1.0, specular=0.0),
        "light": Material("light", white, 1.0, emissive=(18.387, 13.9873, 6.75357), specular=0.0),
    }
    mats = _mitsuba_cornell_transforms()
    checked = _check_against_mitsuba(mats)
    mat_of = {
        "floor": "white",
        "ceiling": "white",
        "back": "white",
        "green_wall": "green",
        "red_wall": "red",
        "small_box": "white",
        "large_box": "white",
        "light": "light",
    }
    for name in ("floor", "ceiling", "back", "green_wall", "red_wall", "small_box", "large_box", "light"):
        b = MeshBuilder(name, mat_of[name], M=mats[name])
        if name.endswith("_box"):
            b.box((-1, -1, -1), (1, 1, 1))  # mitsuba 'cube': 24 vertices, outward
        else:
            b.flat_poly(_rect_corners(), (0, 0, 1), centre_fan=False)  # one-sided, +z local
        sc.add(b.finish(world_boxmap=True))  # untextured; uvs = world box map, 1 m tiles
    cfg = {
        "geometry": "cornell.glb",
        "bake": {"texel_density": 32.0, "samples": 256, "bounces": 12, "light_samples": 256},
        "render": {"size": [256, 256], "exposure": 1.0},
        "camera": [
            cam("front", [0, 0, 3.9], [0, 0, 0], 39.3077),
            cam("corner", [-0.8, 0.6, 2.8], [0.1, -0.2, -0.3], 45.0),
        ],
    }
    return (
        sc,
        cfg,
        ("Mitsuba 3 cornell_box() (transforms checked against mitsuba)" if checked else "Mitsuba 3 cornell_box()"),
    )


def _world_boxmap(P, N, tile):
    uv = np.zeros((len(P), 2))
    for i, (p, n) in enumerate(zip(P, N, strict=True)):
        ax = int(np.argmax(np.abs(n)))
        t, b = _BOXMAP[(ax, 1 if n[ax] > 0 else -1)]
        uv[i] = (p @ np.array(t, float), -(p @ np.array(b, float)))
    return uv / tile


def stone_materials():
    return {
        "flagstone_ground": Material("flagstone_ground", (1.0, 1.0, 1.0), 0.9, texture="flagstones"),
        "stone_wall": Material("stone_wall", (1.0, 1.0, 1.0), 0.85, texture="stone_blocks"),
        "polished_stone": Material("polished_stone", (1.0, 1.0, 1.0), 0.3, texture="stone_blocks"),
        "brick": Material("brick", (1.0, 1.0, 1.0), 0.8, texture="bricks"),
        "wood": Material("wood", (1.0, 1.0, 1.0), 0.5, texture="wood_planks"),  # oiled crates
    }


def scene_courtyard(texsets):
    sc = SceneData("courtyard")
    sc.materials = stone_materials()
    sc.textures = texsets
    tile = {m.name: texsets[m.texture].tile_m for m in sc.materials.values()}

    def B(name, mat, **kw):
        return MeshBuilder(name, mat, tile[mat], **kw)

    half = 11.0
    g = B("ground", "flagstone_ground")
    g.box((-half, -0.2, -half), (half, 0.0, half))
    sc.add(g.finish())

    # ruined perimeter walls (0.4 m thick, stepped tops); local x along the wall.
    # All stand in the ground (tops unchanged).  Corners: the west / east walls end
    # OVERLAP inside the north wall, and the north wall's outer ends reach OVERLAP
    # past their outer faces (so no faces are flush there); the west / east walls
    # go 2 x OVERLAP deep so that their bottoms are not coplanar with the north
    # wall's bottom where they overlap.
    wt, ov = 0.4, OVERLAP
    walls = [
        # name, rotation about y, centre-line point (T), xs, heights
        ("wall_north_0", 0.0, (0, 0, -9.0), [-9.6 - ov, -7.0, -4.6, -3.4, -1.2], [3.8, 3.5, 2.4, 3.1]),
        ("wall_north_1", 0.0, (0, 0, -9.0), [1.2, 3.0, 5.8, 7.4, 9.6 + ov], [3.6, 3.9, 2.7, 3.4]),
        # west wall: local +x -> world -z (rot +90 about y maps x->-z), outer face at x=-9.6;
        # its north end (z = -8.8, the north wall's inner face) reaches ov into that wall
        ("wall_west", 90.0, (-9.4, 0, 0), [-8.8 - ov, -5.0, -1.5, 0.8, 2.5], [3.4, 2.9, 2.0, 1.1]),
        ("wall_east", 90.0, (9.4, 0, 0), [-8.8 - ov, -6.0, -4.2, -2.0], [3.7, 3.2, 2.3]),
    ]
    for name, rdeg, T, xs, hs in walls:
        b = B(name, "stone_wall", R=rot_y(rdeg), T=T)
        if rdeg == 90.0:
            xs = [-x for x in xs][::-1]  # local x = -world z
            hs = hs[::-1]
        sink = ov if rdeg == 0.0 else 2 * ov
        b.skyline_wall(xs, [h + sink for h in hs], wt, y0=-sink)
        sc.add(b.finish())

    # portico: roof slab on four square pillars (large shadow); the pillars go
    # ov into the ground and ov up into the slab
    px0, px1, pz0, pz1 = 4.2, 8.2, -1.6, 2.2
    ph, ps = 3.2, 0.25
    for i, (x, z) in enumerate(((px0, pz0), (px1, pz0), (px0, pz1), (px1, pz1))):
        b = B(f"pillar_{i}", "brick")
        b.box((x - ps, -ov, z - ps), (x + ps, ph + ov, z + ps))
        sc.add(b.finish())
    b = B("roof_slab", "stone_wall")
    b.box((px0 - 0.7, ph, pz0 - 0.7), (px1 + 0.7, ph + 0.3, pz1 + 0.7))
    sc.add(b.finish())

    # two free-standing round columns (16-sided), one broken
    for i, (x, z, h) in enumerate(((0.4, 0.8, 3.4), (1.6, -5.2, 1.7))):
        b = B(f"column_{i}", "polished_stone")
        b.prism(x, z, 0.3, -ov, h, sides=16)
        sc.add(b.finish())

    # arch over two piers; the opening faces +z (towards the entrance camera).
    # Piers stand ov deep in the ground; the ring's feet reach ov down into the
    # piers, whose tops are ov / 2 above the springing line (so the ring's vertex
    # row there does not lie on the pier's top face).
    ax, az = -3.4, -1.5
    r_in, r_out, depth, pier_h = 1.2, 1.75, 0.6, 2.3
    for i, sx in enumerate((-1, 1)):
        b = B(f"arch_pier_{i}", "stone_wall")
        x0, x1 = sorted((ax + sx * r_in, ax + sx * r_out))
        b.box((x0 - 0.05, -ov, az - depth / 2 - 0.05), (x1 + 0.05, pier_h + ov / 2, az + depth / 2 + 0.05))
        sc.add(b.finish())
    b = B("arch_ring", "brick", T=(ax, 0.0, az))
    b.arch_ring(r_in, r_out, depth, pier_h, segments=12, leg=ov)
    sc.add(b.finish())

    # crates (y0: what they stand on -- the ground, or crate_0 for crate_2); each
    # reaches ov down into it, tops unchanged
    crates = [
        ("crate_0", (7.4, -6.6), 1.0, 0.0, 0.0),
        ("crate_1", (8.4, -5.2), 0.8, 22.0, 0.0),
        ("crate_2", (7.45, -6.55), 0.7, -12.0, 1.0),
        ("crate_3", (2.2, 3.6), 0.9, 35.0, 0.0),
        ("crate_4", (-7.8, 1.5), 0.8, -20.0, 0.0),
    ]
    for name, (x, z), s, rdeg, y0 in crates:
        b = B(name, "wood", R=rot_y(rdeg), T=(x, y0, z))
        b.box((-s / 2, -ov, -s / 2), (s / 2, s, s / 2))
        sc.add(b.finish())

    cfg = {
        "geometry": "courtyard.glb",
        "sun": {"direction": [0.55, 0.58, 0.42], "irradiance": SUN_IRRADIANCE, "angular_diameter_deg": 2.0},
        "sky": {"radiance": SKY_RADIANCE},
        "bake": {"texel_density": 6.0, "samples": 256, "bounces": 6},
        "render": {"size": [320, 240], "exposure": 1.0},
        # entrance: standing in the north doorway looking south, against the sun
        "camera": [
            cam("entrance", [0.0, 1.7, -8.5], [2.0, 1.0, 3.0], 60.0),
            cam("overview", [-13.0, 15.0, 13.0], [0.5, 0.0, -2.5], 50.0),
            cam("arch", [-7.5, 1.6, 1.5], [-2.5, 1.2, -3.0], 60.0),
            cam("table", [0.9, 2.3, -1.5], [-1.0, 0.2, -4.5], 55.0),
        ],
        # dynamic soft shadows: a 10 deg light cone (5 x the sun's 2 deg, as Unreal's capsule
        # shadows pick it); 2.5 m reach: a 1.8 m walker's head shadow lands ~2.2 m away
        "shadows": {"cone_deg": 10.0, "influence": 2.5, "method": "exact"},
        # a walker through the arch (x = -3.4, between its piers; the "arch" camera) and out into
        # the sun in front of the "entrance" camera, passing 1 m south of column_0
        "occluder": [
            {"kind": "character", "path": [[-3.4, 0.0, -4.5], [-3.4, 0.0, 1.5], [1.8, 0.0, 2.0]], "speed": 1.3,
             "height": 1.8},
            # a table pushed slowly across the open ground north of the arch's shadow (the "table"
            # camera); its top's sun shadow lands ~0.9 m north-west of it; 1.5 m of influence
            {"kind": "prop", "mesh": "table.glb", "path": [[-1.6, 0.0, -4.4], [0.0, 0.0, -3.6]], "speed": 0.2,
             "rotation_deg": [0.0, 20.0, 0.0], "influence": 1.5},
        ],
    }
    return sc, cfg, "outdoor ruin (default scene)"


ROOM = dict(x=3.0, z=2.5, h=3.0, t=0.2, floor_t=0.1, win_z=(-0.6, 0.6), win_y=(0.9, 2.3))


def scene_room(texsets):
    sc = SceneData("room")
    sc.materials = {
        "plaster": Material("plaster", (0.72, 0.70, 0.66), 0.9, texture="plaster_bumps"),
        "wood_floor": Material("wood_floor", (1.0, 1.0, 1.0), 1.0, texture="varnished_planks"),
        "wood_furniture": Material("wood_furniture", (1.0, 1.0, 1.0), 0.45, texture="wood_planks"),
        "flagstone_ground": Material("flagstone_ground", (1.0, 1.0, 1.0), 0.9, texture="flagstones"),
    }
    sc.textures = texsets
    tile = {m.name: texsets[m.texture].tile_m if m.texture else 1.0 for m in sc.materials.values()}

    def B(name, mat, **kw):
        return MeshBuilder(name, mat, tile[mat], **kw)

    X, Z, H, t, ft = ROOM["x"], ROOM["z"], ROOM["h"], ROOM["t"], ROOM["floor_t"]
    (wz0, wz1), (wy0, wy1) = ROOM["win_z"], ROOM["win_y"]
    ov = OVERLAP

    g = B("ground", "flagstone_ground")  # outside, 3 m beyond the walls, under the floor
    g.box((-X - t - 3.0, -ft - 0.2, -Z - t - 3.0), (X + t + 3.0, -ft, Z + t + 3.0))
    sc.add(g.finish())
    # floor slab: top at 0, sunk ov into the ground, ov wider than the walls' outside
    # (a 3 cm plinth) so that no wall face is flush with a floor face
    b = B("floor", "wood_floor")
    b.box((-X - t - ov, -ft - ov, -Z - t - ov), (X + t + ov, 0.0, Z + t + ov))
    sc.add(b.finish())
    # ceiling slab: bottom at H, ov wider than the walls' outside (a 3 cm eave);
    # the walls reach ov up into it
    b = B("ceiling", "plaster")
    b.box((-X - t - ov, H, -Z - t - ov), (X + t + ov, H + t, Z + t + ov))
    sc.add(b.finish())

    # the four walls as ONE closed solid (a rectangular ring with the west window
    # cut through it): separate wall boxes would either touch (T-junctions at the
    # corners and around the window) or, flush as they are, overlap coplanar.
    # y from -ov (in the floor slab) to H + ov (in the ceiling slab).
    b = B("walls", "plaster")
    y0, y1 = -ov, H + ov
    ox, oz, ix, iz = X + t, Z + t, X, Z
    outer = [(-ox, -oz), (ox, -oz), (ox, oz), (-ox, oz)]
    inner = [(-ix, -iz), (ix, -iz), (ix, iz), (-ix, iz)]
    for y, n in ((y1, (0, 1, 0)), (y0, (0, -1, 0))):
        b.holed_poly([(x, y, z) for x, z in outer], [(x, y, z) for x, z in inner], n)
    b.flat_poly([(-ox, y0, -oz), (ox, y0, -oz), (ox, y1, -oz), (-ox, y1, -oz)], (0, 0, -1))  # north, outside
    b.flat_poly([(-ox, y0, oz), (ox, y0, oz), (ox, y1, oz), (-ox, y1, oz)], (0, 0, 1))  # south, outside
    b.flat_poly([(ox, y0, -oz), (ox, y0, oz), (ox, y1, oz), (ox, y1, -oz)], (1, 0, 0))  # east, outside
    b.flat_poly([(-ix, y0, -iz), (ix, y0, -iz), (ix, y1, -iz), (-ix, y1, -iz)], (0, 0, 1))  # north, inside
    b.flat_poly([(-ix, y0, iz), (ix, y0, iz), (ix, y1, iz), (-ix, y1, iz)], (0, 0, -1))  # south, inside
    b.flat_poly([(ix, y0, -iz), (ix, y0, iz), (ix, y1, iz), (ix, y1, -iz)], (-1, 0, 0))  # east, inside
    win = [(wy0, wz0), (wy0, wz1), (wy1, wz1), (wy1, wz0)]
    for x, zz, n in ((-ox, oz, (-1, 0, 0)), (-ix, iz, (1, 0, 0))):  # west, outside / inside, with the window
        rect = [(x, y0, -zz), (x, y0, zz), (x, y1, zz), (x, y1, -zz)]
        b.holed_poly(rect, [(x, y, z) for y, z in win], n)
    b.flat_poly([(-ox, wy0, wz0), (-ix, wy0, wz0), (-ix, wy0, wz1), (-ox, wy0, wz1)], (0, 1, 0))  # sill
    b.flat_poly([(-ox, wy1, wz0), (-ix, wy1, wz0), (-ix, wy1, wz1), (-ox, wy1, wz1)], (0, -1, 0))  # lintel
    b.flat_poly([(-ox, wy0, wz0), (-ix, wy0, wz0), (-ix, wy1, wz0), (-ox, wy1, wz0)], (0, 0, 1))  # jamb
    b.flat_poly([(-ox, wy0, wz1), (-ix, wy0, wz1), (-ix, wy1, wz1), (-ox, wy1, wz1)], (0, 0, -1))  # jamb
    sc.add(b.finish())

    # furniture: legs and boxes reach ov down into the floor, table / bench legs
    # ov up into the top board (tops unchanged)
    b = B("table", "wood_furniture", T=(-0.2, 0.0, -0.7))
    tw, td, th, tt, lg = 1.4, 0.8, 0.75, 0.05, 0.06
    b.box((-tw / 2, th - tt, -td / 2), (tw / 2, th, td / 2))
    for sx in (-1, 1):
        for sz in (-1, 1):
            cx, cz = sx * (tw / 2 - 0.08), sz * (td / 2 - 0.08)
            b.box((cx - lg / 2, -ov, cz - lg / 2), (cx + lg / 2, th - tt + ov, cz + lg / 2))
    sc.add(b.finish())
    b = B("bench", "wood_furniture", T=(0.4, 0.0, -2.15))
    bw, bd, bh, bt = 1.8, 0.4, 0.45, 0.05
    b.box((-bw / 2, bh - bt, -bd / 2), (bw / 2, bh, bd / 2))
    for sx in (-1, 1):
        cx = sx * (bw / 2 - 0.15)
        b.box((cx - 0.04, -ov, -bd / 2 + 0.03), (cx + 0.04, bh - bt + ov, bd / 2 - 0.03))
    sc.add(b.finish())
    for name, (x, z), s, rdeg in (("box_0", (2.2, 1.6), 0.6, 15.0), ("box_1", (1.3, 2.0), 0.45, -25.0)):
        b = B(name, "wood_furniture", R=rot_y(rdeg), T=(x, 0.0, z))
        b.box((-s / 2, -ov, -s / 2), (s / 2, s, s / 2))
        sc.add(b.finish())
    # a round barrel: smooth curved sides, so the room has lightmap seams to stitch (issue #4)
    b = B("barrel", "wood_furniture", T=(-1.6, 0.0, 1.5))
    b.prism(0.0, 0.0, 0.3, -ov, 0.8, sides=24)
    sc.add(b.finish())

    sun_dir = room_sun_direction()
    cfg = {
        "geometry": "room.glb",
        "sun": {
            "direction": [round(float(v), 4) for v in sun_dir],
            "irradiance": SUN_IRRADIANCE,
            "angular_diameter_deg": 1.0,
        },
        "sky": {"radiance": SKY_RADIANCE},
        "bake": {"texel_density": 16.0, "samples": 256, "bounces": 12},
        "render": {"size": [320, 240], "exposure": 4.0},  # lit through one window only: darker
        "camera": [
            cam("inside", [1.8, 1.5, 2.0], [-2.0, 1.0, -0.5], 70.0),
            cam("corner", [-2.7, 2.5, 2.2], [0.4, 0.3, -1.0], 65.0),
        ],
        "shadows": {"cone_deg": 20.0, "influence": 2.0, "method": "exact"},  # shadowstudy: best cone (issues #4, #13)
        # a walker through the window's sun patch (x = -1.35, z in [-1.1, 0.05]: its shadow falls
        # towards the table), then east between the table (z > -1.1) and the bench (z < -1.95);
        # in view of both cameras, 0.45 m clear of the table and 0.9 m of the barrel
        "occluder": [
            {"kind": "character", "path": [[-1.35, 0.0, 0.8], [-1.35, 0.0, -1.55], [1.8, 0.0, -1.55]], "speed": 1.1,
             "height": 1.75},
            # an open crate slid along the window wall, in the sun from the window: its shadow
            # falls into the sun patch east of it (the walker passes 0.15 m clear)
            {"kind": "prop", "mesh": "crate.glb", "path": [[-2.1, 0.0, -0.5], [-2.1, 0.0, 0.1]], "speed": 0.1,
             "rotation_deg": [0.0, -15.0, 0.0], "influence": 1.0},
        ],
    }
    return sc, cfg, "interior with a west window, sun patch on the floor"


def room_sun_direction():
    """Towards the sun: from the west (-x), elevation 38 deg, slightly from +z."""
    el, az = math.radians(38.0), math.radians(18.0)
    return np.array([-math.cos(el) * math.cos(az), math.sin(el), math.cos(el) * math.sin(az)])


def room_sun_patch(sun_dir):
    """Where the window's light lands: project the opening's corners along -sun.

    Returns the floor-plane (y=0) hit points of the opening's 8 corners (outer and
    inner face of the 0.2 m wall, alternating); main() asserts the inner ones are
    inside the room.  check_scenes.py ray-casts the actual lit patch."""
    X = ROOM["x"]
    (wz0, wz1), (wy0, wy1) = ROOM["win_z"], ROOM["win_y"]
    d = -np.asarray(sun_dir, float)
    hits = []
    for y in (wy0, wy1):
        for z in (wz0, wz1):
            for x_face in (-X - ROOM["t"], -X):  # outer and inner edge of the opening
                p = np.array([x_face, y, z])
                s = -p[1] / d[1]
                hits.append(p + s * d)
    return np.array(hits)


# --------------------------------------------------------------------------


# --------------------------------------------------------------------------
# rigid props (issue #6): dynamic occluders with a mesh of their own, not in the scene's glb
# (they move, so the lightmap never sees them); untextured, so our probe-lit drawing and Mitsuba
# shade the same material.  Local frame: standing on y = 0, centred on x = z = 0.
# --------------------------------------------------------------------------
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


def write_prop(sc: SceneData, folder: str, name: str):
    out = OUT_DIR / folder / name
    gltf, blob = build_gltf(sc)
    write_glb(out, gltf, blob)
    ntri = sum(len(m.faces) for m in sc.meshes)
    print(f"{out.relative_to(HERE.parent)}: {out.stat().st_size / 1024:.0f} KiB, {ntri} triangles")


def write_scene(sc: SceneData, cfg: dict, comment: str):
    out = OUT_DIR / sc.name
    out.mkdir(parents=True, exist_ok=True)
    gltf, blob = build_gltf(sc)
    glb = out / cfg["geometry"]
    write_glb(glb, gltf, blob)
    strengths = {
        m.name: max(m.emissive)
        for m in sc.materials.values()
        if m.emissive is not None and any(x.material == m.name for x in sc.meshes)
    }
    if strengths:
        add_emissive_strength(glb, strengths)
    write_toml(out / "scene.toml", cfg, comment)
    ntri = sum(len(m.faces) for m in sc.meshes)
    area = sum(m.area for m in sc.meshes)
    print(
        f"{glb.relative_to(HERE.parent)}: {glb.stat().st_size / 1024:.0f} KiB, {len(sc.meshes)} meshes, "
        f"{ntri} triangles, {area:.1f} m^2"
    )
    return glb


def main(argv=None):
    planks = tex_wood_planks()
    sets = (tex_stone_blocks(), tex_bricks(), tex_flagstones(), planks, tex_varnished_planks(planks), tex_plaster_bumps())
    texsets = {ts.name: ts for ts in sets}
    for ts in texsets.values():
        albedo = "none" if ts.albedo is None else np.round(ts.mean_albedo(), 3).tolist()
        rough = "" if ts.roughness is None else f", roughness {ts.roughness.min():.2f}-{ts.roughness.max():.2f}"
        print(f"texture {ts.name}: mean linear albedo {albedo}, tile {ts.tile_m} m{rough}")
    sun = room_sun_direction()
    patch = room_sun_patch(sun)
    X, Z = ROOM["x"], ROOM["z"]
    inner = patch[1::2]  # through the inner edge of the opening
    assert np.all(inner[:, 0] > -X + 0.5) and np.all(inner[:, 0] < X) and np.all(np.abs(inner[:, 2]) < Z), inner
    print("room sun patch on the floor (x, z):", np.round(inner[:, [0, 2]], 2).tolist())
    for sc, cfg, comment in (scene_cornell(), scene_courtyard(texsets), scene_room(texsets)):
        write_scene(sc, cfg, comment)
    write_prop(prop_table(), "courtyard", "table.glb")
    write_prop(prop_crate(), "room", "crate.glb")


if __name__ == "__main__":
    main(sys.argv[1:])
