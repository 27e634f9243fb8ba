"""`dirlight compare`: our headless shot against the Mitsuba 3 reference of the same view."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from baker.bakefolder import Bake
from baker.scene import Scene
from baker.variant import Variant, default_variant
from viewer.shading import gpu_bytes, storage_bytes

BLOCK = 4  # pixels per side of the block means in the second rel. MAE


def compare(scene: Scene, bake: Bake, camera: str, size: tuple[int, int] | None = None, spp: int = 1024,
            ssaa: int = 8, outdir: Path | None = None, noise_floor: bool = False, log=print,
            variant: Variant | None = None, sun_mask: str | None = None) -> dict:
    """Render ours (ssaa x ssaa box-filtered, shading `variant`, None: the scene's default) and the
    cached reference; return the metrics, with the variant's lightmap bytes per texel (packed
    storage and as uploaded; the sun layer's mask in sun_mask, None: the scene's [sun] mask).

    With noise_floor, a second reference with another seed is rendered and the same metrics
    between the two references are reported: the part of the error that is reference noise.
    """
    from viewer import metrics
    from viewer.imageio import write_exr
    from viewer.reference import render_reference_timed
    from viewer.shot import render_linear, shot_options

    cam = scene.camera(camera)
    size = tuple(size) if size else tuple(scene.render_size)
    variant = default_variant(scene) if variant is None else variant
    layer = variant.sun
    encoding = (sun_mask or scene.sun.mask) if layer else None
    options = shot_options(scene, variant=variant, **({"sun_mask": encoding} if layer else {}))
    ours = render_linear(scene, bake, cam, size=size, ssaa=ssaa, options=options)
    ref = render_reference_timed(scene, cam, size=size, spp=spp, seed=0)
    log(f"reference: {'cached' if ref.cached else f'rendered in {ref.seconds:.1f} s'} ({ref.path})")
    res = image_metrics(ours, ref.image, scene.exposure)
    block_mae = res[f"rel_mae_block{BLOCK}"]
    out = {
        "scene": scene.name, "camera": cam.name, "mode": str(variant), "size": list(size), "spp": spp, "ssaa": ssaa,
        "sun_layer": layer, "sun_mask": encoding,
        "bytes_per_texel": storage_bytes(variant, encoding),
        "gpu_bytes_per_texel": gpu_bytes(variant, _sh_dtype(bake), encoding),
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
        stem = f"{scene.name}_{cam.name}_{variant.with_sun(False)}" + (f"_sun-{encoding}" if layer else "")
        paths = metrics.write_comparison(outdir, stem, ours, ref.image, res, scene.exposure)
        write_exr(Path(outdir) / f"{stem}.ours.exr", np.asarray(ours, np.float32))
        (Path(outdir) / f"{stem}.json").write_text(json.dumps(out, indent=2, sort_keys=True))
        out["images"] = {k: str(v) for k, v in paths.items()}
    return out


def image_metrics(ours: np.ndarray, ref: np.ndarray, exposure: float) -> dict:
    """viewer.metrics.compare_images of ours against ref, plus the relative MAE of their BLOCK x
    BLOCK means ("rel_mae_block4"): per-pixel reference noise dominates dim interiors; block means
    keep the bias, not the noise."""
    from viewer import metrics

    res = metrics.compare_images(ours, ref, exposure)
    res[f"rel_mae_block{BLOCK}"] = metrics.relative_mae(metrics.box_downsample(ours, BLOCK),
                                                        metrics.box_downsample(ref, BLOCK))
    return res


def _sh_dtype(bake: Bake) -> str:
    """How the SH array uploads: "f2" when every value is a half (viewer.resources.lightmap_layers)."""
    with np.errstate(over="ignore"):
        return "f2" if np.array_equal(bake.sh.astype(np.float16).astype(np.float32), bake.sh) else "f4"
