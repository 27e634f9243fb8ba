"""The scene's geometry types: what a glTF file loads into (baker/gltf.py) and a Scene holds
(baker/scene.py, which re-exports them): Material, Mesh, Light, and the number check both
parsers use. Both import this module, so neither needs the other's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from baker.errors import DirlightError


@dataclass
class Material:
    """A glTF metallic-roughness material, colours in linear RGB.

    Textures are (H, W, C) float32 arrays with row 0 at v = 0 (OpenGL orientation, as trimesh's
    V-flipped texture coordinates expect); base colour is already decoded from sRGB, the normal
    and metallic-roughness textures are linear data (no sRGB decoding; glTF 2.0 §3.9).
    The surface model the factors and textures feed is baker/brdf.py's:
    roughness = roughness x metallic_roughness_texture[..., 0], metallic = metallic x [..., 1];
    tangent-space normal n = normalize((2c - 1) * (normal_scale, normal_scale, 1)), +X along +u,
    +Y along +v of uv0 (v up), Z out of the surface.
    specular is KHR_materials_specular's specularFactor: it scales the dielectric specular lobe
    (0 = pure Lambert, as `mitsuba.cornell_box()`'s `diffuse`); the metal lobe ignores it, as the
    extension says. specular_color is its specularColorFactor: the dielectric layer's
    f0 = min(0.04 x specular_color, 1) x specular, f90 = specular. specularTexture and
    specularColorTexture are not sampled (read as 1; the loader warns).
    """

    name: str
    base_color: np.ndarray  # (3,) linear albedo factor
    emission: np.ndarray  # (3,) radiance, W/(m^2 sr), emissiveFactor x emissive_strength
    roughness: float = 1.0  # glTF roughnessFactor, perceptual roughness in [0, 1]
    metallic: float = 0.0  # glTF metallicFactor in [0, 1]
    base_color_texture: np.ndarray | None = None  # (H, W, 3) linear
    normal_texture: np.ndarray | None = None  # (H, W, 3) in [0, 1], tangent space
    normal_scale: float = 1.0  # glTF normalTexture.scale: multiplies the map's X and Y
    metallic_roughness_texture: np.ndarray | None = None  # (H, W, 2) (roughness, metallic) = (G, B)
    specular: float = 1.0  # KHR_materials_specular specularFactor in [0, 1]
    # (3,) KHR_materials_specular specularColorFactor, linear RGB >= 0 (may exceed 1)
    specular_color: np.ndarray = field(default_factory=lambda: np.ones(3))
    # glTF alpha (§3.9.4): coverage = alpha x alpha_texture(uv0) x COLOR_0.a (Mesh.colors)
    alpha_mode: str = "OPAQUE"  # "OPAQUE" | "MASK" (coverage < alpha_cutoff is a hole) | "BLEND"
    alpha_cutoff: float = 0.5  # glTF alphaCutoff, used by MASK only
    alpha: float = 1.0  # baseColorFactor[3]
    alpha_texture: np.ndarray | None = None  # (H, W) f32 alpha channel of baseColorTexture, row 0 at v = 0; None: opaque
    double_sided: bool = False  # glTF doubleSided; False: back faces are culled by the viewer
    index: int = -1  # position in the glTF's materials array (-1: the default material)

    def least_roughness(self) -> float:
        """The least perceptual roughness the material is drawn with: its factor times the least value
        of its metallic-roughness texture's roughness channel (filtering only averages texels)."""
        r = float(self.roughness)
        if self.metallic_roughness_texture is not None and np.size(self.metallic_roughness_texture):
            r *= float(np.min(self.metallic_roughness_texture[..., 0]))
        return r


@dataclass
class Mesh:
    """One glTF primitive, placed by one node, in world space.

    positions/normals (n, 3) f32 (normals unit, through the inverse transpose; flat and split
    where the file has no NORMAL), indices (m, 3) int32 counter-clockwise seen from the front
    (flipped for mirroring nodes), material an index into Scene.materials.
    uv0 (n, 2) f32 or None: the material's texture coordinates (the TEXCOORD_<texCoord> set of its
    base colour texture, else of its first texture, with KHR_texture_transform applied), v up:
    (u, 1 - v_gltf), matching textures stored with row 0 at v = 0.
    uv1 (n, 2) f32 or None: TEXCOORD_1 as the file has it, also v up: the artist's lightmap UV.
    tangents (n, 4) f32 or None: the file's TANGENT in world space (w the handedness, times the
    sign of the node's determinant); None where the file has none or no NORMAL.
    colors (n, 4) f32 or None: COLOR_0 as linear RGBA (alpha 1 for a VEC3 attribute).
    twin, back: set only by baker.sides.split_double_sided: the index of the other side's mesh
    (-1: none) and whether this is the back copy of a double-sided mesh."""

    name: str
    positions: np.ndarray
    normals: np.ndarray
    indices: np.ndarray
    material: int
    uv0: np.ndarray | None = None
    uv1: np.ndarray | None = None
    tangents: np.ndarray | None = None
    colors: np.ndarray | None = None
    twin: int = -1
    back: bool = False


@dataclass
class Light:
    """KHR_lights_punctual point or spot light; intensity = colour x intensity (W/sr per channel)."""

    kind: str
    position: np.ndarray  # (3,)
    direction: np.ndarray  # (3,) unit, where a spot light points
    intensity: np.ndarray  # (3,)
    range: float = math.inf
    inner_cone: float = 0.0  # radians
    outer_cone: float = math.pi / 4


def _num(value, where: str, lo: float, hi: float = math.inf) -> float:
    """value as a float when it is a number (not a bool) in [lo, hi], else one DirlightError naming `where`."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise DirlightError(f"{where} must be a number in [{lo}, {hi}], got {value!r}")
    return float(value)
