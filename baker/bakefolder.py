"""The bake folder (docs/design.md §2.3): EXR maps + atlas + manifest, written atomically.

Layout of NAME.bake/:
  manifest.json  format_version, scene_hash, settings, lightmap size, stats, sha256 of each file
  sh_l2.exr      (H, W) x 27 channels "L{k}.{R,G,B}", k = SH index 0..8, half float, linear
  irradiance.exr R,G,B irradiance at the geometric normal (a traditional lightmap; mode "flat")
  ambient.exr    R,G,B ambient radiance a (its irradiance is pi a)             } the talk's pair,
  directional.exr R,G,B directional intensity c (irradiance c max(0, n.d))    } fitted along the
  direction.png  RGB8 unit dominant light direction d, world space, filtered,  } filtered direction
                 stored as the viewer uploads it: round((d / 2 + 1/2) 255) (format 6;
                 direction.exr, half floats, before)
  *_unfiltered.exr the same three fitted along the unfiltered direction (mode "ad-unfiltered")
  *_nosun.exr    from format 5 on, in scenes with a sun: every map above (sh_l2 included) without
                 the sun's direct light, for the sun layer (baker/sunmask.py)
  sun_mask.exr   V, D, W: the sun's visibility, signed distance to the shadow boundary (texels)
                 and penumbra width (texels) (baker/sunmask.py); with the _nosun maps
  atlas.npz      per mesh i: vmap_i (k,) int32 source vertex of each atlas vertex,
                 indices_i (m, 3) int32, uv1_i (k, 2) float32 lightmap UV in [0, 1], v up;
                 valid (H, W) uint8: texels that were baked (not padding, not rejected)
  probes.npz     the SH probe grid for dynamic objects (baker/probes.py: origin, spacing, shape,
                 sh (nz, ny, nx, 9, 3) float32, valid (nz, ny, nx) bool); from format 3 on
  props.npz      the occlusion volumes of the rigid props (baker/props.py: per prop its grid,
                 cone (nz, ny, nx, 4) float16, occupancy); from format 4 on, when the scene has props
  reflections.json the reflection probes (baker/reflections.py: per probe its position, box, blend,
                 roughness per level, SH and the sun's SH share) and reflection_<i>.exr its
                 prefiltered octahedral levels packed in one RGB half-float image; only when the
                 scene names [[reflection_probe]] entries (older bakes and scenes without: none,
                 Bake.reflections is None)
Map arrays are (H, W, ...) with row 0 at v = 0 (OpenGL texture order); the EXR files are
flipped on write and read so that image viewers show them upright.
"""

from __future__ import annotations

import hashlib
import json
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from baker import atomic, exr, probes, props, reflections
from baker.atlasmesh import AtlasMesh  # noqa: F401  (read_bake's atlas; its home is baker/atlasmesh.py)
from baker.errors import DirlightError
from baker.probes import ProbeGrid

FORMAT_VERSION = 6
MANIFEST = "manifest.json"  # written last: a folder that holds it is a whole bake
WRITE_THREADS = 2  # threads write_bake encodes its images on (this machine's cores)
# 2: without probes.npz (Bake.probes is None); 3: without props.npz (Bake.props is empty);
# 4: without the sun layer (no _nosun maps, no sun_mask: the viewer draws the talk's pair only);
# 5: direction maps as half-float EXR (6 bytes a texel where the viewer reads 3)
READABLE_FORMATS = (2, 3, 4, 5, FORMAT_VERSION)
CHANNELS = "RGB"
PAIR_MAPS = ("irradiance", "ambient", "directional", "direction",
              "ambient_unfiltered", "directional_unfiltered", "direction_unfiltered")
MAPS = (*PAIR_MAPS, *(m + "_nosun" for m in PAIR_MAPS), "sun_mask")  # (H, W, 3) each


def is_direction(name: str) -> bool:
    """"direction", "direction_unfiltered_nosun", ...: the unit-vector maps (not "directional")."""
    return name.startswith("direction") and not name.startswith("directional")


def encode_direction_bytes(d: np.ndarray) -> np.ndarray:
    """Unit directions (..., 3) -> (..., 3) uint8 round((d / 2 + 1/2) 255): the bytes the bake
    stores and the viewer uploads (viewer.shading.encode_direction is this)."""
    return np.clip(np.round((np.asarray(d, np.float64) * 0.5 + 0.5) * 255.0), 0, 255).astype(np.uint8)


def decode_direction_bytes(b: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 -> float32 2 b / 255 - 1, not renormalised: encode_direction_bytes gives the
    same bytes back, so a stored direction uploads bit for bit as it was baked."""
    return (np.asarray(b, np.float32) * np.float32(2.0 / 255.0) - np.float32(1.0)).astype(np.float32)


def map_channels(name: str) -> str:
    if name == "sun_mask":
        return "VDW"
    return "XYZ" if name.startswith("direction") and not name.startswith("directional") else CHANNELS


@dataclass
class Bake:
    folder: Path
    manifest: dict
    sh: np.ndarray  # (H, W, 9, 3) float32 SH radiance coefficients per texel
    atlas: list[AtlasMesh]
    maps: dict[str, np.ndarray] = field(default_factory=dict)  # MAPS name -> (H, W, 3) float32
    valid: np.ndarray | None = None  # (H, W) bool baked texels
    probes: ProbeGrid | None = None  # the SH probe grid; None in bakes from before format 3
    props: list[props.PropVolume] = field(default_factory=list)  # occlusion volumes, one per prop
    sh_nosun: np.ndarray | None = None  # (H, W, 9, 3) the SH without the sun's direct light (format 5, a sun)
    reflections: reflections.ReflectionSet | None = None  # the reflection probes, when the scene names any

    @property
    def has_sun_layer(self) -> bool:
        """Whether this bake holds the sun layer (its mask and the maps without the sun)."""
        return "sun_mask" in self.maps

    @property
    def size(self) -> tuple[int, int]:
        return self.sh.shape[1], self.sh.shape[0]


def default_folder(scene_path: Path) -> Path:
    scene_path = Path(scene_path)
    name = scene_path.parent.name if scene_path.name == "scene.toml" else scene_path.stem
    return scene_path.parent / f"{name}.bake"


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_map_exr(path: Path, channels: dict[str, np.ndarray]) -> None:
    """channels: name -> (H, W) arrays in GL row order (row 0 = bottom), stored as half floats,
    flipped so that the file is upright (baker/exr.py holds rows top first)."""
    exr.write(path, {k: np.flipud(v) for k, v in channels.items()}, np.float16)


def _write_png(path: Path, rgb8: np.ndarray) -> None:
    """(H, W, 3) uint8 in GL row order -> an RGB PNG shown upright (flipped, as the EXRs)."""
    from PIL import Image

    Image.fromarray(np.ascontiguousarray(np.flipud(rgb8)), "RGB").save(path, format="PNG", optimize=False)


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(path) as im:
            if im.mode != "RGB":
                raise ValueError(f"mode {im.mode}, not RGB")
            return np.flipud(np.asarray(im, np.uint8)).copy()
    except (OSError, ValueError) as e:
        raise DirlightError(f"cannot read {path} ({e})") from None


def read_map_exr(path: Path) -> dict[str, np.ndarray]:
    """write_map_exr's file -> name -> (H, W) float32 in GL row order (row 0 = bottom)."""
    return {k: np.flipud(v) for k, v in exr.read(path)[0].items()}


def sh_channels(sh: np.ndarray) -> dict[str, np.ndarray]:
    """(H, W, 9, 3) -> {"L0.R": (H, W), ...}."""
    return {f"L{k}.{c}": sh[:, :, k, j] for k in range(sh.shape[2]) for j, c in enumerate(CHANNELS)}


def write_bake(folder: Path, sh: np.ndarray, atlas: list[AtlasMesh], manifest: dict,
               maps: dict[str, np.ndarray] | None = None, valid: np.ndarray | None = None,
               probe_grid: ProbeGrid | None = None, prop_volumes: list | None = None,
               sh_nosun: np.ndarray | None = None,
               reflection_set: reflections.ReflectionSet | None = None) -> None:
    """Write into a temporary sibling folder, then swap it into place (baker/atomic.py
    write_folder: a crash keeps the old bake, which the next reader puts back).

    sh (H, W, 9, 3); maps: MAPS names -> (H, W, 3); valid (H, W) bool; probe_grid -> probes.npz;
    prop_volumes (baker/props.py PropVolume) -> props.npz when there are any; reflection_set
    (baker/reflections.py) -> reflections.json + reflection_<i>.exr when there are any."""
    folder = Path(folder)
    try:
        atomic.write_folder(folder, lambda tmp: _write_files(tmp, sh, atlas, manifest, maps or {}, valid, probe_grid,
                                                             prop_volumes, sh_nosun, reflection_set), MANIFEST)
    except OSError as e:
        raise DirlightError(f"cannot write the bake folder {folder} ({e.strerror or e}); the previous bake, "
                            "if any, is intact") from None


def _write_files(tmp: Path, sh: np.ndarray, atlas: list[AtlasMesh], manifest: dict, maps: dict[str, np.ndarray],
                 valid: np.ndarray | None, probe_grid: ProbeGrid | None, prop_volumes: list | None,
                 sh_nosun: np.ndarray | None, reflection_set: reflections.ReflectionSet | None) -> None:
    """write_bake's files into the empty folder tmp, the manifest (with every other file's sha256) last."""
    for name, img in maps.items():
        if name not in MAPS or img.shape != sh.shape[:2] + (3,):
            raise ValueError(f"bake map {name!r} has shape {img.shape}; expected one of {MAPS}, {sh.shape[:2] + (3,)}")
    jobs = [(write_map_exr, tmp / "sh_l2.exr", sh_channels(sh))]
    if sh_nosun is not None:
        jobs.append((write_map_exr, tmp / "sh_l2_nosun.exr", sh_channels(sh_nosun)))
    for name, img in maps.items():
        if is_direction(name):  # 8 bits, as the viewer reads it (module doc)
            jobs.append((_write_png, tmp / f"{name}.png", encode_direction_bytes(img)))
        else:
            jobs.append((write_map_exr, tmp / f"{name}.exr", {ch: img[:, :, j] for j, ch in enumerate(map_channels(name))}))
    arrays = {}
    if valid is not None:
        arrays["valid"] = np.asarray(valid, np.uint8)
    for i, a in enumerate(atlas):
        arrays[f"vmap_{i}"] = a.vmap.astype(np.int32)
        arrays[f"indices_{i}"] = a.indices.astype(np.int32)
        arrays[f"uv1_{i}"] = a.uv1.astype(np.float32)
    jobs.insert(0, (lambda: np.savez_compressed(tmp / "atlas.npz", **arrays),))  # a level's is the longest
    if probe_grid is not None:
        jobs.append((probes.write, tmp / probes.FILE, probe_grid))
    if prop_volumes:
        jobs.append((props.write, tmp / props.FILE, prop_volumes))
    if reflection_set is not None and len(reflection_set):
        jobs.append((reflections.write, tmp, reflection_set))
    # every file on WRITE_THREADS threads (OpenEXR's, PIL's and zlib's encoders let go of the
    # GIL); the pool is left only when every write has ended, so a failed one leaves none
    # running in tmp when it is removed
    with ThreadPoolExecutor(WRITE_THREADS, thread_name_prefix="dirlight-write") as ex:
        for f in [ex.submit(*job) for job in jobs]:
            f.result()
    manifest = dict(manifest, format_version=FORMAT_VERSION,
                    lightmap_size=[int(sh.shape[1]), int(sh.shape[0])],
                    files={p.name: _sha256(p) for p in sorted(tmp.iterdir())})
    (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, sort_keys=True))


def recover(folder: Path) -> None:
    """Finish or undo a bake folder swap that a crash interrupted (atomic.recover_folder)."""
    atomic.recover_folder(folder, MANIFEST)


def read_manifest(folder: Path) -> dict | None:
    recover(folder)
    try:
        return json.loads((Path(folder) / MANIFEST).read_text())
    except (OSError, json.JSONDecodeError):
        return None


def read_bake(folder: Path, verify: bool = True) -> Bake:
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is None:
        raise DirlightError(f"no bake at {folder} (run: dirlight bake SCENE)")
    if manifest.get("format_version") not in READABLE_FORMATS:
        raise DirlightError(f"{folder}: bake format {manifest.get('format_version')} is not {FORMAT_VERSION}; rebake")
    if verify:
        for name, digest in manifest["files"].items():
            if not (folder / name).is_file() or _sha256(folder / name) != digest:
                raise DirlightError(f"{folder}: {name} is missing or does not match the manifest; rebake")
    sh = _read_sh(folder / "sh_l2.exr")
    sh_nosun = _read_sh(folder / "sh_l2_nosun.exr") if (folder / "sh_l2_nosun.exr").is_file() else None
    with np.load(folder / "atlas.npz") as z:
        n = len([k for k in z.files if k.startswith("vmap_")])
        atlas = [AtlasMesh(z[f"vmap_{i}"], z[f"indices_{i}"], z[f"uv1_{i}"]) for i in range(n)]
        valid = z["valid"].astype(bool) if "valid" in z.files else None
    maps = {}
    for name in MAPS:
        if is_direction(name) and (folder / f"{name}.png").is_file():
            maps[name] = decode_direction_bytes(_read_png(folder / f"{name}.png"))
        elif (folder / f"{name}.exr").is_file():
            ch = read_map_exr(folder / f"{name}.exr")
            maps[name] = np.stack([ch[c] for c in map_channels(name)], -1).astype(np.float32)
    grid = None
    if probes.FILE in manifest.get("files", {}):
        try:
            grid = probes.read(folder / probes.FILE)
        except (OSError, KeyError, ValueError) as e:
            raise DirlightError(f"{folder}: cannot read {probes.FILE} ({e}); rebake") from None
    volumes = []
    if props.FILE in manifest.get("files", {}):
        try:
            volumes = props.read(folder / props.FILE)
        except (OSError, KeyError, ValueError) as e:
            raise DirlightError(f"{folder}: cannot read {props.FILE} ({e}); rebake") from None
    refl = None
    if reflections.FILE in manifest.get("files", {}):
        try:
            refl = reflections.read(folder)
        except (OSError, KeyError, ValueError) as e:
            raise DirlightError(f"{folder}: cannot read {reflections.FILE} ({e}); rebake") from None
    return Bake(folder=folder, manifest=manifest, sh=sh, atlas=atlas, maps=maps, valid=valid,
                probes=grid, props=volumes, sh_nosun=sh_nosun, reflections=refl)


def _read_sh(path: Path) -> np.ndarray:
    ch = read_map_exr(path)
    try:
        return np.stack([np.stack([ch[f"L{k}.{c}"] for c in CHANNELS], -1) for k in range(9)], 2).astype(np.float32)
    except KeyError as e:
        raise DirlightError(f"{path}: no channel {e} (not a dirlight SH map); rebake") from None
