"""GPU copies of a scene and its bake: atlas meshes (with tangents and COLOR_0), materials (base
colour + alpha, normal and metallic-roughness textures, alpha mode, sidedness), the specular LUT
and the lightmaps.

Alpha (glTF 2.0 §3.9.4): the base colour texture is uploaded as RGBA, its alpha channel
Material.alpha_texture (1 where the material has none), so coverage = u_alpha x texture.a x
COLOR_0.a needs no extra fetch. Meshes without COLOR_0 get white (1, 1, 1, 1) vertex colours.

Passes build their own vertex arrays from these buffers (a VAO binds one program's attribute
locations), through `vertex_array`, which pads the attributes a program does not read.

Lightmaps are uploaded on first use (`lightmap_texture(name)`), so a frame that shades with one
mode holds only that mode's maps: colour maps as RGBA16F, the unit direction as RGBA8
(d * 0.5 + 0.5, part of the storage a mode is charged for), the SH packed into a 7-layer RGBA
array (`pack_sh`: 27 coefficients in 28 slots, two fewer filtered fetches per pixel than one
layer per coefficient; unpacked by sh_lightmap_coeffs in shaders/include/sh.glsl).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Material, Scene
from baker.sides import for_atlas
from baker.tangents import mesh_tangents
from viewer.shading import NOSUN, SUN_MASK, encode_direction, layer_maps, spec_lut

# Interleaved vertex layout, attribute names after glTF: (name, float count).
VERTEX_LAYOUT = (("in_position", 3), ("in_normal", 3), ("in_tangent", 4), ("in_texcoord_0", 2),
                 ("in_texcoord_1", 2), ("in_color_0", 4))
VERTEX_FLOATS = sum(n for _, n in VERTEX_LAYOUT)
SH_COEFFS = 9  # SH L2 coefficients per texel, RGB each
LIGHTMAP_LAYERS = 7  # RGBA layers of the packed SH array: 28 slots for the 27 values (pack_sh)
FLAT_NORMAL = (0.5, 0.5, 1.0)  # the tangent-space texel of an unperturbed normal
ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")


@dataclass
class GpuMesh:
    vbo: moderngl.Buffer  # VERTEX_LAYOUT, float32
    ibo: moderngl.Buffer  # int32 triangles
    material: int
    triangles: int
    bounds: np.ndarray | None = None  # (2, 3) world-space min and max of its vertices


@dataclass
class GpuMaterial:
    base_color: np.ndarray  # (3,) linear factor
    emission: np.ndarray  # (3,) radiance
    texture: moderngl.Texture  # linear RGBA16F with mipmaps; 1x1 white when untextured
    normal_texture: moderngl.Texture  # RGBA16F tangent space in [0, 1]; 1x1 FLAT_NORMAL when none
    metallic_roughness: moderngl.Texture  # RG16F (roughness, metallic); 1x1 white when none
    roughness: float  # glTF roughnessFactor (multiplies the texture)
    metallic: float  # glTF metallicFactor
    normal_scale: float  # glTF normalTexture.scale
    specular: float = 1.0  # KHR_materials_specular specularFactor (scales the dielectric lobe)
    # (3,) its specularColorFactor, linear: f0_d = min(0.04 specular_color, 1) specular
    specular_color: np.ndarray = field(default_factory=lambda: np.ones(3, np.float32))
    alpha_mode: str = "OPAQUE"  # glTF alphaMode: OPAQUE ignores alpha; MASK and BLEND discard (LightmapPass)
    alpha_cutoff: float = 0.5  # glTF alphaCutoff (MASK)
    alpha: float = 1.0  # baseColorFactor[3]
    double_sided: bool = False  # glTF doubleSided: False culls back faces
    min_roughness: float = 1.0  # Material.least_roughness: the least roughness it is drawn with

    @property
    def alpha_tested(self) -> bool:
        """Whether drawing it may discard fragments (MASK, BLEND): the ALPHA_TEST program variant."""
        return self.alpha_mode != "OPAQUE"

    def textures(self) -> tuple[moderngl.Texture, ...]:
        return self.texture, self.normal_texture, self.metallic_roughness


@lru_cache(maxsize=1)
def _spec_lut_bytes() -> bytes:
    return np.ascontiguousarray(spec_lut(), np.float32).tobytes()


def check_bake(scene: Scene, bake: Bake) -> None:
    """The bake's atlas must describe this scene's meshes (same count, vertex maps in range)."""
    if len(bake.atlas) != len(scene.meshes):
        raise DirlightError(f"bake has {len(bake.atlas)} atlas meshes but the scene has {len(scene.meshes)}; rebake")
    for i, (a, m) in enumerate(zip(bake.atlas, scene.meshes, strict=True)):
        n = len(m.positions)
        if a.vmap.size and (a.vmap.min() < 0 or a.vmap.max() >= n):
            raise DirlightError(f"bake atlas mesh {i} refers to vertices outside mesh '{m.name}'; rebake")
        if a.uv1.shape != (len(a.vmap), 2) or (a.indices.size and a.indices.max() >= len(a.vmap)):
            raise DirlightError(f"bake atlas mesh {i} is inconsistent (uv1 {a.uv1.shape}, {len(a.vmap)} vertices)")
    if bake.sh.ndim != 4 or bake.sh.shape[2:] != (SH_COEFFS, 3):
        raise DirlightError(f"bake SH lightmap has shape {bake.sh.shape}, expected (H, W, 9, 3)")


def pack_sh(sh: np.ndarray) -> np.ndarray:
    """(..., 9, 3) SH -> (..., 7, 4): the 27 values coefficient-major (slot 3 k + c, k the
    coefficient, c the channel) in the 28 slots of 7 RGBA texels, the last slot 0. Four
    coefficients fill three texels; GLSL twin: sh_unpack in shaders/include/sh.glsl."""
    sh = np.asarray(sh)
    if sh.shape[-2:] != (SH_COEFFS, 3):
        raise ValueError(f"SH must have shape (..., {SH_COEFFS}, 3), got {sh.shape}")
    flat = sh.reshape(sh.shape[:-2] + (SH_COEFFS * 3,))
    pad = np.zeros(sh.shape[:-2] + (LIGHTMAP_LAYERS * 4 - SH_COEFFS * 3,), sh.dtype)
    return np.concatenate([flat, pad], -1).reshape(sh.shape[:-2] + (LIGHTMAP_LAYERS, 4))


def unpack_sh(packed: np.ndarray) -> np.ndarray:
    """(..., 7, 4) packed SH (pack_sh) -> (..., 9, 3)."""
    packed = np.asarray(packed)
    if packed.shape[-2:] != (LIGHTMAP_LAYERS, 4):
        raise ValueError(f"packed SH must have shape (..., {LIGHTMAP_LAYERS}, 4), got {packed.shape}")
    flat = packed.reshape(packed.shape[:-2] + (LIGHTMAP_LAYERS * 4,))
    return flat[..., : SH_COEFFS * 3].reshape(packed.shape[:-2] + (SH_COEFFS, 3))


def lightmap_layers(sh: np.ndarray, precision: str = "auto") -> tuple[np.ndarray, str]:
    """(H, W, 9, 3) SH -> ((7, H, W, 4) packed upload array (pack_sh), dtype "f2" or "f4").

    "auto" keeps the upload lossless: half floats (RGBA16F, half the bandwidth) when every value
    is exactly a half (true for bakes read from their half-float EXR), else RGBA32F.
    """
    layers = np.ascontiguousarray(np.moveaxis(pack_sh(np.asarray(sh, np.float32)), 2, 0))
    if precision == "auto":
        with np.errstate(over="ignore"):
            precision = "f2" if np.array_equal(layers.astype(np.float16).astype(np.float32), layers) else "f4"
    if precision == "f2":
        return layers.astype(np.float16), "f2"
    if precision == "f4":
        return layers, "f4"
    raise ValueError(f"lightmap precision must be auto, f2 or f4, got {precision!r}")


def _image_texture(ctx: moderngl.Context, mat: Material, img: np.ndarray | None, what: str, channels: int,
                   default: tuple[float, ...], alpha: np.ndarray | None = None) -> moderngl.Texture:
    """(H, W, channels) float image, row 0 at v = 0 -> half-float texture with mipmaps (4
    components for 3-channel images: RGB16F rows are badly aligned); 1x1 `default` when None.
    alpha (H, W), with channels 3 only: the 4th component (1 where None); with no image, the
    colour is `default` on alpha's grid."""
    comps = 4 if channels == 3 else channels
    if alpha is not None:
        alpha = np.asarray(alpha, np.float32)
        if alpha.ndim != 2 or (img is not None and np.shape(img)[:2] != alpha.shape):
            raise DirlightError(f"material '{mat.name}': alpha texture has shape {alpha.shape}, expected (H, W)"
                                + (f" = {np.shape(img)[:2]} as the {what} texture" if img is not None else ""))
        if not np.isfinite(alpha).all():
            raise DirlightError(f"material '{mat.name}': alpha texture has non-finite values")
        if img is None:
            img = np.broadcast_to(np.asarray(default, np.float32)[:channels], alpha.shape + (channels,))
    if img is None:
        texel = np.array(list(default) + [1.0] * (comps - len(default)), np.float16)
        tex = ctx.texture((1, 1), comps, texel.tobytes(), dtype="f2")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex
    img = np.asarray(img, np.float32)
    if img.ndim != 3 or img.shape[2] != channels:
        raise DirlightError(f"material '{mat.name}': {what} texture has shape {img.shape}, expected (H, W, {channels})")
    if comps != channels:
        a = np.ones(img.shape[:2], np.float32) if alpha is None else np.clip(alpha, 0.0, 1.0)
        img = np.concatenate([img, a[..., None]], -1)
    tex = ctx.texture((img.shape[1], img.shape[0]), comps, np.ascontiguousarray(img.astype(np.float16)).tobytes(),
                      dtype="f2")
    tex.repeat_x = tex.repeat_y = True
    tex.build_mipmaps()
    # Trilinear, no anisotropy: llvmpipe's anisotropic path blurs even at 1 texel per pixel
    # (tests/test_viewer_render.py::test_texture_times_factor_and_texture_rows fails with it).
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex


def _specular_color(mat: Material) -> np.ndarray:
    """(3,) float32 KHR_materials_specular specularColorFactor (white for a Material without one)."""
    c = np.asarray(getattr(mat, "specular_color", (1.0, 1.0, 1.0)), np.float64)
    if c.shape != (3,) or not np.isfinite(c).all() or (c < 0).any():
        raise DirlightError(f"material '{mat.name}': specular_color must be 3 non-negative numbers, got {c.tolist()}")
    return c.astype(np.float32)


def _gpu_material(ctx: moderngl.Context, mat: Material) -> GpuMaterial:
    mode = str(getattr(mat, "alpha_mode", "OPAQUE"))
    if mode not in ALPHA_MODES:
        raise DirlightError(f"material '{mat.name}': alphaMode {mode!r} is not one of {', '.join(ALPHA_MODES)}")
    alpha_tex = getattr(mat, "alpha_texture", None) if mode != "OPAQUE" else None  # OPAQUE ignores alpha
    return GpuMaterial(
        base_color=np.asarray(mat.base_color, np.float32), emission=np.asarray(mat.emission, np.float32),
        texture=_image_texture(ctx, mat, mat.base_color_texture, "base colour", 3, (1.0, 1.0, 1.0), alpha_tex),
        normal_texture=_image_texture(ctx, mat, getattr(mat, "normal_texture", None), "normal", 3, FLAT_NORMAL),
        metallic_roughness=_image_texture(ctx, mat, getattr(mat, "metallic_roughness_texture", None),
                                          "metallic-roughness", 2, (1.0, 1.0)),
        roughness=float(getattr(mat, "roughness", 1.0)), metallic=float(getattr(mat, "metallic", 0.0)),
        normal_scale=float(getattr(mat, "normal_scale", 1.0)), specular=float(getattr(mat, "specular", 1.0)),
        specular_color=_specular_color(mat),
        alpha_mode=mode, alpha_cutoff=float(getattr(mat, "alpha_cutoff", 0.5)),
        alpha=float(getattr(mat, "alpha", 1.0)), double_sided=bool(getattr(mat, "double_sided", False)),
        min_roughness=mat.least_roughness(),
    )


def _bounds(positions: np.ndarray) -> np.ndarray:
    """(k, 3) positions -> (2, 3) their min and max."""
    p = np.asarray(positions, np.float64).reshape(-1, 3)
    return np.stack([p.min(0), p.max(0)]) if len(p) else np.zeros((2, 3))


def _vertices(scene: Scene, bake: Bake, i: int) -> np.ndarray:
    """Atlas mesh i -> (k, VERTEX_FLOATS) float32 interleaved VERTEX_LAYOUT."""
    mesh, atlas = scene.meshes[i], bake.atlas[i]
    uv0 = mesh.uv0[atlas.vmap] if mesh.uv0 is not None else np.zeros((len(atlas.vmap), 2), np.float32)
    # Tangents per source vertex: the atlas splits vertices along charts, not along uv0 seams.
    tangents = mesh_tangents(mesh)[atlas.vmap]
    colors = getattr(mesh, "colors", None)
    if colors is None:
        colors = np.ones((len(atlas.vmap), 4), np.float32)
    else:
        colors = np.asarray(colors, np.float32)
        if colors.shape != (len(mesh.positions), 4):
            raise DirlightError(f"mesh '{mesh.name}': COLOR_0 has shape {colors.shape}, expected "
                                f"({len(mesh.positions)}, 4)")
        colors = colors[atlas.vmap]
    cols = [mesh.positions[atlas.vmap], mesh.normals[atlas.vmap], tangents, uv0, atlas.uv1, colors]
    return np.ascontiguousarray(np.concatenate(cols, axis=1), dtype=np.float32)


def lightmap_upload(name: str, img: np.ndarray, partner: np.ndarray | None = None) -> tuple[bytes, int, str]:
    """Bake.maps[name] (H, W, 3) -> (texel bytes, components, dtype) as uploaded.

    Directions: RGBA8 unorm d * 0.5 + 0.5. The ambient + directional pair is packed into 6 halves:
    "ambient*" as RGBA16F (a.r, a.g, a.b, c.r) and "directional*" as RG16F (c.g, c.b), with
    `partner` the other map of the pair (16 bytes per texel with the direction, not 20). Every
    other map RGBA16F."""
    img = np.asarray(img, np.float32)
    h, w = img.shape[:2]
    if name.startswith("direction") and not name.startswith("directional"):
        rgba = np.concatenate([encode_direction(img), np.full((h, w, 1), 255, np.uint8)], -1)
        return np.ascontiguousarray(rgba).tobytes(), 4, "f1"  # "f1" = GL_RGBA8 unorm ("u1" is RGBA8UI)
    if name.startswith("ambient") and partner is not None:
        packed, comps = np.concatenate([img, np.asarray(partner, np.float32)[..., :1]], -1), 4
    elif name.startswith("directional") and partner is not None:
        packed, comps = img[..., 1:3], 2
    else:
        packed, comps = np.concatenate([img, np.zeros((h, w, 1), np.float32)], -1), 4
    with np.errstate(over="ignore"):
        return np.ascontiguousarray(packed.astype(np.float16)).tobytes(), comps, "f2"


def sun_mask_upload(img: np.ndarray, encoding: str) -> tuple[bytes, int]:
    """Bake.maps["sun_mask"] (H, W, 3) V, D, W -> (bytes, components) as uploaded, unorm 8-bit:
    "visibility" R8 (V), "distance" RG8 (D, W) (baker.sunmask.encode)."""
    from baker.sunmask import check_encoding, encode

    enc = encode(np.asarray(img, np.float32))
    cols = [0] if check_encoding(encoding) == "visibility" else [1, 2]
    return np.ascontiguousarray(enc[..., cols]).tobytes(), len(cols)


class SceneResources:
    """Uploads meshes and materials once, lightmaps on first use; `release()` frees every GL object."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, bake: Bake, precision: str = "auto") -> None:
        scene = for_atlas(scene, len(bake.atlas))  # as the bake did: each side of a double-sided mesh its own (culled) mesh
        check_bake(scene, bake)
        self.ctx = ctx
        self.bake = bake
        self.precision = precision
        self.materials = [_gpu_material(ctx, m) for m in scene.materials]
        self.meshes: list[GpuMesh] = []
        for i, atlas in enumerate(bake.atlas):
            if atlas.indices.size == 0:
                continue
            self.meshes.append(GpuMesh(
                vbo=ctx.buffer(_vertices(scene, bake, i).tobytes()),
                ibo=ctx.buffer(np.ascontiguousarray(atlas.indices, np.int32).tobytes()),
                material=scene.meshes[i].material,
                triangles=len(atlas.indices),
                bounds=_bounds(scene.meshes[i].positions[atlas.vmap]),
            ))
        # RGB32F (A, B, D): include/brdf.glsl's specular_albedo
        self.spec_lut = ctx.texture(spec_lut().shape[1::-1], spec_lut().shape[2], _spec_lut_bytes(), dtype="f4")
        self.spec_lut.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.spec_lut.repeat_x = self.spec_lut.repeat_y = False  # CLAMP_TO_EDGE
        self._lightmaps: dict[str, moderngl.Texture] = {}
        self.lightmap_dtype: str | None = None  # the SH array's, once uploaded

    @property
    def lightmap(self) -> moderngl.Texture:
        """The SH lightmap texture array (uploaded on first use)."""
        return self.lightmap_texture("sh")

    def lightmap_texture(self, name: str) -> moderngl.Texture:
        """"sh" or a Bake.maps name -> its texture (LINEAR, CLAMP_TO_EDGE), uploaded once."""
        tex = self._lightmaps.get(name)
        if tex is not None:
            return tex
        if name in ("sh", "sh" + NOSUN):
            sh = self.bake.sh if name == "sh" else getattr(self.bake, "sh_nosun", None)
            if sh is None:
                raise DirlightError(f"bake {self.bake.folder or 'in memory'} has no sun layer; rebake")
            layers, dtype = lightmap_layers(sh, self.precision)
            h, w = sh.shape[:2]
            tex = self.ctx.texture_array((w, h, LIGHTMAP_LAYERS), layers.shape[-1], layers.tobytes(), dtype=dtype)
            self.lightmap_dtype = dtype
        elif name.startswith(SUN_MASK + ":"):
            img = (self.bake.maps or {}).get(SUN_MASK)
            if img is None:
                raise DirlightError(f"bake {self.bake.folder or 'in memory'} has no sun layer; rebake")
            data, comps = sun_mask_upload(img, name.split(":", 1)[1])
            tex = self.ctx.texture((img.shape[1], img.shape[0]), comps, data, dtype="f1")
        else:
            img = (self.bake.maps or {}).get(name)
            if img is None:  # every bake of format 2 carries them all (baker/bakefolder.py MAPS)
                where = self.bake.folder or "in memory"
                raise DirlightError(f"bake {where} has no '{name}' map; rebake")
            if img.shape != self.bake.sh.shape[:2] + (3,):
                raise DirlightError(f"bake map '{name}' has shape {img.shape}, expected {self.bake.sh.shape[:2] + (3,)}")
            partner = None
            if name.startswith(("ambient", "directional")):  # the pair shares one red channel
                other = name.replace("ambient", "directional") if name.startswith("ambient") else \
                    name.replace("directional", "ambient")
                partner = (self.bake.maps or {}).get(other)
                if partner is None:
                    raise DirlightError(f"bake {self.bake.folder or 'in memory'} has no '{other}' map; rebake")
            data, comps, dtype = lightmap_upload(name, img, partner)
            tex = self.ctx.texture((img.shape[1], img.shape[0]), comps, data, dtype=dtype)
        tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = False  # CLAMP_TO_EDGE
        self._lightmaps[name] = tex
        return tex

    def mode_textures(self, variant, encoding: str | None = None) -> dict[str, moderngl.Texture]:
        """The lightmaps shading `variant` (baker.variant.Variant) reads (with the sun layer: the
        _nosun maps and the mask), by viewer.shading.layer_maps name."""
        return {name: self.lightmap_texture(name) for name in layer_maps(variant, encoding)}

    def uploaded_bytes(self) -> int:
        """GPU bytes of the lightmaps uploaded so far (RGBA padding included)."""
        per = {"f1": 1, "f2": 2, "f4": 4}
        return sum(t.width * t.height * getattr(t, "layers", 1) * t.components * per[t.dtype]
                   for t in self._lightmaps.values())

    def vertex_array(self, prog: moderngl.Program, mesh: GpuMesh) -> moderngl.VertexArray:
        """VAO over the mesh for `prog`; attributes the program lacks become padding."""
        fmt, names = [], []
        for name, n in VERTEX_LAYOUT:
            if isinstance(prog.get(name, None), moderngl.Attribute):
                fmt.append(f"{n}f")
                names.append(name)
            else:
                fmt.append(f"{n * 4}x")
        return self.ctx.vertex_array(prog, [(mesh.vbo, " ".join(fmt), *names)], index_buffer=mesh.ibo,
                                     index_element_size=4)

    def release(self) -> None:
        for m in self.meshes:
            m.vbo.release()
            m.ibo.release()
        for mat in self.materials:
            for tex in mat.textures():
                tex.release()
        for tex in self._lightmaps.values():
            tex.release()
        self._lightmaps.clear()
        self.spec_lut.release()
