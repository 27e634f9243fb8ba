"""GPU copies of a scene and its bake: atlas meshes, materials, the SH lightmap texture array.

Passes build their own vertex arrays from these buffers (a VAO binds one program's attribute
locations), through `vertex_array`, which pads the attributes a program does not read.
"""

from __future__ import annotations

from dataclasses import dataclass

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Material, Scene

# Interleaved vertex layout, attribute names after glTF: (name, float count).
VERTEX_LAYOUT = (("in_position", 3), ("in_normal", 3), ("in_texcoord_0", 2), ("in_texcoord_1", 2))
LIGHTMAP_LAYERS = 9  # SH L2 coefficients, one texture layer each


@dataclass
class GpuMesh:
    vbo: moderngl.Buffer  # VERTEX_LAYOUT, float32
    ibo: moderngl.Buffer  # int32 triangles
    material: int
    triangles: int


@dataclass
class GpuMaterial:
    base_color: np.ndarray  # (3,) linear factor
    emission: np.ndarray  # (3,) radiance
    texture: moderngl.Texture  # linear RGBA16F with mipmaps; 1x1 white when untextured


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
    if bake.sh.ndim != 4 or bake.sh.shape[2:] != (LIGHTMAP_LAYERS, 3):
        raise DirlightError(f"bake SH lightmap has shape {bake.sh.shape}, expected (H, W, 9, 3)")


def lightmap_layers(sh: np.ndarray, precision: str = "auto") -> tuple[np.ndarray, str]:
    """(H, W, 9, 3) SH -> ((9, H, W, C) upload array, dtype "f2" or "f4").

    "auto" keeps the upload lossless: half floats (RGBA16F, half the bandwidth) when every value
    is exactly a half (true for bakes read from their half-float EXR), else RGB32F.
    """
    layers = np.ascontiguousarray(np.transpose(sh, (2, 0, 1, 3)), dtype=np.float32)
    if precision == "auto":
        with np.errstate(over="ignore"):
            precision = "f2" if np.array_equal(layers.astype(np.float16).astype(np.float32), layers) else "f4"
    if precision == "f2":
        pad = np.zeros(layers.shape[:3] + (1,), np.float32)  # RGBA: RGB16F rows are badly aligned
        return np.concatenate([layers, pad], -1).astype(np.float16), "f2"
    if precision == "f4":
        return layers, "f4"
    raise ValueError(f"lightmap precision must be auto, f2 or f4, got {precision!r}")


def _material_texture(ctx: moderngl.Context, mat: Material) -> moderngl.Texture:
    img = mat.base_color_texture
    if img is None:
        tex = ctx.texture((1, 1), 4, np.ones(4, np.float16).tobytes(), dtype="f2")
        tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
        return tex
    if img.ndim != 3 or img.shape[2] != 3:
        raise DirlightError(f"material '{mat.name}': base colour texture has shape {img.shape}, expected (H, W, 3)")
    rgba = np.concatenate([img, np.ones(img.shape[:2] + (1,), img.dtype)], -1).astype(np.float16)
    tex = ctx.texture((img.shape[1], img.shape[0]), 4, np.ascontiguousarray(rgba).tobytes(), dtype="f2")
    tex.repeat_x = tex.repeat_y = True
    tex.build_mipmaps()
    # Trilinear, no anisotropy: llvmpipe's anisotropic path blurs even at 1 texel per pixel
    # (tests/test_viewer_render.py::test_texture_times_factor_and_texture_rows fails with it).
    tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
    return tex


def _vertices(scene: Scene, bake: Bake, i: int) -> np.ndarray:
    """Atlas mesh i -> (k, 10) float32 interleaved VERTEX_LAYOUT."""
    mesh, atlas = scene.meshes[i], bake.atlas[i]
    uv0 = mesh.uv0[atlas.vmap] if mesh.uv0 is not None else np.zeros((len(atlas.vmap), 2), np.float32)
    cols = [mesh.positions[atlas.vmap], mesh.normals[atlas.vmap], uv0, atlas.uv1]
    return np.ascontiguousarray(np.concatenate(cols, axis=1), dtype=np.float32)


class SceneResources:
    """Uploads once; `release()` frees every GL object it made."""

    def __init__(self, ctx: moderngl.Context, scene: Scene, bake: Bake, precision: str = "auto") -> None:
        check_bake(scene, bake)
        self.ctx = ctx
        self.materials = [GpuMaterial(np.asarray(m.base_color, np.float32), np.asarray(m.emission, np.float32),
                                      _material_texture(ctx, m)) for m in scene.materials]
        self.meshes: list[GpuMesh] = []
        for i, atlas in enumerate(bake.atlas):
            if atlas.indices.size == 0:
                continue
            self.meshes.append(GpuMesh(
                vbo=ctx.buffer(_vertices(scene, bake, i).tobytes()),
                ibo=ctx.buffer(np.ascontiguousarray(atlas.indices, np.int32).tobytes()),
                material=scene.meshes[i].material,
                triangles=len(atlas.indices),
            ))
        layers, dtype = lightmap_layers(bake.sh, precision)
        h, w = bake.sh.shape[:2]
        self.lightmap = ctx.texture_array((w, h, LIGHTMAP_LAYERS), layers.shape[-1], layers.tobytes(), dtype=dtype)
        self.lightmap.filter = (moderngl.LINEAR, moderngl.LINEAR)
        self.lightmap.repeat_x = self.lightmap.repeat_y = False  # CLAMP_TO_EDGE
        self.lightmap_dtype = dtype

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
            mat.texture.release()
        self.lightmap.release()
