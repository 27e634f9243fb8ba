"""A bare glTF as a scene: the scene.toml that `dirlight init FILE.glb` writes, and that every
command loads in memory when it is given a .glb / .gltf instead of a scene.toml.

What the file lacks gets a default: a sun (or the file's first KHR_lights_punctual directional
light: its -Z axis is where the light travels, so the sun is towards +Z; its intensity, lux in the
extension, is read as the irradiance W/m² the way this project reads punctual intensities as W/sr),
a sky, one camera framing the scene's bounds, and a texel density that keeps the lightmap within
TEXEL_BUDGET texels. The bake goes beside the file (FILE.bake: bakefolder.default_folder).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from baker.errors import DirlightError

GLTF_SUFFIXES = (".glb", ".gltf")
DEFAULT_SUN_DIRECTION = (0.45, 0.8, 0.35)  # towards the sun, normalised when written
DEFAULT_SUN_IRRADIANCE = (3.0, 2.85, 2.6)  # W/m², the courtyard's noon
DEFAULT_SKY_ZENITH = (0.2, 0.3, 0.5)  # W/(m² sr)
DEFAULT_SKY_HORIZON = (0.45, 0.5, 0.55)
CAMERA_FOV_DEG = 50.0
CAMERA_DIRECTION = (0.55, 0.45, 1.0)  # from the box centre towards the camera (up and to the side, never straight down)
CAMERA_MARGIN = 1.1  # the bounding sphere fills 1 / this of the vertical field of view
MAX_TEXEL_DENSITY = 8.0  # texels per metre: BakeSettings' default, for small files
TEXEL_BUDGET = 1_000_000  # lightmap texels at most (about 1.3 s per 256-ray gather pass per million here)


def is_gltf(path: str | Path) -> bool:
    return Path(path).suffix.lower() in GLTF_SUFFIXES


def sun_from_lights(doc: dict, lights: list[dict]) -> tuple[np.ndarray, np.ndarray, str] | None:
    """The first directional light of a glTF's KHR_lights_punctual nodes (baker.gltf.Gltf.lights)
    -> (direction towards it (3,), irradiance (3,), its name), or None."""
    defs = doc.get("extensions", {}).get("KHR_lights_punctual", {}).get("lights", [])
    for entry in lights:
        li = entry.get("light")
        if not isinstance(li, int) or isinstance(li, bool) or not 0 <= li < len(defs):
            continue  # baker.gltf reports a bad index when the geometry loads
        d = defs[li]
        if d.get("type") != "directional":
            continue
        z = np.asarray(entry["matrix"], np.float64)[:3, 2]  # the light shines along the node's -Z
        if np.linalg.norm(z) < 1e-12:
            continue
        colour = np.asarray(d.get("color", [1.0, 1.0, 1.0]), np.float64)
        return z / np.linalg.norm(z), colour * float(d.get("intensity", 1.0)), str(d.get("name", f"light {li}"))
    return None


def framing_camera(lo: np.ndarray, hi: np.ndarray, fov_deg: float = CAMERA_FOV_DEG) -> tuple[np.ndarray, np.ndarray]:
    """Box lo, hi (3,) -> (position, target) (3,) each: the box's bounding sphere fills the vertical
    field of view (with CAMERA_MARGIN), seen from CAMERA_DIRECTION."""
    centre = (lo + hi) / 2
    radius = max(float(np.linalg.norm(hi - lo)) / 2, 1e-3)
    distance = CAMERA_MARGIN * radius / math.sin(math.radians(fov_deg) / 2)
    d = np.asarray(CAMERA_DIRECTION, np.float64)
    return centre + distance * d / np.linalg.norm(d), centre


def texel_density(area: float) -> float:
    """Texels per metre for `area` m² of surface: MAX_TEXEL_DENSITY, lowered to keep TEXEL_BUDGET,
    rounded down to 2 significant digits."""
    density = min(MAX_TEXEL_DENSITY, math.sqrt(TEXEL_BUDGET / max(area, 1e-9)))
    digits = 1 - math.floor(math.log10(density))
    return max(0.01, math.floor(density * 10 ** digits) / 10 ** digits)


def _surface_area(meshes) -> float:
    total = 0.0
    for m in meshes:
        t = m.positions[m.indices].astype(np.float64)
        total += 0.5 * float(np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1).sum())
    return total


def _vec(v) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"


def scene_toml(path: str | Path) -> str:
    """The commented scene.toml for the glTF at `path` (its geometry key names the file by its name,
    so the text belongs beside it)."""
    from baker import gltf

    path = Path(path)
    if not path.is_file():
        raise DirlightError(f"scene file not found: {path}")
    g = gltf.load(path)
    meshes, _, _ = gltf.to_scene(g)
    if not meshes:
        raise DirlightError(f"{path}: the scene has no triangle geometry")
    lo = np.min([m.positions.min(0) for m in meshes], axis=0).astype(np.float64)
    hi = np.max([m.positions.max(0) for m in meshes], axis=0).astype(np.float64)
    position, target = framing_camera(lo, hi)
    sun = sun_from_lights(g.json, g.lights)
    if sun is None:
        direction = np.asarray(DEFAULT_SUN_DIRECTION) / np.linalg.norm(DEFAULT_SUN_DIRECTION)
        irradiance, origin = np.asarray(DEFAULT_SUN_IRRADIANCE), "dirlight's default sun (the file has no directional light)"
    else:
        direction, irradiance, name = sun
        origin = f"the file's KHR_lights_punctual directional light {name!r}"
    if np.max(irradiance) <= 0:
        raise DirlightError(f"{path}: its directional light has no intensity (a [sun] needs irradiance > 0)")
    area = _surface_area(meshes)
    return "\n".join([
        f"# {path.stem}: written by `dirlight init {path.name}`; every key below is optional but geometry.",
        "# The whole format: docs/design.md section 2.1 (and docs/walk.md for bare glTF files).",
        "",
        f"geometry = {json.dumps(path.name)}  # glTF 2.0 (.glb or .gltf), relative to this file",
        "",
        f"# {origin}",
        "[sun]",
        f"direction = {_vec(direction)}  # towards the sun (normalised)",
        f"irradiance = {_vec(irradiance)}  # W/m2 on a surface facing the sun, linear RGB",
        "angular_diameter_deg = 0.53  # the real sun; larger softens the shadows",
        "# layer = true  # the sun as a layer of its own with a baked shadow mask (docs/sun.md)",
        "",
        "[sky]  # radiance W/(m2 sr) of rays that escape: horizon + (zenith - horizon) * max(dir.y, 0)",
        f"zenith = {_vec(DEFAULT_SKY_ZENITH)}",
        f"horizon = {_vec(DEFAULT_SKY_HORIZON)}",
        "",
        "[bake]",
        f"texel_density = {texel_density(area):g}  # lightmap texels per metre ({area:.4g} m2 of surface; "
        f"at most {MAX_TEXEL_DENSITY:g}, and {TEXEL_BUDGET} texels)",
        "samples = 256  # gather rays per texel per pass (draft quality: a quarter)",
        "bounces = 3  # diffuse bounces after the direct light",
        "# probe_spacing = 1.0  # metres between the light probes that light characters and props",
        "",
        "[render]",
        "size = [640, 360]  # `shot` and `compare` default size, pixels",
        "exposure = 1.0  # multiplies the radiance before the tonemap",
        "",
        "# Characters and props that cast soft shadows: [[occluder]] tables (docs/shadows.md, docs/props.md), e.g.",
        '# [[occluder]]',
        '# kind = "character"',
        f"# path = [{_vec(np.array([lo[0], lo[1], (lo[2] + hi[2]) / 2]))}, {_vec(np.array([hi[0], lo[1], (lo[2] + hi[2]) / 2]))}]",
        "# speed = 1.2",
        "",
        "# the first camera: walk starts here, shot and bench use it; this one frames the scene's bounds",
        "[[camera]]",
        'name = "overview"',
        f"position = {_vec(position)}",
        f"target = {_vec(target)}",
        f"fov_y_deg = {CAMERA_FOV_DEG:g}  # vertical field of view, degrees",
        "",
    ])


def write_init(path: str | Path, out: str | Path | None = None, force: bool = False) -> Path:
    """`dirlight init`: write scene_toml(path) to `out` (default FILE.toml beside the glTF, whose
    bake folder FILE.bake is the one the bare file uses) -> the path written. An existing file is
    kept unless force."""
    path = Path(path)
    if not is_gltf(path):
        raise DirlightError(f"init takes a .glb or .gltf file, got {path}")
    if not path.is_file():
        raise DirlightError(f"glTF file not found: {path}")
    out = path.with_suffix(".toml") if out is None else Path(out)
    if out.suffix.lower() != ".toml":
        raise DirlightError(f"--out must be a .toml file, got {out}")
    if out.is_dir():
        raise DirlightError(f"--out {out}: is a folder, not a file")
    if out.exists() and not force:
        raise DirlightError(f"{out} exists; pass --force to overwrite it")
    if not out.parent.is_dir():
        raise DirlightError(f"output folder does not exist: {out.parent}")
    text = scene_toml(path)
    if out.parent.resolve() != path.parent.resolve():  # the geometry key is relative to the TOML
        import os

        rel = Path(os.path.relpath(path.resolve(), out.parent.resolve())).as_posix()
        text = text.replace(f"geometry = {json.dumps(path.name)}", f"geometry = {json.dumps(rel)}", 1)
    out.write_text(text, encoding="utf-8")
    return out
