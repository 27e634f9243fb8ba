"""Colour and texture maps: sRGB <-> linear conversions, and TextureSet, one material's maps
(linear albedo, a height field in metres, optional roughness) with their PNG encodings (albedo
as sRGB, the normal map made from the height field in the glTF / OpenGL tangent-space
convention, roughness as a glTF metallicRoughnessTexture)."""

from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np
from PIL import Image


def linear_to_srgb(x):
    x = np.clip(x, 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)


def srgb_to_linear(x):
    x = np.asarray(x, dtype=np.float64)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4))


def srgb8(rgb):
    """sRGB 0..255 triple -> linear float triple."""
    return srgb_to_linear(np.asarray(rgb, dtype=np.float64) / 255.0)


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
