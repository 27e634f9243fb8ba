"""`dirlight compare`: our headless shot against the Mitsuba 3 reference of the same view."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from baker.bakefolder import Bake
from baker.scene import Scene
from viewer.shading import DEFAULT_MODE, gpu_bytes, storage_bytes

BLOCK = 4  # pixels per side of the block means in the second rel. MAE


def compare(scene: Scene, bake: Bake, camera: str, size: tuple[int, int] | None = None, spp: int = 1024,
            ssaa: int = 8, outdir: Path | None = None, noise_floor: bool = False, log=print,
            mode: str = DEFAULT_MODE, sun_layer: bool | None = None, sun_encoding: str | None = None) -> dict:
    """Render ours (ssaa x ssaa box-filtered, shading `mode`) and the cached reference; return the
    metrics, with the mode's lightmap bytes per texel (packed storage and as uploaded).

    With noise_floor, a second reference with another seed is rendered and the same metrics
    between the two references are reported: the part of the error that is reference noise.
    """
    from viewer import metrics
    from viewer.imageio import write_exr
    from viewer.reference import render_reference_timed
    from viewer.shot import render_linear

    cam = scene.camera(camera)
    size = tuple(size) if size else tuple(scene.render_size)
    ours = render_linear(scene, bake, cam, size=size, ssaa=ssaa, mode=mode, sun_layer=sun_layer,
                         sun_encoding=sun_encoding)
    layer, encoding = resolve_sun_layer(scene, bake, sun_layer, sun_encoding)
    ref = render_reference_timed(scene, cam, size=size, spp=spp, seed=0)
    log(f"reference: {'cached' if ref.cached else f'rendered in {ref.seconds:.1f} s'} ({ref.path})")
    res = metrics.compare_images(ours, ref.image, scene.exposure)
    # per-pixel reference noise dominates dim interiors; 4 x 4 block means keep the bias, not the noise
    block_mae = metrics.relative_mae(metrics.box_downsample(ours, BLOCK), metrics.box_downsample(ref.image, BLOCK))
    out = {
        "scene": scene.name, "camera": cam.name, "mode": mode, "size": list(size), "spp": spp, "ssaa": ssaa,
        "sun_layer": layer, "sun_mask": encoding if layer else None,
        "bytes_per_texel": storage_bytes(mode, layer, encoding),
        "gpu_bytes_per_texel": gpu_bytes(mode, _sh_dtype(bake), layer, encoding),
        "rel_mae": res["rel_mae"], "rel_mse": res["rel_mse"], "flip_mean": res["flip_mean"],
        f"rel_mae_block{BLOCK}": block_mae,
        "reference_seconds": ref.seconds, "bake_settings": bake.manifest.get("settings", {}),
    }
    if noise_floor:
        ref_b = render_reference_timed(scene, cam, size=size, spp=spp, seed=1)
        nf = metrics.noise_floor(ref.image, ref_b.image, scene.exposure)
        nf_block_mae = metrics.relative_mae(metrics.box_downsample(ref.image, BLOCK),
                                            metrics.box_downsample(ref_b.image, BLOCK))
        out.update({"noise_floor_rel_mae": nf["rel_mae"], "noise_floor_flip": nf["flip_mean"],
                    f"noise_floor_rel_mae_block{BLOCK}": nf_block_mae})
    if outdir is not None:
        stem = f"{scene.name}_{cam.name}_{mode}" + (f"_sun-{encoding}" if layer else "")
        paths = metrics.write_comparison(outdir, stem, ours, ref.image, res, scene.exposure)
        write_exr(Path(outdir) / f"{stem}.ours.exr", np.asarray(ours, np.float32))
        (Path(outdir) / f"{stem}.json").write_text(json.dumps(out, indent=2, sort_keys=True))
        out["images"] = {k: str(v) for k, v in paths.items()}
    return out


def resolve_sun_layer(scene: Scene, bake: Bake, sun_layer: bool | None, sun_encoding: str | None) -> tuple[bool, str | None]:
    """What Renderer draws for these arguments: (sun layer on, its mask encoding)."""
    available = scene.sun is not None and bake.has_sun_layer
    layer = (available and scene.sun.layer) if sun_layer is None else bool(sun_layer)
    encoding = sun_encoding or (scene.sun.mask if scene.sun is not None else None)
    return layer, encoding if layer else None


def _sh_dtype(bake: Bake) -> str:
    """How the SH array uploads: "f2" when every value is a half (viewer.resources.lightmap_layers)."""
    with np.errstate(over="ignore"):
        return "f2" if np.array_equal(bake.sh.astype(np.float16).astype(np.float32), bake.sh) else "f4"
