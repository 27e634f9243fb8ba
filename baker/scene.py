"""Scene loading and validation: scene.toml + glTF 2.0 (baker/gltf.py) into plain arrays.

Everything downstream sees `Scene`: world-space triangle meshes with float32 arrays, linear
materials, punctual lights, sun, sky, cameras and bake settings. Unknown keys, missing files and
malformed input raise `DirlightError` with one line that names the problem.
"""

from __future__ import annotations

import hashlib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import numpy as np

from baker.errors import DirlightError
from baker.scenetypes import Light, Material, Mesh, _num
from baker.variant import STUDY_BASES, Base


@dataclass
class Sun:
    direction: np.ndarray  # (3,) unit, towards the sun
    irradiance: np.ndarray  # (3,) on a surface facing the sun
    angular_diameter_deg: float = 0.53
    # the sun as a layer of its own (docs/sun.md, baker/sunmask.py): the viewer's default; false is
    # the talk's single pair. The bake holds both either way.
    layer: bool = True
    mask: str = "distance"  # the layer's mask encoding: "distance" or "visibility" (baker.sunmask.ENCODINGS)


@dataclass
class Sky:
    """Radiance of escaping rays: horizon + (zenith - horizon) * max(dir.y, 0)."""

    zenith: np.ndarray  # (3,)
    horizon: np.ndarray  # (3,)

    def radiance(self, dirs: np.ndarray) -> np.ndarray:
        """dirs (n, 3) unit -> (n, 3) radiance."""
        t = np.clip(dirs[:, 1:2], 0.0, 1.0)
        return self.horizon[None, :] + (self.zenith - self.horizon)[None, :] * t

    @property
    def uniform(self) -> bool:
        return bool(np.allclose(self.zenith, self.horizon))


@dataclass
class Camera:
    name: str
    position: np.ndarray  # (3,)
    target: np.ndarray  # (3,)
    fov_y_deg: float = 60.0


@dataclass
class BakeSettings:
    """Per-scene bake parameters (the `default` quality)."""

    texel_density: float = 8.0  # texels per metre; typical 4-32
    samples: int = 256  # hemisphere rays per texel; typical 64-1024
    bounces: int = 3  # diffuse bounces after the direct light; >= 0
    light_samples: int = 32  # shadow rays per texel to emissive surfaces and per probe to the sun
    # sun rays per texel, over its 4 x 4 sub-cells and the sun's disk: the sun layer's mask
    # (baker/sunmask.py; 32 read the courtyard's soft shadow edges with FLIP 0.032, 128 0.030, 256 no better)
    sun_samples: int = 128
    stitch_lambda: float = 0.1  # seam stitching: weight of "keep the baked value" (0 < lambda; smaller = closer seams)
    probe_spacing: float = 1.0  # metres between SH probes for dynamic objects; typical 0.5-4, in [0.05, 100]
    # the lightmap UV: "generate" (xatlas), "TEXCOORD_1" (the file's, an error where a mesh has none
    # or it is not a valid layout) or "auto" (TEXCOORD_1 where valid, else xatlas with one line why)
    lightmap_uv: str = "auto"
    # [[mesh]] name, texel_scale: per-mesh multipliers of texel_density (xatlas-charted meshes;
    # `dirlight tune` writes them where the error is), as sorted (mesh name, scale) pairs
    texel_scale: tuple[tuple[str, float], ...] = ()
    # cells along the longest axis of every prop's occlusion grid (None: baker.props.DEFAULT_RESOLUTION)
    prop_resolution: int | None = None
    # the filter of the gathered light: "chart" (the within-chart filter, baker/post.py), "oidn"
    # (Intel Open Image Denoise's RTLightmap filter chart by chart, baker/denoise.py; the
    # [denoise] extra) or "none"
    denoise: str = "chart"


@dataclass
class Shadows:
    """[shadows]: the defaults of every dynamic occluder's soft shadow (each [[occluder]] may
    override cone_deg and influence)."""

    cone_deg: float = 10.0  # half-angle of the light cone around the dominant direction, degrees, [0, 90]
    # metres from a sphere's centre / a capsule's segment at which its occlusion has faded to 0;
    # None: 3 x the primitive's own radius
    influence: float | None = None
    method: str = "exact"  # spherical-cap intersection: "exact" (Mazonka 2012) or "approx" (Oat & Sander 2007)
    # the light cone's axis: "dominant" (each pixel's dominant direction from the lightmap, the
    # talk's way) or "sun" (the scene's sun direction everywhere: docs/props.md)
    light: str = "dominant"
    # the sun layer's cone around the sun, half-angle in degrees: None = the sun's angular radius;
    # wider softens the characters' sun shadows (never narrower than the sun)
    sun_cone_deg: float | None = None
    scale: int = 4  # the occluder passes run at 1/scale of the frame along each axis: 1, 2 or 4 (viewer.renderer)

    def sun_cone_rad(self, sun) -> float:
        """The occluders' cone around the sun: max(the sun's angular radius, sun_cone_deg)."""
        radius = 0.5 * sun.angular_diameter_deg
        return math.radians(max(radius, self.sun_cone_deg or 0.0))


@dataclass(kw_only=True)
class Occluder:
    """One [[occluder]]: what moves it, and its overrides of [shadows]. The subclasses below are
    the kinds; `kind` is the scene.toml name of each. Every kind moves the same way: back and
    forth along `path` at `speed` (baker.occluders.path_position); a path of one point stands still."""

    kind: ClassVar[str] = ""
    path: np.ndarray  # (k, 3) world waypoints, metres, k >= 1
    speed: float = 0.0  # m/s along the path
    cone_deg: float | None = None  # None: [shadows].cone_deg
    influence: float | None = None  # metres, None: [shadows].influence


@dataclass(kw_only=True)
class SphereOccluder(Occluder):
    """kind = "sphere": `center` (path = [center]) or `path` + `speed`; the centre follows the path."""

    kind: ClassVar[str] = "sphere"
    radius: float  # metres, > 0


@dataclass(kw_only=True)
class CapsuleOccluder(Occluder):
    """kind = "capsule": segment a-b swept by `radius`. Without a path, a and b are world points
    (path = [0, 0, 0]); with one, they are offsets from the point moving along it (the capsule
    translates, it does not turn)."""

    kind: ClassVar[str] = "capsule"
    a: np.ndarray  # (3,)
    b: np.ndarray  # (3,)
    radius: float  # metres, > 0


@dataclass(kw_only=True)
class CharacterOccluder(Occluder):
    """kind = "character": the procedural capsule walker (baker.occluders.character_capsules)
    with its feet on the path (waypoints on the ground), facing where it walks."""

    kind: ClassVar[str] = "character"
    height: float = 1.8  # metres, [0.3, 3]
    spheres: int = 13  # primitives per character (level of detail), one of CHARACTER_LODS


CHARACTER_LODS = (1, 3, 6, 13)  # primitives per character that baker.occluders builds


@dataclass(kw_only=True)
class SphereSetOccluder(Occluder):
    """kind = "spheres": a set of spheres (e.g. `dirlight study fitspheres MESH --toml N` fitted to a
    character's mesh) as offsets [x, y, z, r] from the point moving along the path, turning with
    its heading like a character (local +z forward, +y up)."""

    kind: ClassVar[str] = "spheres"
    spheres: np.ndarray  # (k, 4) local centre xyz + radius, metres, k >= 1, r > 0


@dataclass(kw_only=True)
class PropOccluder(Occluder):
    """kind = "prop": a rigid glTF mesh moved along the path (the occlusion-volume stage reads it)."""

    kind: ClassVar[str] = "prop"
    mesh: Path  # resolved against the scene.toml's folder; the file exists
    scale: np.ndarray  # (3,) > 0; scene.toml takes a number or [x, y, z]
    rotation_deg: np.ndarray  # (3,) Euler angles about x, then y, then z, degrees


@dataclass
class ReflectionProbe:
    """[[reflection_probe]]: a point whose view of the baked scene glossy surfaces reflect
    (baker/reflections.py), with the box its reflections are parallax-corrected against."""

    position: np.ndarray  # (3,) metres, inside the box
    box_min: np.ndarray  # (3,) the parallax box (the room's walls), metres
    box_max: np.ndarray  # (3,) > box_min
    resolution: int = 64  # octahedral map texels a side: a power of two in [8, 256]
    blend: float = 0.25  # metres outside the influence box over which its weight fades to 0, (0, 10]
    influence_min: np.ndarray | None = None  # (3,) the box where it is used (weight 1); None: the parallax box
    influence_max: np.ndarray | None = None  # (3,) > influence_min

    def influence(self) -> tuple[np.ndarray, np.ndarray]:
        """The influence box (min, max): where the probe's weight is 1 (baker/reflections.py blend_order)."""
        if self.influence_min is None:
            return np.asarray(self.box_min), np.asarray(self.box_max)
        return np.asarray(self.influence_min), np.asarray(self.influence_max)


@dataclass
class Scene:
    path: Path
    meshes: list[Mesh]
    materials: list[Material]
    lights: list[Light]
    sun: Sun | None
    sky: Sky | None
    cameras: list[Camera]
    bake: BakeSettings
    occluders: list[Occluder]
    render_size: tuple[int, int] = (320, 240)
    exposure: float = 1.0
    content_hash: str = ""
    shadows: Shadows = field(default_factory=Shadows)
    render_mode: Base = Base.AD  # [render] mode: the base the scene is viewed in (baker/variant.py default_variant)
    reflection_probes: list[ReflectionProbe] = field(default_factory=list)  # [[reflection_probe]]

    @property
    def name(self) -> str:
        return self.path.parent.name if self.path.name == "scene.toml" else self.path.stem

    def camera(self, name: str) -> Camera:
        for cam in self.cameras:
            if cam.name == name:
                return cam
        known = ", ".join(c.name for c in self.cameras) or "none"
        raise DirlightError(f"unknown camera '{name}' in {self.path} (cameras: {known})")

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        lo = np.min([m.positions.min(0) for m in self.meshes], axis=0)
        hi = np.max([m.positions.max(0) for m in self.meshes], axis=0)
        return lo, hi


# ---------------------------------------------------------------- scene.toml schema
_TOP_KEYS = {"geometry", "sun", "sky", "bake", "render", "camera", "occluder", "shadows", "mesh", "reflection_probe"}
_REFLECTION_KEYS = {"position", "box_min", "box_max", "resolution", "blend", "influence_min", "influence_max"}
MAX_REFLECTION_PROBES = 4  # per scene (baker/reflections.py MAX_PROBES: one sampler each)
_MESH_KEYS = {"name", "texel_scale"}
TEXEL_SCALE_RANGE = (1.0 / 16.0, 16.0)
_SUN_KEYS = {"direction", "irradiance", "angular_diameter_deg", "layer", "mask"}
_SKY_KEYS = {"radiance", "zenith", "horizon"}
_BAKE_KEYS = {"texel_density", "samples", "bounces", "light_samples", "sun_samples", "stitch_lambda", "probe_spacing",
              "lightmap_uv", "prop_resolution", "denoise"}
LIGHTMAP_UV_MODES = ("auto", "generate", "TEXCOORD_1")
_RENDER_KEYS = {"size", "exposure", "mode"}
RENDER_MODES = tuple(b for b in Base if b not in STUDY_BASES)  # [render] mode: the base a scene is viewed in
_CAMERA_KEYS = {"name", "position", "target", "fov_y_deg"}
_SHADOWS_KEYS = {"cone_deg", "influence", "method", "light", "sun_cone_deg", "scale"}
SHADOW_SCALES = (1, 2, 4)
_SHADOW_METHODS = ("exact", "approx")
SHADOW_LIGHTS = ("dominant", "sun")
_OCCLUDER_COMMON = {"kind", "path", "speed", "cone_deg", "influence"}
_OCCLUDER_KEYS = {
    "sphere": _OCCLUDER_COMMON | {"center", "radius"},
    "capsule": _OCCLUDER_COMMON | {"a", "b", "radius"},
    "character": _OCCLUDER_COMMON | {"height", "spheres"},
    "spheres": _OCCLUDER_COMMON | {"spheres"},
    "prop": _OCCLUDER_COMMON | {"mesh", "scale", "rotation_deg"},
}
_OCCLUDER_KINDS = set(_OCCLUDER_KEYS)
MAX_INFLUENCE = 1000.0  # metres
MAX_SPEED = 100.0  # m/s


def _check_keys(table: dict, allowed: set[str], where: str) -> None:
    for key in table:
        if key not in allowed:
            raise DirlightError(f"unknown key '{key}' in {where} (allowed: {', '.join(sorted(allowed))})")


def _vec(value, n: int, where: str, positive: bool = False) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DirlightError(f"{where} must be a list of {n} numbers, got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise DirlightError(f"{where} must be a list of {n} finite numbers, got {value!r}")
    if positive and np.any(arr < 0):
        raise DirlightError(f"{where} must not be negative, got {value!r}")
    return arr


def _int(value, where: str, lo: int, hi: int = 1 << 30) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
        raise DirlightError(f"{where} must be an integer in [{lo}, {hi}], got {value!r}")
    return value


def _unit(v: np.ndarray, where: str) -> np.ndarray:
    n = float(np.linalg.norm(v))
    if n < 1e-9:
        raise DirlightError(f"{where} must not be the zero vector")
    return v / n


def _parse_sun(t: dict) -> Sun:
    _check_keys(t, _SUN_KEYS, "[sun]")
    for key in ("direction", "irradiance"):
        if key not in t:
            raise DirlightError(f"[sun] needs '{key}'")
    return Sun(
        direction=_unit(_vec(t["direction"], 3, "sun.direction"), "sun.direction"),
        irradiance=_vec(t["irradiance"], 3, "sun.irradiance", positive=True),
        angular_diameter_deg=_num(t.get("angular_diameter_deg", 0.53), "sun.angular_diameter_deg", 0.0, 30.0),
        layer=_bool(t.get("layer", True), "sun.layer"),
        mask=_choice(t.get("mask", "distance"), "sun.mask", ("distance", "visibility")),
    )


def _bool(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise DirlightError(f"{where} must be true or false, got {value!r}")
    return value


def _choice(value, where: str, allowed: tuple[str, ...]) -> str:
    if value not in allowed:
        raise DirlightError(f"{where} must be one of {', '.join(allowed)}, got {value!r}")
    return value


def _parse_sky(t: dict) -> Sky:
    _check_keys(t, _SKY_KEYS, "[sky]")
    if "radiance" in t:
        if "zenith" in t or "horizon" in t:
            raise DirlightError("[sky] takes either 'radiance' or 'zenith' + 'horizon', not both")
        r = _vec(t["radiance"], 3, "sky.radiance", positive=True)
        return Sky(zenith=r, horizon=r.copy())
    if "zenith" not in t or "horizon" not in t:
        raise DirlightError("[sky] needs 'radiance', or both 'zenith' and 'horizon'")
    return Sky(
        zenith=_vec(t["zenith"], 3, "sky.zenith", positive=True),
        horizon=_vec(t["horizon"], 3, "sky.horizon", positive=True),
    )


def _parse_bake(t: dict) -> BakeSettings:
    _check_keys(t, _BAKE_KEYS, "[bake]")
    d = BakeSettings()
    lightmap_uv = t.get("lightmap_uv", d.lightmap_uv)
    if lightmap_uv not in LIGHTMAP_UV_MODES:
        raise DirlightError(f"bake.lightmap_uv must be one of {', '.join(LIGHTMAP_UV_MODES)}, got {lightmap_uv!r}")
    return BakeSettings(
        lightmap_uv=lightmap_uv,
        texel_density=_num(t.get("texel_density", d.texel_density), "bake.texel_density", 0.01, 1000.0),
        samples=_int(t.get("samples", d.samples), "bake.samples", 1, 1 << 16),
        bounces=_int(t.get("bounces", d.bounces), "bake.bounces", 0, 64),
        light_samples=_int(t.get("light_samples", d.light_samples), "bake.light_samples", 1, 4096),
        sun_samples=_int(t.get("sun_samples", d.sun_samples), "bake.sun_samples", 1, 4096),
        stitch_lambda=_num(t.get("stitch_lambda", d.stitch_lambda), "bake.stitch_lambda", 1e-6, 1e6),
        probe_spacing=_num(t.get("probe_spacing", d.probe_spacing), "bake.probe_spacing", 0.05, 100.0),
        prop_resolution=None if "prop_resolution" not in t else _int(t["prop_resolution"], "bake.prop_resolution", 2, 256),
        denoise=check_denoise(t.get("denoise", d.denoise), "bake.denoise"),
    )


def check_denoise(value, where: str) -> str:
    """A denoiser's name (baker.denoise.DENOISERS); "oidn" also needs the [denoise] extra here,
    checked now, before any bake work (else one DirlightError naming the install)."""
    from baker.denoise import DENOISERS
    from baker.extras import require

    name = _choice(value, where, DENOISERS)
    if name == "oidn":
        require("denoise", f'{where} = "oidn"')
    return name


BACK_SUFFIX = " (back)"  # the name of a double-sided mesh's back copy: NAME + this (baker/sides.py)


def mesh_key(mesh_name: str) -> str:
    """The [[mesh]] name of a Mesh: its glTF mesh, without the primitive and back-copy suffixes."""
    return mesh_name.removesuffix(BACK_SUFFIX).split("/")[0]


def mesh_matches(entry: str, mesh_name: str) -> bool:
    """A [[mesh]] name names a mesh of the file, its primitives ("NAME/0", "NAME/1": one Mesh each)
    and the back copy of a double-sided one ("NAME (back)", baker/sides.py)."""
    base = mesh_name.removesuffix(BACK_SUFFIX)
    return base == entry or base.startswith(entry + "/")


def _parse_meshes(entries, meshes: list, path: Path) -> tuple[tuple[str, float], ...]:
    """[[mesh]] tables -> sorted (name, texel_scale) pairs; each name must match a mesh."""
    if not isinstance(entries, list):
        raise DirlightError(f"{path}: per-mesh settings are [[mesh]] tables")
    out: dict[str, float] = {}
    lo, hi = TEXEL_SCALE_RANGE
    for i, t in enumerate(entries):
        where = f"[[mesh]] #{i + 1}"
        if not isinstance(t, dict):
            raise DirlightError(f"{where} must be a table")
        _check_keys(t, _MESH_KEYS, where)
        name = t.get("name")
        if not isinstance(name, str) or not name:
            raise DirlightError(f"{where} needs name = \"MESH\" (a mesh of the geometry file)")
        if not any(mesh_matches(name, m.name) for m in meshes):
            known = ", ".join(sorted({m.name.split("/")[0] for m in meshes})[:12])
            raise DirlightError(f"{where}: no mesh named {name!r} in the geometry (meshes: {known}, ...)")
        if name in out:
            raise DirlightError(f"{where}: mesh {name!r} is named twice")
        out[name] = _num(t.get("texel_scale", 1.0), f"mesh '{name}'.texel_scale", lo, hi)
    return tuple(sorted(out.items()))


def _parse_camera(t: dict, i: int) -> Camera:
    where = f"[[camera]] #{i + 1}"
    if not isinstance(t, dict):
        raise DirlightError(f"{where} must be a table")
    _check_keys(t, _CAMERA_KEYS, where)
    for key in ("name", "position", "target"):
        if key not in t:
            raise DirlightError(f"{where} needs '{key}'")
    if not isinstance(t["name"], str) or not t["name"]:
        raise DirlightError(f"{where}: name must be a non-empty string")
    cam = Camera(
        name=t["name"],
        position=_vec(t["position"], 3, f"camera '{t['name']}'.position"),
        target=_vec(t["target"], 3, f"camera '{t['name']}'.target"),
        fov_y_deg=_num(t.get("fov_y_deg", 60.0), f"camera '{t['name']}'.fov_y_deg", 1.0, 170.0),
    )
    fwd = cam.target - cam.position
    if np.linalg.norm(fwd) < 1e-9 or np.linalg.norm(np.cross(fwd / np.linalg.norm(fwd), [0, 1, 0])) < 1e-6:
        raise DirlightError(f"camera '{cam.name}' must look at a target apart from its position and not straight up/down")
    return cam


def _parse_shadows(t: dict) -> Shadows:
    if not isinstance(t, dict):
        raise DirlightError("[shadows] must be a table")
    _check_keys(t, _SHADOWS_KEYS, "[shadows]")
    d = Shadows()
    method = t.get("method", d.method)
    if method not in _SHADOW_METHODS:
        raise DirlightError(f"shadows.method must be one of {', '.join(_SHADOW_METHODS)}, got {method!r}")
    light = t.get("light", d.light)
    if light not in SHADOW_LIGHTS:
        raise DirlightError(f"shadows.light must be one of {', '.join(SHADOW_LIGHTS)}, got {light!r}")
    influence = t.get("influence")
    sun_cone = t.get("sun_cone_deg")
    scale = t.get("scale", d.scale)
    if isinstance(scale, bool) or scale not in SHADOW_SCALES:
        raise DirlightError(f"shadows.scale must be one of {', '.join(map(str, SHADOW_SCALES))}, got {scale!r}")
    return Shadows(
        cone_deg=_num(t.get("cone_deg", d.cone_deg), "shadows.cone_deg", 0.0, 90.0),
        influence=None if influence is None else _positive(influence, "shadows.influence", MAX_INFLUENCE),
        method=method, light=light,
        sun_cone_deg=None if sun_cone is None else _num(sun_cone, "shadows.sun_cone_deg", 0.0, 45.0),
        scale=int(scale),
    )


def _positive(value, where: str, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 < value <= hi:
        raise DirlightError(f"{where} must be a number in (0, {hi}], got {value!r}")
    return float(value)


def _path(value, where: str) -> np.ndarray:
    if not isinstance(value, list) or not value:
        raise DirlightError(f"{where} must be a list of one or more [x, y, z] points, got {value!r}")
    return np.array([_vec(p, 3, f"{where}[{j}]") for j, p in enumerate(value)])


def _parse_occluder(t: dict, i: int, folder: Path = Path(".")) -> Occluder:
    """One [[occluder]] table -> its typed Occluder; `folder` resolves a prop's mesh file."""
    where = f"[[occluder]] #{i + 1}"
    if not isinstance(t, dict) or "kind" not in t:
        raise DirlightError(f"{where} needs 'kind' ({', '.join(sorted(_OCCLUDER_KINDS))})")
    kind = t["kind"]
    if not isinstance(kind, str) or kind not in _OCCLUDER_KINDS:
        raise DirlightError(f"{where}: unknown kind {kind!r} ({', '.join(sorted(_OCCLUDER_KINDS))})")
    where = f"[[occluder]] #{i + 1} ({kind})"
    _check_keys(t, _OCCLUDER_KEYS[kind], where)

    def need(key: str):
        if key not in t:
            raise DirlightError(f"{where} needs '{key}'")
        return t[key]

    if kind == "sphere":
        if "center" in t and "path" in t:
            raise DirlightError(f"{where} takes 'center' or 'path', not both")
        if "center" not in t and "path" not in t:
            raise DirlightError(f"{where} needs 'center' or 'path'")
        path = _path(t["path"], f"{where} path") if "path" in t else _vec(t["center"], 3, f"{where} center")[None]
    elif kind == "capsule":
        path = _path(t["path"], f"{where} path") if "path" in t else np.zeros((1, 3))
    else:
        path = _path(need("path"), f"{where} path")
    if "speed" in t:
        speed = _num(t["speed"], f"{where} speed", 0.0, MAX_SPEED)
    elif len(path) > 1:
        raise DirlightError(f"{where} needs 'speed' (m/s) to move along its path of {len(path)} points")
    else:
        speed = 0.0
    common = dict(
        path=path, speed=speed,
        cone_deg=None if "cone_deg" not in t else _num(t["cone_deg"], f"{where} cone_deg", 0.0, 90.0),
        influence=None if "influence" not in t else _positive(t["influence"], f"{where} influence", MAX_INFLUENCE),
    )
    if kind == "sphere":
        return SphereOccluder(radius=_positive(need("radius"), f"{where} radius", 100.0), **common)
    if kind == "capsule":
        return CapsuleOccluder(a=_vec(need("a"), 3, f"{where} a"), b=_vec(need("b"), 3, f"{where} b"),
                               radius=_positive(need("radius"), f"{where} radius", 100.0), **common)
    if kind == "spheres":
        return SphereSetOccluder(spheres=_sphere_list(need("spheres"), f"{where} spheres"), **common)
    if kind == "character":
        spheres = t.get("spheres", CHARACTER_LODS[-1])
        if isinstance(spheres, bool) or not isinstance(spheres, int) or spheres not in CHARACTER_LODS:
            raise DirlightError(f"{where} spheres must be one of {', '.join(map(str, CHARACTER_LODS))}, got {spheres!r}")
        return CharacterOccluder(height=_num(t.get("height", 1.8), f"{where} height", 0.3, 3.0), spheres=spheres,
                                 **common)
    mesh = need("mesh")
    if not isinstance(mesh, str) or not mesh:
        raise DirlightError(f"{where} mesh must be a file name, got {mesh!r}")
    mesh_path = (folder / mesh).resolve()
    if not mesh_path.is_file():
        raise DirlightError(f"{where}: mesh file not found: {mesh_path}")
    scale = t.get("scale", 1.0)
    if isinstance(scale, list):
        scale = _vec(scale, 3, f"{where} scale")
    else:
        scale = np.full(3, _positive(scale, f"{where} scale", 1e3))
    if np.any(scale <= 0):
        raise DirlightError(f"{where} scale must be positive, got {t['scale']!r}")
    return PropOccluder(mesh=mesh_path, scale=scale,
                        rotation_deg=_vec(t.get("rotation_deg", [0, 0, 0]), 3, f"{where} rotation_deg"), **common)


MAX_SET_SPHERES = 1024  # spheres in one [[occluder]] kind = "spheres"


def _sphere_list(value, where: str) -> np.ndarray:
    """[[x, y, z, r], ...] -> (k, 4) float64: 1 <= k <= MAX_SET_SPHERES, finite, r in (0, 100]."""
    try:
        arr = np.asarray(value, np.float64)
    except (TypeError, ValueError):
        arr = np.zeros(0)
    if arr.ndim != 2 or arr.shape[1] != 4 or not 1 <= len(arr) <= MAX_SET_SPHERES or not np.isfinite(arr).all():
        raise DirlightError(f"{where} must be a list of 1 to {MAX_SET_SPHERES} [x, y, z, radius], got {value!r}"[:300])
    if (arr[:, 3] <= 0).any() or (arr[:, 3] > 100).any():
        raise DirlightError(f"{where}: every radius must be in (0, 100] m")
    return arr


def check_probe_resolution(value, where: str) -> int:
    """A reflection probe's texels a side: a power of two in [8, 256] (else one DirlightError)."""
    res = _int(value, where, 8, 256)
    if res & (res - 1):
        raise DirlightError(f"{where} must be a power of two in [8, 256], got {res}")
    return res


def _parse_reflection_probe(t, i: int) -> ReflectionProbe:
    where = f"[[reflection_probe]] {i}"
    if not isinstance(t, dict):
        raise DirlightError(f"{where} must be a table")
    _check_keys(t, _REFLECTION_KEYS, where)
    for key in ("position", "box_min", "box_max"):
        if key not in t:
            raise DirlightError(f"{where} needs {key} = [x, y, z]")
    p = _vec(t["position"], 3, f"{where}.position")
    lo, hi = _vec(t["box_min"], 3, f"{where}.box_min"), _vec(t["box_max"], 3, f"{where}.box_max")
    if not np.all(hi > lo):
        raise DirlightError(f"{where}: box_max {hi.tolist()} must exceed box_min {lo.tolist()} on every axis")
    if not (np.all(p > lo) and np.all(p < hi)):
        raise DirlightError(f"{where}: position {p.tolist()} must lie inside its box {lo.tolist()}..{hi.tolist()}")
    res = check_probe_resolution(t.get("resolution", 64), f"{where}.resolution")
    blend = _num(t.get("blend", 0.25), f"{where}.blend", 1e-3, 10.0)
    ilo = ihi = None
    if ("influence_min" in t) != ("influence_max" in t):
        raise DirlightError(f"{where} needs both influence_min and influence_max, or neither (the parallax box)")
    if "influence_min" in t:
        ilo, ihi = _vec(t["influence_min"], 3, f"{where}.influence_min"), _vec(t["influence_max"], 3, f"{where}.influence_max")
        if not np.all(ihi > ilo):
            raise DirlightError(f"{where}: influence_max {ihi.tolist()} must exceed influence_min {ilo.tolist()} on every axis")
    return ReflectionProbe(position=p, box_min=lo, box_max=hi, resolution=res, blend=blend,
                           influence_min=ilo, influence_max=ihi)


def _parse_render(t: dict) -> tuple[tuple[int, int], float, Base]:
    _check_keys(t, _RENDER_KEYS, "[render]")
    mode = t.get("mode", "ad")
    if mode not in [b.value for b in RENDER_MODES]:
        raise DirlightError(f"render.mode must be one of {', '.join(map(str, RENDER_MODES))}, got {mode!r}")
    size = t.get("size", [320, 240])
    if not (isinstance(size, list) and len(size) == 2 and all(isinstance(s, int) and 8 <= s <= 8192 for s in size)):
        raise DirlightError(f"render.size must be [width, height] in pixels, got {size!r}")
    return (size[0], size[1]), _num(t.get("exposure", 1.0), "render.exposure", 1e-6, 1e6), Base(mode)


# ---------------------------------------------------------------- glTF
def load_geometry_files(path: Path) -> tuple[list[Mesh], list[Material], list[Light], list[Path]]:
    """glTF file -> world-space meshes, materials, punctual lights (baker/gltf.py), and every file
    read (the .gltf, its .bin and images), for the scene's content hash."""
    from baker import gltf

    g = gltf.load(Path(path))
    meshes, materials, lights = gltf.to_scene(g)
    if not meshes:
        raise DirlightError(f"{path}: the scene has no triangle geometry")
    return meshes, materials, lights, list(dict.fromkeys(g.files))


def load_geometry(path: Path) -> tuple[list[Mesh], list[Material], list[Light]]:
    """glTF file -> world-space meshes, materials and punctual lights."""
    return load_geometry_files(path)[:3]


def _hash_files(paths: list[Path], text: str = "") -> str:
    """sha256 over the files' names and bytes, and `text` (a bare glTF's generated scene.toml)."""
    h = hashlib.sha256(text.encode())
    for p in paths:
        h.update(p.name.encode())
        h.update(p.read_bytes())
    return h.hexdigest()


def load_scene(path: str | Path) -> Scene:
    """scene.toml (or a folder holding one) -> validated Scene; a bare .glb / .gltf loads as the
    scene.toml `dirlight init` would write for it (baker/gltfscene.py), its bake beside the file."""
    from baker.gltfscene import is_gltf, scene_toml

    path = Path(path)
    if path.is_dir():
        path = path / "scene.toml"
    if not path.is_file():
        raise DirlightError(f"scene file not found: {path}")
    try:
        text = scene_toml(path) if is_gltf(path) else path.read_text(encoding="utf-8")
        doc = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise DirlightError(f"{path}: malformed TOML ({e})") from None
    _check_keys(doc, _TOP_KEYS, path.name)
    if "geometry" not in doc or not isinstance(doc["geometry"], str):
        raise DirlightError(f"{path}: needs geometry = \"FILE.glb\"")
    geo_path = (path.parent / doc["geometry"]).resolve()
    for key in ("sun", "sky", "bake", "render", "shadows"):  # `sun = 1` or `sky = "x"` are not tables
        if key in doc and not isinstance(doc[key], dict):
            raise DirlightError(f"{path}: [{key}] must be a table, got {key} = {doc[key]!r}")
    sun = _parse_sun(doc["sun"]) if "sun" in doc else None
    sky = _parse_sky(doc["sky"]) if "sky" in doc else None
    bake = _parse_bake(doc.get("bake", {}))
    size, exposure, render_mode = _parse_render(doc.get("render", {}))
    cams = doc.get("camera", [])
    if not isinstance(cams, list):
        raise DirlightError(f"{path}: cameras are [[camera]] tables")
    cameras = [_parse_camera(c, i) for i, c in enumerate(cams)]
    names = [c.name for c in cameras]
    if len(set(names)) != len(names):
        raise DirlightError(f"{path}: camera names must be unique, got {names}")
    occ = doc.get("occluder", [])
    if not isinstance(occ, list):
        raise DirlightError(f"{path}: occluders are [[occluder]] tables")
    occluders = [_parse_occluder(o, i, path.parent) for i, o in enumerate(occ)]
    shadows = _parse_shadows(doc.get("shadows", {}))
    if shadows.light == "sun" and sun is None:
        raise DirlightError(f"{path}: shadows.light = \"sun\" needs a [sun]")
    refl = doc.get("reflection_probe", [])
    if not isinstance(refl, list):
        raise DirlightError(f"{path}: reflection probes are [[reflection_probe]] tables")
    if len(refl) > MAX_REFLECTION_PROBES:
        raise DirlightError(f"{path}: at most {MAX_REFLECTION_PROBES} [[reflection_probe]] entries, got {len(refl)}")
    reflection_probes = [_parse_reflection_probe(t, i) for i, t in enumerate(refl)]
    meshes, materials, lights, geo_files = load_geometry_files(geo_path)
    bake.texel_scale = _parse_meshes(doc.get("mesh", []), meshes, path)
    return Scene(
        path=path.resolve(), meshes=meshes, materials=materials, lights=lights, sun=sun, sky=sky,
        cameras=cameras, bake=bake, occluders=occluders, render_size=size, exposure=exposure,
        content_hash=_hash_files([path, *geo_files, *sorted({o.mesh for o in occluders if isinstance(o, PropOccluder)})],
                                 text if is_gltf(path) else ""),
        shadows=shadows, render_mode=render_mode, reflection_probes=reflection_probes,
    )
