"""Mitsuba 3 ground truth for the viewer's images (docs/design.md §4.1 "The Mitsuba 3 reference").

The same geometry, materials, lights, sun, sky and camera as the baker and the viewer see, path
traced by Mitsuba (full global illumination, `MAX_DEPTH` bounces) in its `llvm_ad_rgb` variant on
Debian's LLVM 19 (`LIBLLVM`), or `scalar_rgb` where that cannot load (`variant()` says which ran;
the cache key holds it). This is the only module that imports Mitsuba, and it does so lazily:
importing this module is free, and the rest of the project runs without Mitsuba installed.

Conventions, each pinned by a test in tests/test_reference.py:
- Images are (h, w, 3) float32 linear radiance, row 0 = top of the image.
- Camera: pinhole at `position` looking at `target`, up +Y, vertical field of view; +X world
  appears on the right when looking down -Z. Box pixel filter, so geometry edges agree with a
  supersampled rasteriser.
- Texture V: our uv0 has v up (OpenGL) and our textures have row 0 at v = 0. Mitsuba's `bitmap`
  texture reads memory row v * H from the start of the buffer, so handing Mitsuba our array and
  our uvs unchanged samples the same texel as OpenGL does.
- Sun + sky are one `envmap` emitter (lat-long). Mitsuba maps a direction d to
  u = atan2(d.x, -d.z) / 2pi, v = acos(d.y) / pi; texel column x is centred at u = (x + 0.5) / W
  (periodic), row y sits at v = y / (H - 1) (row 0 = +Y, the last row = -Y); the map is
  interpolated bilinearly. `envmap_eval` is a numpy twin of that lookup, which lets us scale the
  sun disk so that the irradiance on a surface facing the sun equals `Sun.irradiance` exactly.
- Materials: glTF 2.0 Appendix B with KHR_materials_specular, exactly, through the Python BSDF
  plugin viewer/gltf_bsdf.py ("gltf_appendix_b"), which transcribes the numpy oracle baker/brdf.py
  (Mitsuba's built-ins are not Appendix B: `principled` was 5.5 % off, `roughplastic` 38 %).
  One-sided, as every Mitsuba BSDF is. Its textures: the base colour (factor x texture) and
  (roughness, metallic) (factors x texture) as raw bilinear bitmaps, which Mitsuba filters as the
  viewer does, alpha = max(roughness, MIN_ROUGHNESS)^2 taken per lookup like the viewer's; COLOR_0
  (Mesh.colors, RGB) multiplies the base colour through a "vertex_color" mesh attribute. A material
  with neither a specular layer (specularFactor 0) nor metal, and no COLOR_0, is Lambert exactly and
  renders as Mitsuba's own `diffuse` (as `mitsuba.cornell_box()` has it): same function, faster.
  Colours above 1 are only accepted from `raw` bitmaps, so every texture is one (1 x 1 for a constant).
- Normal maps: a `normalmap` BSDF around the above, given c' = ((2c - 1) (s, s, 1) + 1) / 2 (s the
  glTF normal scale) as a raw bitmap, which Mitsuba filters, maps to 2c' - 1 and normalises: the
  viewer's normalize((2c - 1) (s, s, 1)) exactly. Mitsuba reads the map in `si.sh_frame`: X along
  dp/du (Gram-Schmidt against the shading normal), Y = n x X, i.e. +v of our v-up uv0, which is
  MikkTSpace's frame for non-mirrored uvs (tangent w = +1); pinned by a test. Its terminator
  shadowing term (Estevez et al. 2019) is switched off, as the viewer has none; its flip of
  normals that face away from the viewer (Schuessler et al. 2017) is kept: without it such texels
  are black, while the viewer shades them with the unflipped normal. A mesh without uv0 ignores
  its normal map, and uses the textures' means for colour and roughness.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from baker.brdf import dielectric_f0
from baker.scene import Camera, Light, Material, Mesh, Scene, Sky, Sun
from viewer import gltf_bsdf
from viewer.imageio import read_exr, write_exr

REFERENCE_VERSION = 3  # bump when the rendered image for the same inputs changes (3: Appendix B plugin)
LIBLLVM = "/usr/lib/x86_64-linux-gnu/libLLVM-19.so"  # Debian's LLVM 19; llvm_ad_rgb crashes on 15/16
MAX_LANES = 1 << 25  # samples per Mitsuba render call (the wavefront); more spp go in several passes
MAX_DEPTH = 64  # path length limit; ground truth is full global illumination
SAMPLER = "multijitter"  # stratified per dimension: ~1.7x lower rel_mae than "independent" at equal spp
ENV_WIDTH_SKY = 256  # lat-long width (pixels) when there is no sun: the sky is smooth
ENV_WIDTH_MIN = 2048  # lat-long width bounds (pixels) when there is a sun
ENV_WIDTH_MAX = 8192
SUN_DIAMETER_TEXELS = 6.0  # at least this many envmap texels across the sun's diameter
SUN_COVERAGE_SAMPLES = 4  # per axis, sub-samples that anti-alias the sun disk per texel
SUN_QUADRATURE = 8  # per axis, midpoint sub-samples per envmap cell for the sun's irradiance
ENV_ROW_BLOCK = 256  # envmap rows evaluated at once (bounds memory for 8k maps)


_variant: str | None = None


def _llvm_usable() -> bool:
    import os

    if os.environ.get("DRJIT_LIBLLVM_PATH"):
        return True
    if Path(LIBLLVM).is_file():
        os.environ["DRJIT_LIBLLVM_PATH"] = LIBLLVM  # read when Dr.Jit first starts its LLVM backend
        return True
    return False


def _mitsuba():
    """Import Mitsuba and select our variant: llvm_ad_rgb (the Python BSDF plugin runs vectorised
    there), or scalar_rgb where no usable LLVM is installed (`variant()` says which ran)."""
    global _variant
    import mitsuba as mi

    if _variant is None:
        _variant = "scalar_rgb"
        if _llvm_usable():
            try:
                mi.set_variant("llvm_ad_rgb")
                import drjit as dr

                dr.eval(dr.llvm.Float(1.0) + 1.0)  # starts the LLVM backend: fails here if it cannot load
                _variant = "llvm_ad_rgb"
            except Exception as e:  # noqa: BLE001 - any failure to start LLVM means the fallback
                print(f"reference: llvm_ad_rgb unavailable ({e}); using scalar_rgb (slow with the BSDF plugin)",
                      file=sys.stderr)
    if mi.variant() != _variant:
        mi.set_variant(_variant)
    return mi


def variant() -> str:
    """The Mitsuba variant the references render with: the one selected, or before Mitsuba is
    imported the one it will try (llvm_ad_rgb where an LLVM is found). Imports nothing."""
    if _variant is not None:
        return _variant
    return "llvm_ad_rgb" if _llvm_usable() else "scalar_rgb"


# ---------------------------------------------------------------- environment map
def uv_to_direction(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Mitsuba's lat-long mapping: (u, v) in [0, 1]^2 -> (..., 3) unit directions."""
    u, v = np.broadcast_arrays(np.asarray(u, np.float64), np.asarray(v, np.float64))
    theta, phi = np.pi * v, 2.0 * np.pi * u
    st = np.sin(theta)
    return np.stack([np.sin(phi) * st, np.cos(theta), -np.cos(phi) * st], axis=-1)


def direction_to_uv(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(..., 3) unit directions -> (u, v) of Mitsuba's lat-long map, u in [0, 1)."""
    d = np.asarray(d, np.float64)
    u = np.arctan2(d[..., 0], -d[..., 2]) / (2.0 * np.pi)
    return u - np.floor(u), np.arccos(np.clip(d[..., 1], -1.0, 1.0)) / np.pi


def _texel_rows(width: int, height: int, lo: int, hi: int) -> np.ndarray:
    u = (np.arange(width) + 0.5) / width
    v = np.arange(lo, hi) / (height - 1)
    return uv_to_direction(u[None, :], v[:, None])


def envmap_eval(image: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """numpy twin of Mitsuba's envmap lookup: image (H, W, C), dirs (n, 3) -> (n, C)."""
    h, w = image.shape[:2]
    u, v = direction_to_uv(dirs)
    fx = np.mod(u - 0.5 / w, 1.0) * w
    fy = v * (h - 1)
    x0 = np.minimum(np.floor(fx).astype(np.int64), w - 1)
    y0 = np.minimum(np.floor(fy).astype(np.int64), h - 2)
    ax, ay = (fx - x0)[:, None], (fy - y0)[:, None]
    x1 = (x0 + 1) % w
    top = image[y0, x0] * (1 - ax) + image[y0, x1] * ax
    bot = image[y0 + 1, x0] * (1 - ax) + image[y0 + 1, x1] * ax
    return top * (1 - ay) + bot * ay


def envmap_width(sun: Sun | None) -> int:
    """Lat-long width that puts SUN_DIAMETER_TEXELS texels across the sun (height = w/2 + 1)."""
    if sun is None:
        return ENV_WIDTH_SKY
    diameter = max(sun.angular_diameter_deg, 1e-3)
    w = math.ceil(360.0 * SUN_DIAMETER_TEXELS / diameter / 256.0) * 256
    return int(np.clip(w, ENV_WIDTH_MIN, ENV_WIDTH_MAX))


def _sun_rows(sun_dir: np.ndarray, radius: float, height: int) -> tuple[int, int]:
    """Texel rows [lo, hi] that can see the disk, with two rows of margin."""
    theta = math.acos(float(np.clip(sun_dir[1], -1.0, 1.0)))
    dt = math.pi / (height - 1)
    lo = max(int(math.floor((theta - radius) / dt)) - 2, 0)
    hi = min(int(math.ceil((theta + radius) / dt)) + 2, height - 1)
    return lo, hi


def sun_disk_coverage(sun: Sun, width: int, height: int) -> np.ndarray:
    """(height, width) fraction of each texel's footprint inside the sun's cone (anti-aliased)."""
    s = np.asarray(sun.direction, np.float64)
    s = s / np.linalg.norm(s)
    radius = math.radians(sun.angular_diameter_deg) / 2.0
    cover = np.zeros((height, width))
    lo, hi = _sun_rows(s, radius, height)
    n = SUN_COVERAGE_SAMPLES
    off = (np.arange(n) + 0.5) / n - 0.5
    rows = np.arange(lo, hi + 1)
    u = ((np.arange(width)[:, None] + 0.5 + off[None, :]) / width).ravel()  # (width * n,)
    v = ((rows[:, None] + off[None, :]) / (height - 1)).ravel()  # (rows * n,)
    inside_v = (v >= 0) & (v <= 1)
    d = uv_to_direction(u[None, :], np.clip(v, 0, 1)[:, None])
    hit = (d @ s >= math.cos(radius)) & inside_v[:, None]
    hit = hit.reshape(len(rows), n, width, n).sum(axis=(1, 3))
    counts = inside_v.reshape(len(rows), n).sum(axis=1)[:, None] * n
    cover[lo : hi + 1] = hit / counts
    if not cover.any():  # a disk far smaller than a texel: light the nearest texel
        u0, v0 = direction_to_uv(s)
        cover[int(round(float(v0) * (height - 1))), int(float(u0) * width) % width] = 1.0
    return cover


def envmap_cosine_integral(values: np.ndarray, normal: np.ndarray, n_sub: int = SUN_QUADRATURE) -> float:
    """Irradiance  E = integral of L(w) max(0, n.w) dw  of the bilinear lat-long map `values`
    (H, W) as Mitsuba interpolates it, over the cells next to its non-zero texels (midpoint rule,
    n_sub^2 points per cell, with the exact solid angle dw = 2 pi^2 sin(pi v) du dv)."""
    h, w = values.shape
    nz = values != 0
    # cell (y, x) spans texel rows y..y+1 and columns x..x+1 (mod w)
    cell = nz[:-1] | nz[1:]
    cell = cell | np.roll(cell, -1, axis=1)
    cy, cx = np.nonzero(cell)
    if len(cy) == 0:
        return 0.0
    t = (np.arange(n_sub) + 0.5) / n_sub
    ty, tx = np.meshgrid(t, t, indexing="ij")
    ty, tx = ty.ravel()[None, :], tx.ravel()[None, :]
    cy, cx = cy[:, None], cx[:, None]
    x1 = (cx + 1) % w
    val = ((values[cy, cx] * (1 - tx) + values[cy, x1] * tx) * (1 - ty)
           + (values[cy + 1, cx] * (1 - tx) + values[cy + 1, x1] * tx) * ty)
    u = (cx + 0.5 + tx) / w
    v = (cy + ty) / (h - 1)
    cos = np.maximum(uv_to_direction(u, v) @ np.asarray(normal, np.float64), 0.0)
    d_omega = 2.0 * np.pi**2 * np.sin(np.pi * v) / (w * (h - 1) * n_sub * n_sub)
    return float(np.sum(val * cos * d_omega))


def environment_image(sun: Sun | None, sky: Sky | None, width: int | None = None) -> np.ndarray | None:
    """(H, W, 3) float32 lat-long radiance for Mitsuba's envmap, or None without sun and sky.

    The sky: `Sky.radiance` at each texel's direction (uniform over every direction, below the
    horizon too, for a uniform sky). The sun: an anti-aliased disk of the sun's angular diameter
    added on top, scaled per channel so that the irradiance it gives a surface facing the sun,
    integrated over Mitsuba's own interpolation of this map, equals `Sun.irradiance`.
    """
    if sun is not None and not np.any(np.asarray(sun.irradiance) > 0):
        sun = None
    if sky is not None and not (np.any(np.asarray(sky.zenith) > 0) or np.any(np.asarray(sky.horizon) > 0)):
        sky = None
    if sun is None and sky is None:
        return None  # an all-black map is no emitter (and would break its sampling)
    w = width or envmap_width(sun)
    h = w // 2 + 1
    img = np.zeros((h, w, 3), np.float32)
    if sky is not None:
        for y in range(0, h, ENV_ROW_BLOCK):
            dirs = _texel_rows(w, h, y, min(y + ENV_ROW_BLOCK, h))
            img[y : y + len(dirs)] = sky.radiance(dirs.reshape(-1, 3)).reshape(len(dirs), w, 3)
    if sun is not None:
        cover = sun_disk_coverage(sun, w, h)
        s = np.asarray(sun.direction, np.float64) / np.linalg.norm(sun.direction)
        e_unit = envmap_cosine_integral(cover, s)
        rows = np.nonzero(cover.any(axis=1))[0]
        lo, hi = rows[0], rows[-1] + 1
        img[lo:hi] += (cover[lo:hi, :, None] * (np.asarray(sun.irradiance, np.float64) / e_unit)).astype(np.float32)
    return img


# ---------------------------------------------------------------- scene translation
def _rgb(value: np.ndarray) -> dict:
    return {"type": "rgb", "value": [float(c) for c in value]}


def _look_at(mi, origin, target, up=(0.0, 1.0, 0.0)):
    return mi.ScalarTransform4f().look_at(
        origin=[float(c) for c in origin], target=[float(c) for c in target], up=list(up))


def _bitmap(mi, data: np.ndarray) -> dict:
    """A raw (linear, unclamped), bilinear, repeating bitmap texture. Row 0 = v = 0 in both our
    arrays and Mitsuba's lookup (see the module docstring)."""
    data = np.ascontiguousarray(data, dtype=np.float32)
    return {"type": "bitmap", "bitmap": mi.Bitmap(data), "raw": True, "filter_type": "bilinear",
            "wrap_mode": "repeat"}


def material_maps(material: Material, has_uv: bool) -> dict[str, np.ndarray | float]:
    """The viewer's surface model of `material` as arrays: "albedo" (H, W, 3) or (3,) linear
    base colour, "roughness" and "metallic" (H, W) or float (factor x texture), "normal" (H, W, 3)
    tangent-space normals (unnormalised, (2c - 1) (s, s, 1)) or None. Without uv0 every texture
    is replaced by its mean and the normal map is dropped."""
    albedo: np.ndarray = np.asarray(material.base_color, np.float64)[:3]
    tex = material.base_color_texture
    if tex is not None:
        tex = np.asarray(tex, np.float64)[..., :3]
        albedo = albedo * (tex if has_uv else tex.reshape(-1, 3).mean(axis=0))
    rough: np.ndarray | float = float(material.roughness)
    metal: np.ndarray | float = float(material.metallic)
    mr = material.metallic_roughness_texture
    if mr is not None:
        mr = np.asarray(mr, np.float64)
        if not has_uv:
            mr = mr.reshape(-1, mr.shape[-1]).mean(axis=0)
        rough, metal = rough * mr[..., 0], metal * mr[..., 1]
    normal = None
    if material.normal_texture is not None and has_uv:
        s = float(material.normal_scale)
        normal = (2.0 * np.asarray(material.normal_texture, np.float64)[..., :3] - 1.0) * np.array([s, s, 1.0])
    return {"albedo": albedo, "roughness": rough, "metallic": metal, "normal": normal}


def dielectric_layer(material: Material) -> tuple[np.ndarray, float]:
    """KHR_materials_specular's (f0_d (3,), f90_d) of `material`: min(0.04 specularColor, 1) specular
    and specular (baker.brdf.dielectric_f0); specularColor is read when the Material carries one."""
    k = float(material.specular)
    colour = np.broadcast_to(np.asarray(getattr(material, "specular_color", 1.0), np.float64), 3)
    return np.asarray(dielectric_f0(k, colour), np.float64), k


def _bsdf(mi, material: Material, has_uv: bool, vertex_color: bool = False):
    """Mitsuba BSDF of the surface model (module docstring, "Materials"): the gltf_appendix_b
    plugin, in a normalmap wrapper when the material has a normal map."""
    maps = material_maps(material, has_uv)
    albedo = np.asarray(maps["albedo"], np.float64)
    albedo = albedo if albedo.ndim == 3 else albedo[None, None, :]
    rough, metal = (np.asarray(maps[k], np.float64) for k in ("roughness", "metallic"))
    f0, f90 = dielectric_layer(material)
    bsdf: dict
    if f90 == 0.0 and not np.any(metal > 0.0) and not vertex_color:
        # no specular layer and no metal: Appendix B is Lambert exactly, Mitsuba's own `diffuse`
        # (what mitsuba.cornell_box() uses), which is faster than the plugin
        bsdf = {"type": "diffuse", "reflectance": _bitmap(mi, albedo)}
    else:
        shape = np.broadcast_shapes(rough.shape, metal.shape)
        rm = np.zeros((*shape, 3)) if shape else np.zeros((1, 1, 3))
        rm[..., 0], rm[..., 1] = rough, metal
        bsdf = {"type": gltf_bsdf.register(mi), "base_color": _bitmap(mi, albedo),
                "roughness_metallic": _bitmap(mi, rm), "f0_r": float(f0[0]), "f0_g": float(f0[1]),
                "f0_b": float(f0[2]), "f90": f90, "vertex_color": bool(vertex_color)}
    if maps["normal"] is not None:
        bsdf = {"type": "normalmap", "normalmap": _bitmap(mi, (maps["normal"] + 1.0) / 2.0),
                "use_shadowing_function": False, "flip_invalid_normals": True, "bsdf": bsdf}
    return mi.load_dict(bsdf)


def _safe_normals(mesh: Mesh) -> np.ndarray:
    """(n, 3) float32 vertex normals, with zero or non-finite ones replaced by the area-weighted
    face normal (Mitsuba would build NaN shading frames from them)."""
    nrm = np.asarray(mesh.normals, np.float64).copy()
    bad = ~np.isfinite(nrm).all(axis=1) | (np.linalg.norm(np.nan_to_num(nrm), axis=1) < 1e-6)
    if bad.any():
        p = np.asarray(mesh.positions, np.float64)[mesh.indices]
        face = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        acc = np.zeros_like(nrm)
        for k in range(3):
            np.add.at(acc, mesh.indices[:, k], face)
        length = np.linalg.norm(acc, axis=1, keepdims=True)
        fallback = np.where(length > 1e-20, acc / np.maximum(length, 1e-30), [0.0, 1.0, 0.0])
        nrm[bad] = fallback[bad]
    return np.ascontiguousarray(nrm, np.float32)


MASK_UPSAMPLE = 4  # per axis: the alpha texture is bilinearly upsampled this much before MASK's threshold


def _upsample_bilinear(a: np.ndarray, k: int) -> np.ndarray:
    """(H, W) -> (k H, k W): bilinear between texel centres (edge texels clamped), as a GL lookup
    at each new texel's centre."""
    def axis(n: int):
        x = np.clip((np.arange(k * n) + 0.5) / k - 0.5, 0.0, n - 1.0)
        i0 = np.minimum(np.floor(x).astype(int), n - 1)
        return i0, np.minimum(i0 + 1, n - 1), x - i0
    r0, r1, fy = axis(a.shape[0])
    c0, c1, fx = axis(a.shape[1])
    rows = a[r0] * (1 - fy)[:, None] + a[r1] * fy[:, None]
    return rows[:, c0] * (1 - fx) + rows[:, c1] * fx


def _alpha_sides(mi, bsdf, material: Material, has_uv: bool):
    """glTF alpha and sidedness around a BSDF (docs/gltf.md). doubleSided -> `twosided`: the back
    shades as the front with the normal flipped, as the viewer does. MASK -> `mask` with opacity 1
    where alpha x alpha_texture >= alphaCutoff, thresholded on the texture upsampled MASK_UPSAMPLE x
    bilinearly (the viewer thresholds its bilinear lookup) and read nearest. BLEND -> `mask` with
    opacity = coverage: Mitsuba's stochastic pass-through has the mean of the viewer's screen
    door. COLOR_0's alpha is not applied (ignored here); without uv0 the alpha texture's mean is."""
    if material.double_sided:
        bsdf = mi.load_dict({"type": "twosided", "bsdf": bsdf})
    mode = getattr(material, "alpha_mode", "OPAQUE")
    if mode == "OPAQUE":
        return bsdf
    tex = material.alpha_texture
    a = np.ones((1, 1)) if tex is None else np.asarray(tex, np.float64)
    if not has_uv:
        a = np.full((1, 1), float(a.mean()))
    cov = float(material.alpha) * a
    if mode == "MASK":
        up = cov if cov.shape == (1, 1) else _upsample_bilinear(cov, MASK_UPSAMPLE)
        opacity = {**_bitmap(mi, (up >= material.alpha_cutoff).astype(np.float32)[..., None]),
                   "filter_type": "nearest"}
    else:
        opacity = _bitmap(mi, np.clip(cov, 0.0, 1.0)[..., None])
    return mi.load_dict({"type": "mask", "opacity": opacity, "bsdf": bsdf})


def _has_alpha(scene: Scene) -> bool:
    return any(getattr(m, "alpha_mode", "OPAQUE") != "OPAQUE" for m in scene.materials)


def _integrator(scene: Scene) -> str:
    """`path` tests its shadow rays with ray_test, for which a `mask` BSDF is opaque: the sun
    through a fence's gaps would only arrive by BSDF samples hitting its disk (fireflies) and
    shadows of cut-outs come out solid. `volpath` carries shadow rays through null (mask)
    interactions, so it renders scenes with MASK or BLEND materials; same estimator otherwise."""
    return "volpath" if _has_alpha(scene) else "path"


def _mesh(mi, mesh: Mesh, material: Material, name: str):
    props = mi.Properties()
    colors = getattr(mesh, "colors", None)
    props["bsdf"] = _alpha_sides(mi, _bsdf(mi, material, mesh.uv0 is not None, colors is not None), material,
                                 mesh.uv0 is not None)
    if np.any(np.asarray(material.emission) > 0):
        props["emitter"] = mi.load_dict({"type": "area", "radiance": _rgb(material.emission)})
    has_uv = mesh.uv0 is not None
    m = mi.Mesh(name, len(mesh.positions), len(mesh.indices), props=props,
                has_vertex_normals=True, has_vertex_texcoords=has_uv)
    params = mi.traverse(m)
    params["vertex_positions"] = np.ascontiguousarray(mesh.positions, np.float32).ravel()
    params["faces"] = np.ascontiguousarray(mesh.indices, np.uint32).ravel()
    params["vertex_normals"] = _safe_normals(mesh).ravel()
    if has_uv:
        params["vertex_texcoords"] = np.ascontiguousarray(mesh.uv0, np.float32).ravel()
    params.update()
    if colors is not None:  # COLOR_0's RGB multiplies the base colour (the plugin reads it)
        m.add_attribute("vertex_color", 3, np.ascontiguousarray(np.asarray(colors)[:, :3], np.float32).ravel())
    return m


def _light(mi, light: Light) -> dict:
    """KHR_lights_punctual -> Mitsuba. Intensities are W/sr in both. Spot lights map to `spot`
    with beam_width = inner cone and cutoff_angle = outer cone; Mitsuba's falloff between them is
    a smoothstep in angle, glTF's a squared linear ramp in cos(angle), so the penumbra differs
    (the centre and the cut-off agree). glTF's `range` window is not modelled (infinite range).
    """
    intensity = _rgb(light.intensity)
    if light.kind == "point":
        return {"type": "point", "position": [float(c) for c in light.position], "intensity": intensity}
    d = np.asarray(light.direction, np.float64)
    up = (0.0, 1.0, 0.0) if abs(d[1]) < 0.99 else (1.0, 0.0, 0.0)
    outer = math.degrees(light.outer_cone)
    return {"type": "spot", "intensity": intensity, "cutoff_angle": outer,
            "beam_width": min(math.degrees(light.inner_cone), outer),
            "to_world": _look_at(mi, light.position, np.asarray(light.position) + d, up)}


def _sensor(mi, scene: Scene, camera: Camera, size: tuple[int, int], spp: int, seed: int) -> dict:
    if scene.meshes:
        lo, hi = scene.bounds()
        reach = float(np.linalg.norm(hi - lo) + np.linalg.norm(np.asarray(camera.position) - (lo + hi) / 2))
    else:
        reach = 0.0
    return {
        "type": "perspective",
        "fov_axis": "y",
        "fov": float(camera.fov_y_deg),
        "near_clip": 1e-3,
        "far_clip": max(10.0 * reach, 100.0),
        "to_world": _look_at(mi, camera.position, camera.target),
        "film": {"type": "hdrfilm", "width": int(size[0]), "height": int(size[1]),
                 "rfilter": {"type": "box"}, "pixel_format": "rgb", "component_format": "float32"},
        "sampler": {"type": SAMPLER, "sample_count": int(spp), "seed": int(seed)},
    }


OCCLUDER_ALBEDO = 0.45  # the characters' grey (viewer/passes/characters.py CHARACTER_ALBEDO)


def occluder_shapes(rows: np.ndarray, albedo: float = OCCLUDER_ALBEDO) -> dict[str, dict]:
    """Dynamic occluders as the actual shapes (viewer/passes/occluders.py rows: a, radius, b, ...):
    a sphere where a = b, else a capsule = a cylinder and a sphere at each end; diffuse grey."""
    bsdf = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [albedo] * 3}}
    shapes = {}
    for k, row in enumerate(np.asarray(rows, np.float64).reshape(-1, 12)):
        a, r, b = row[0:3], float(row[3]), row[4:7]
        ends = [a] if np.linalg.norm(b - a) < 1e-6 else [a, b]
        for j, c in enumerate(ends):
            shapes[f"occluder_{k:04d}_{j}"] = {"type": "sphere", "center": c.tolist(), "radius": r, "bsdf": bsdf}
        if len(ends) == 2:
            shapes[f"occluder_{k:04d}_c"] = {"type": "cylinder", "p0": a.tolist(), "p1": b.tolist(), "radius": r,
                                            "bsdf": bsdf}
    return shapes


def placed_props(props) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """[(PropMesh, rigid (4, 4))] -> [(world positions (v, 3), world normals (v, 3), indices (t, 3),
    albedo (3,))] per prop and base colour (baker/props.py)."""
    out = []
    for mesh, matrix in props:
        world = mesh.placed(matrix)
        tri_albedo = mesh.albedo[mesh.indices[:, 0]]
        for colour in np.unique(tri_albedo, axis=0):
            keep = np.all(tri_albedo == colour, axis=1)
            out.append((world.positions, world.normals, mesh.indices[keep], colour.astype(np.float64)))
    return out


def prop_shapes(props) -> dict[str, Any]:
    """Rigid props [(PropMesh, rigid (4, 4))] as Mitsuba meshes, diffuse in their base colour (as
    the viewer draws them)."""
    mi = _mitsuba()
    shapes = {}
    for k, (pos, nrm, idx, colour) in enumerate(placed_props(props)):
        p = mi.Properties()
        p["bsdf"] = mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": colour.tolist()}})
        m = mi.Mesh(f"prop_{k:03d}", len(pos), len(idx), props=p, has_vertex_normals=True)
        params = mi.traverse(m)
        params["vertex_positions"] = np.ascontiguousarray(pos, np.float32).ravel()
        params["faces"] = np.ascontiguousarray(idx, np.uint32).ravel()
        params["vertex_normals"] = np.ascontiguousarray(nrm, np.float32).ravel()
        params.update()
        shapes[f"prop_{k:03d}"] = m
    return shapes


def props_digest(props) -> str:
    h = hashlib.sha256()
    for pos, _, idx, colour in placed_props(props):
        for a in (np.asarray(pos, np.float32), np.asarray(idx, np.int32), np.asarray(colour, np.float32)):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def mitsuba_scene_dict(scene: Scene, camera: Camera, size: tuple[int, int], spp: int, seed: int,
                       max_depth: int = MAX_DEPTH, occluders: np.ndarray | None = None,
                       props=None) -> dict[str, Any]:
    """A dict for `mi.load_dict` that renders `scene` from `camera` at size (w, h), with the
    dynamic `occluders` (rows, see occluder_shapes) and rigid `props` ([(PropMesh, rigid (4, 4))],
    see prop_shapes) in it when given.

    Meshes are instantiated Mitsuba objects (built from the numpy arrays); everything else is
    plain plugin dicts. No sun and no sky -> no envmap (black background).
    """
    mi = _mitsuba()
    if size[0] < 1 or size[1] < 1 or spp < 1:
        raise ValueError(f"size {size} and spp {spp} must be positive")
    d: dict[str, Any] = {
        "type": "scene",
        "integrator": {"type": _integrator(scene), "max_depth": int(max_depth)},
        "sensor": _sensor(mi, scene, camera, size, spp, seed),
    }
    for i, mesh in enumerate(scene.meshes):
        if len(mesh.indices) == 0:
            continue
        d[f"mesh_{i:04d}"] = _mesh(mi, mesh, scene.materials[mesh.material], f"mesh_{i:04d}")
    for i, light in enumerate(scene.lights):
        d[f"light_{i:03d}"] = _light(mi, light)
    if occluders is not None:
        d.update(occluder_shapes(occluders))
    if props:
        d.update(prop_shapes(props))
    env = environment_image(scene.sun, scene.sky)
    if env is not None:
        d["environment"] = {"type": "envmap", "bitmap": mi.Bitmap(env)}
    return d


# ---------------------------------------------------------------- render + cache
@dataclass
class ReferenceResult:
    image: np.ndarray  # (h, w, 3) float32 linear radiance, row 0 = top
    seconds: float  # Mitsuba's render time (the original render's when read from the cache)
    cached: bool  # True when read from the cache
    path: Path | None  # the cache file


def _scene_digest(scene: Scene) -> str:
    """Hash of exactly what Mitsuba sees (geometry, materials, textures, lights, sun, sky): an
    edited in-memory Scene never reuses a stale render, and edits that cannot change the image
    (bake settings, occluders, comments in scene.toml) never throw away minutes of rendering."""
    h = hashlib.sha256()
    for m in scene.meshes:
        for a in (m.positions, m.normals, m.indices, m.uv0, getattr(m, "colors", None)):
            if a is not None:
                h.update(np.ascontiguousarray(a).tobytes())
        h.update(str(m.material).encode())
    for mat in scene.materials:
        factors = (float(mat.roughness), float(mat.metallic), float(mat.normal_scale))
        if mat.specular != 1.0:  # only then: the digests (and cached renders) from before it stay valid
            factors += (float(mat.specular),)
        colour = getattr(mat, "specular_color", None)
        if colour is not None and np.any(np.asarray(colour) != 1.0):
            factors += tuple(float(c) for c in np.broadcast_to(colour, 3))
        h.update(repr(factors).encode())
        for a in (mat.base_color, mat.emission, mat.base_color_texture, mat.normal_texture,
                  mat.metallic_roughness_texture):
            h.update(b"-" if a is None else np.ascontiguousarray(a, np.float32).tobytes())
        mode = getattr(mat, "alpha_mode", "OPAQUE")
        if mode != "OPAQUE" or getattr(mat, "double_sided", False):  # only then: older digests stay
            h.update(repr((mode, float(mat.alpha_cutoff), float(mat.alpha), bool(mat.double_sided),
                           _integrator(scene))).encode())
            if mode != "OPAQUE" and mat.alpha_texture is not None:
                h.update(np.ascontiguousarray(mat.alpha_texture, np.float32).tobytes())
    for li in scene.lights:
        h.update(repr((li.kind, li.position.tolist(), li.direction.tolist(), li.intensity.tolist(),
                       li.inner_cone, li.outer_cone)).encode())
    if scene.sun is not None:
        h.update(repr((scene.sun.direction.tolist(), scene.sun.irradiance.tolist(),
                       scene.sun.angular_diameter_deg)).encode())
    if scene.sky is not None:
        h.update(repr((scene.sky.zenith.tolist(), scene.sky.horizon.tolist())).encode())
    return h.hexdigest()


def cache_key(scene: Scene, camera: Camera, size: tuple[int, int], spp: int, seed: int,
              max_depth: int = MAX_DEPTH, occluders: np.ndarray | None = None, props=None) -> str:
    """sha256 of everything that changes the reference image. Not scene.content_hash: that
    hashes the whole scene.toml, bake settings included (see `_scene_digest`)."""
    fields = {
        "scene": _scene_digest(scene),
        "camera": [list(map(float, camera.position)), list(map(float, camera.target)), float(camera.fov_y_deg)],
        "size": [int(size[0]), int(size[1])], "spp": int(spp), "seed": int(seed), "max_depth": int(max_depth),
        "sampler": SAMPLER, "version": REFERENCE_VERSION, "variant": variant(),
    }
    if occluders is not None and len(occluders):  # only then: the keys of plain renders stay
        fields["occluders"] = hashlib.sha256(np.ascontiguousarray(occluders, np.float32)[:, :7].tobytes()).hexdigest()
    if props:
        fields["props"] = props_digest(props)
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


def default_cache_dir(scene: Scene) -> Path:
    return scene.path.parent / f"{scene.name}.reference"


def render_passes(size: tuple[int, int], spp: int) -> int:
    """How many render calls `spp` samples per pixel take: the fewest that divide spp and keep each
    call's wavefront (w h spp / passes) within MAX_LANES (the LLVM variant holds it in memory)."""
    total = int(size[0]) * int(size[1]) * int(spp)
    for p in range(1, spp + 1):
        if spp % p == 0 and total // p <= MAX_LANES:
            return p
    return spp


def _render_passes(mi, mscene, size: tuple[int, int], spp: int, seed: int) -> np.ndarray:
    """The mean of render_passes() renders of spp / passes samples each, seeds seed * passes + i
    (one render, seed `seed`, when it fits)."""
    passes = render_passes(size, spp)
    acc = np.zeros((int(size[1]), int(size[0]), 3), np.float64)
    for i in range(passes):
        s = seed if passes == 1 else seed * passes + i
        acc += np.asarray(mi.render(mscene, spp=spp // passes, seed=s), np.float32)[..., :3]
    return (acc / passes).astype(np.float32)


def render_reference_timed(scene: Scene, camera: Camera | str, size: tuple[int, int] | None = None,
                           spp: int = 1024, seed: int = 0, cache_dir: str | Path | None = None,
                           max_depth: int = MAX_DEPTH, use_cache: bool = True,
                           verbose: bool = True, occluders: np.ndarray | None = None,
                           props=None) -> ReferenceResult:
    """Render (or read from the cache) the Mitsuba reference; see `render_reference`."""
    cam = scene.camera(camera) if isinstance(camera, str) else camera
    size = tuple(size) if size is not None else tuple(scene.render_size)
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir(scene)
    path = folder / f"{cache_key(scene, cam, size, spp, seed, max_depth, occluders, props)}.exr"
    if use_cache and path.is_file():
        try:
            img, header = read_exr(path)
            if img.shape == (size[1], size[0], 3):
                return ReferenceResult(img, float(header.get("dirlight_seconds", 0.0)), True, path)
        except Exception as e:  # a damaged cache entry is re-rendered, never trusted
            print(f"reference: ignoring unreadable cache {path} ({e})", file=sys.stderr)
    mi = _mitsuba()
    t0 = time.perf_counter()
    mscene = mi.load_dict(mitsuba_scene_dict(scene, cam, size, spp, seed, max_depth, occluders, props))
    t1 = time.perf_counter()
    if verbose:
        print(f"reference: mitsuba {size[0]}x{size[1]} @ {spp} spp (seed {seed}) ...", file=sys.stderr, flush=True)
    img = _render_passes(mi, mscene, size, spp, seed)
    seconds = time.perf_counter() - t1
    bad = ~np.isfinite(img)
    if bad.any():  # never hand NaN on; say so, as it points at broken input geometry
        print(f"reference: {int(bad.any(axis=2).sum())} non-finite pixels set to 0", file=sys.stderr)
        img[bad] = 0.0
    if verbose:
        rate = size[0] * size[1] * spp / max(seconds, 1e-9) / 1e6
        print(f"reference: rendered in {seconds:.1f} s ({rate:.2f} Msamples/s; scene built in "
              f"{t1 - t0:.1f} s)", file=sys.stderr, flush=True)
    if use_cache:
        write_exr(path, img, {"dirlight_seconds": float(seconds), "dirlight_spp": int(spp),
                                    "dirlight_seed": int(seed), "dirlight_version": REFERENCE_VERSION})
    return ReferenceResult(img, seconds, False, path if use_cache else None)


def render_reference(scene: Scene, camera: Camera | str, size: tuple[int, int] | None = None,
                     spp: int = 1024, seed: int = 0, cache_dir: str | Path | None = None) -> np.ndarray:
    """Mitsuba path-traced ground truth: (h, w, 3) float32 linear radiance, row 0 = top.

    size (w, h) defaults to scene.render_size; camera is a Camera or a camera name. The image is
    cached in cache_dir (default `<scene folder>/<scene name>.reference/`) as
    `<sha256 of what Mitsuba sees, camera, size, spp, seed, max_depth, sampler,
    REFERENCE_VERSION>.exr` and reused.
    `render_reference_timed` also returns the render seconds and whether the cache answered.
    """
    return render_reference_timed(scene, camera, size, spp, seed, cache_dir).image


def reference_noise_floor(scene: Scene, camera: Camera | str, size: tuple[int, int] | None = None,
                          spp: int = 1024, seeds: tuple[int, int] = (0, 1),
                          cache_dir: str | Path | None = None) -> dict:
    """Render (cached) two references that differ only in their seed and return
    `metrics.noise_floor` of the pair plus both render times ("seconds"): the metrics a
    comparison against this reference cannot resolve below."""
    from viewer.metrics import noise_floor

    a, b = (render_reference_timed(scene, camera, size, spp, s, cache_dir) for s in seeds)
    out = noise_floor(a.image, b.image, scene.exposure)
    out["seconds"] = (a.seconds, b.seconds)
    return out
