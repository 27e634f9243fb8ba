"""Accuracy tables and speed-versus-accuracy charts: bakes (baker) judged by compare (viewer).

The one module besides the CLI that knows both halves; every number it prints comes from a bake
and a Mitsuba comparison made in the same run (references are cached by content hash).
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.scene import Scene
from baker.variant import Base, Variant, default_variant


def accuracy_rows(scenes: list[Scene], spp: int, ssaa: int, outdir: Path | None, noise_floor: bool,
                  log=print, modes: list[Variant] | None = None, sun_encoding: str | None = None,
                  **bake_kw) -> list[dict]:
    """compare() for every camera of every scene at the scenes' default bake settings, once per
    shading variant (default: the scene's own, baker.variant.default_variant); the reference is
    rendered once per camera."""
    from viewer.compare import compare

    rows = []
    for scene in scenes:
        folder = bake(scene, resolve_config(scene, **bake_kw), log=log)
        b = read_bake(folder)
        for cam in scene.cameras:
            for k, variant in enumerate(modes or [default_variant(scene)]):
                r = compare(scene, b, cam.name, spp=spp, ssaa=ssaa, outdir=outdir,
                            noise_floor=noise_floor and k == 0, log=log, variant=variant, sun_mask=sun_encoding)
                r["bake_seconds"] = b.manifest["stats"]["seconds"]
                r["default_mode"] = str(default_variant(scene))  # ad+sun where the scene has a sun layer
                r["rays_per_second"] = b.manifest["stats"]["rays_per_second"]
                rows.append(r)
    return rows


def modes_markdown(rows: list[dict]) -> str:
    """Mode x (bytes per texel, GPU bytes, FLIP, relative MAE) per scene and camera.

    Bytes per texel are the lightmaps the mode reads as packed storage (RGB16F colour, RGB8
    direction, 27 halves of SH); GPU bytes as uploaded (RGBA16F, RGBA8, 7 RGBA16F layers)."""
    head = ("| scene | camera | mode | bytes/texel | GPU bytes/texel | FLIP | rel. MAE | rel. MAE 4x4 |\n"
            "|---|---|---|---|---|---|---|---|\n")
    lines = [f"| {r['scene']} | {r['camera']} | {r['mode']} | {r['bytes_per_texel']} | {r['gpu_bytes_per_texel']} "
             f"| {r['flip_mean']:.4f} | {r['rel_mae']:.4f} | {r['rel_mae_block4']:.4f} |" for r in rows]
    return head + "\n".join(lines)


def accuracy_markdown(rows: list[dict]) -> str:
    head = ("| scene | camera | mode | bake (samples, bounces, texels/m) | bake s | ref spp | rel. MAE | rel. MAE 4x4 "
            "| rel. MSE | FLIP | ref. noise: MAE / MAE 4x4 / FLIP |\n|---|---|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for r in rows:
        s = r["bake_settings"]
        nf = (f"{r['noise_floor_rel_mae']:.4f} / {r['noise_floor_rel_mae_block4']:.4f} / "
              f"{r['noise_floor_flip']:.4f}" if "noise_floor_rel_mae" in r else "-")
        lines.append(f"| {r['scene']} | {r['camera']} | {r['mode']} | {s.get('samples')}, {s.get('bounces')}, "
                     f"{s.get('texel_density')} | {r['bake_seconds']:.1f} | {r['spp']} | {r['rel_mae']:.4f} | "
                     f"{r['rel_mae_block4']:.4f} | {r['rel_mse']:.5f} | {r['flip_mean']:.4f} | {nf} |")
    return head + "\n".join(lines)


def accuracy_json(rows: list[dict], scenes: list[str], spp: int, ssaa: int) -> dict:
    """`accuracy --json`: every number of accuracy_markdown and modes_markdown, one entry of
    "table" per row; top-level rel_mae and flip are the worst (max) over every camera of the
    default shading mode's rows (each scene's default variant, ad+sun where it has a sun layer;
    None when no row has it), per camera in "per_camera"."""
    import numpy as np

    table = []
    for r in rows:
        s = r["bake_settings"]
        table.append({
            "scene": r["scene"], "camera": r["camera"], "mode": r["mode"], "size": r["size"],
            "samples": s.get("samples"), "bounces": s.get("bounces"), "texel_density": s.get("texel_density"),
            "bake_seconds": r["bake_seconds"], "rays_per_second": r.get("rays_per_second"), "spp": r["spp"],
            "ssaa": r["ssaa"], "bytes_per_texel": r["bytes_per_texel"], "gpu_bytes_per_texel": r["gpu_bytes_per_texel"],
            "rel_mae": r["rel_mae"], "rel_mae_block4": r["rel_mae_block4"], "rel_mse": r["rel_mse"],
            "flip": r["flip_mean"], "reference_seconds": r.get("reference_seconds"),
            "noise_floor_rel_mae": r.get("noise_floor_rel_mae"),
            "noise_floor_rel_mae_block4": r.get("noise_floor_rel_mae_block4"),
            "noise_floor_flip": r.get("noise_floor_flip")})
    defaults = [r.get("default_mode", str(Base.AD)) for r in rows]  # per row: its scene's default variant
    per_camera = [{"scene": t["scene"], "camera": t["camera"], "mode": t["mode"], "rel_mae": t["rel_mae"], "flip": t["flip"]}
                  for t, d in zip(table, defaults, strict=True) if t["mode"] == d]
    # np.max, not max: a NaN anywhere makes the worst NaN (null), whatever the order
    worst = {k: float(np.max([c[k] for c in per_camera])) if per_camera else None for k in ("rel_mae", "flip")}
    default = sorted(set(defaults)) or [str(Base.AD)]
    return {"command": "accuracy", "scenes": scenes, "spp": spp, "ssaa": ssaa,
            "default_mode": default[0] if len(default) == 1 else default,
            "modes": list(dict.fromkeys(t["mode"] for t in table)), **worst, "per_camera": per_camera, "table": table}


# the settings a chart sweeps: (label, resolve_config keyword arguments)
SWEEP = [
    ("draft", {"quality": "draft"}),
    ("default x0.5 density", {"quality": "default", "density_scale": 0.5}),
    ("default", {"quality": "default"}),
    ("default, 1 bounce", {"quality": "default", "bounces": 1}),
    ("default, no filter", {"quality": "default", "filter_sigma": 0.0}),
    ("default, raw SH", {"quality": "default", "exact_normal": False}),
    ("high", {"quality": "high"}),
]


def sweep(scene: Scene, camera: str, spp: int, ssaa: int, log=print) -> list[dict]:
    """Bake `scene` at each SWEEP setting (in temporary folders) and compare one camera."""
    from viewer.compare import compare

    out = []
    with tempfile.TemporaryDirectory(prefix="dirlight-chart-") as tmp:
        for label, kw in SWEEP:
            kw = dict(kw)
            scale = kw.pop("density_scale", 1.0)
            if scale != 1.0:
                kw["texel_density"] = scene.bake.texel_density * scale
            cfg = resolve_config(scene, **kw)
            t = time.perf_counter()
            folder = bake(scene, cfg, out=Path(tmp) / f"{len(out)}.bake", log=log)
            seconds = time.perf_counter() - t
            b = read_bake(folder)
            r = compare(scene, b, camera, spp=spp, ssaa=ssaa, outdir=None, log=log)
            r.update({"label": label, "bake_seconds": seconds, "texels": b.manifest["stats"]["texels"]})
            out.append(r)
            log(f"chart: {label}: bake {seconds:.1f} s, rel MAE {r['rel_mae']:.4f}, FLIP {r['flip_mean']:.4f}")
    return out


def write_chart(rows: list[dict], path: Path, title: str) -> Path:
    """Bake seconds against error (relative MAE and FLIP), one labelled point per setting."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, key, name in ((axes[0], "rel_mae", "relative MAE (linear luminance)"), (axes[1], "flip_mean", "mean FLIP")):
        for r in rows:
            ax.scatter(r["bake_seconds"], r[key], s=30)
            ax.annotate(r["label"], (r["bake_seconds"], r[key]), fontsize=8, xytext=(4, 3), textcoords="offset points")
        ax.set_xscale("log")
        ax.set_xlabel("bake time, s (2 processes)")
        ax.set_ylabel(name)
        ax.grid(True, alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
