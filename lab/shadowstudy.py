"""`dirlight study shadowstudy SCENE`: our character shadows against Mitsuba renders that contain the
actual spheres and capsules, in and around the shadow, per cap-intersection form and cone angle.

For each pose (a time on the walk) the reference is rendered twice at the same seed: with the
occluders (viewer/reference.py occluder_shapes) and without (the plain reference the accuracy
table uses). The region "in and around the shadow" = pixels where the two references differ by
more than REGION_THRESHOLD of the plain one plus NOISE_SIGMAS times their median difference (on
REGION_BLOCK means, to see through the noise),
dilated by REGION_DILATE pixels, minus the pixels the occluders themselves cover (ray-capsule
tests in numpy) and COVER_MARGIN pixels around them. Our image is rendered with the same occluders at the same time; the errors are
taken over the region only: relative MAE of luminance and mean FLIP; and for comparison our image
with no shadows at all (the occluders drawn, their shadows off).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from baker.errors import DirlightError
from baker.scene import Camera, Scene
from dirlight import args as args_
from viewer.camera import View
from viewer.shadowregion import capsule_mask, choose_poses, region_metrics, render_ours, shadow_region

CONES_DEG = (2.0, 5.0, 10.0, 15.0, 20.0, 30.0)


def study(scene: Scene, bake, camera=None, poses: int = 3, cones=CONES_DEG, spp: int = 1024,
          ssaa: int = 4, log=print, outdir=None, shadow_scale: int = 1, light: str | None = None,
          mode=None) -> dict:
    """Every pose x method x cone against the reference with the occluders -> {"rows": [...],
    "poses": [t...], "camera", "pixels", "default"}; rows hold pose, method, cone_deg (None = no
    shadows), rel_mae and flip over the pose's shadow region. The scene's own [shadows] method and
    cone_deg ("default") are always among them: its cone is added to `cones` if missing."""
    from viewer.context import headless_context
    from viewer.passes.occluders import scene_rows
    from viewer.reference import render_reference_timed
    from viewer.renderer import Renderer

    cam = camera if isinstance(camera, Camera) else (scene.camera(camera) if camera else scene.cameras[0])
    view = View.from_camera(cam)
    size = tuple(scene.render_size)
    times = choose_poses(scene, view, poses)
    default = {"method": scene.shadows.method, "cone_deg": float(scene.shadows.cone_deg)}
    image_cone = cones[len(cones) // 2]  # the cone --outdir's images show, of the cones asked for
    cones = tuple(cones) + (() if default["cone_deg"] in cones else (default["cone_deg"],))
    plain = render_reference_timed(scene, cam, size, spp, 0).image
    from viewer.options import FrameOptions

    options = FrameOptions.for_scene(scene, mode, deferred=True)
    options = options.with_shadows(scale=shadow_scale, light=light or scene.shadows.light)
    renderer = Renderer(headless_context(), scene, bake, options)
    renderer.set_props([])  # the characters alone: the references hold no props (the prop study has them)
    rows, regions = [], []
    try:
        for k, t in enumerate(times):
            occ_rows = scene_rows(scene, t)
            ref = render_reference_timed(scene, cam, size, spp, 0, occluders=occ_rows).image
            covered = capsule_mask(view, size, occ_rows)
            region = shadow_region(ref, plain, covered)
            regions.append(int(region.sum()))
            log(f"pose {k}: t = {t:.2f} s, shadow region {region.sum()} px, occluders cover {covered.sum()} px")
            base = render_ours(renderer, view, size, t, ssaa, shadows=False)
            rows.append({"pose": k, "time": t, "method": "none", "cone_deg": None,
                         **region_metrics(base, ref, region, scene.exposure)})
            for method in ("exact", "approx"):
                for cone in cones:
                    ours = render_ours(renderer, view, size, t, ssaa, True, method, cone)
                    rows.append({"pose": k, "time": t, "method": method, "cone_deg": cone,
                                 **region_metrics(ours, ref, region, scene.exposure)})
                    if outdir is not None and method == "exact" and cone == image_cone:
                        _write_pose(outdir, f"{scene.name}_{cam.name}_pose{k}", ours, ref, region, scene.exposure)
    finally:
        renderer.release()
    return {"scene": scene.name, "camera": cam.name, "poses": times, "pixels": regions, "rows": rows,
            "shadow_scale": shadow_scale, "light": options.shadows.light, "mode": str(options.variant),
            "sun_deg": None if scene.sun is None else scene.sun.angular_diameter_deg, "spp": spp, "ssaa": ssaa,
            "default": default}


def _write_pose(outdir, stem: str, ours: np.ndarray, ref: np.ndarray, region: np.ndarray, exposure: float) -> None:
    """ours | reference | region outline, tonemapped, side by side (PNG)."""
    from pathlib import Path

    from viewer.imageio import write_png
    from viewer.metrics import default_tonemap, to_uint8

    tm = default_tonemap(exposure)
    a, b = to_uint8(tm(ours)), to_uint8(tm(ref))
    c = b.copy()
    c[region] = (0.5 * c[region] + 0.5 * np.array([255, 64, 0])).astype(np.uint8)
    Path(outdir).mkdir(parents=True, exist_ok=True)
    write_png(Path(outdir) / f"{stem}.png", np.concatenate([a, b, c], 1))


def summary(result: dict) -> list[dict]:
    """Per method x cone (the no-shadow baseline first): the means over poses the markdown prints,
    the per-pose values, and whether it is the scene's own [shadows] setting ("default")."""
    rows = result["rows"]
    d = result.get("default") or {}
    keys = sorted({(r["method"], r["cone_deg"]) for r in rows}, key=lambda k: (k[0] != "none", k[0], k[1] or 0))
    out = []
    for m, c in keys:
        sel = [r for r in rows if r["method"] == m and r["cone_deg"] == c]
        out.append({"method": m, "cone_deg": c, "rel_mae": float(np.mean([r["rel_mae"] for r in sel])),
                    "flip": float(np.mean([r["flip"] for r in sel])), "per_pose_rel_mae": [r["rel_mae"] for r in sel],
                    "per_pose_flip": [r["flip"] for r in sel],
                    "default": m == d.get("method") and c is not None and c == d.get("cone_deg")})
    return out


def best_cones(summ: list[dict]) -> dict[str, tuple[float, float]]:
    """method -> (cone, mean rel. MAE) of its lowest mean rel. MAE (the first cone of a tie)."""
    best: dict[str, tuple[float, float]] = {}
    for s in summ:
        if s["method"] != "none" and (s["method"] not in best or s["rel_mae"] < best[s["method"]][1]):
            best[s["method"]] = (s["cone_deg"], s["rel_mae"])
    return best


def markdown(result: dict) -> str:
    """Mean over poses of each method x cone, the no-shadow baseline, and the best cone."""
    head = ("| method | cone half-angle | rel. MAE (mean of poses) | FLIP (mean) | per pose rel. MAE |\n"
            "|---|---|---|---|---|\n")
    lines = []
    summ = summary(result)
    for s in summ:
        label = "no shadows" if s["method"] == "none" else s["method"]
        cone = "" if s["cone_deg"] is None else f"{s['cone_deg']:g}°" + (", the scene's" if s["default"] else "")
        lines.append(f"| {label} | {cone} | {s['rel_mae']:.4f} | {s['flip']:.4f} | "
                     + " / ".join(f"{v:.4f}" for v in s["per_pose_rel_mae"]) + " |")
    poses = ", ".join(f"{t:.2f} s ({p} px)" for t, p in zip(result["poses"], result["pixels"], strict=True))
    out = (f"{result['scene']} / {result['camera']}, poses at {poses}, Mitsuba {result['spp']} spp; sun "
           f"{result['sun_deg']}° across; occluder pass at 1/{result.get('shadow_scale', 1)} resolution; light cone "
           f"around the {result.get('light', 'dominant')} direction; mode {result.get('mode', 'ad')}\n\n"
           + head + "\n".join(lines))
    out += "\n\nbest cone half-angle: " + ", ".join(f"{m} {c:g}° (rel. MAE {e:.4f})" for m, (c, e) in best_cones(summ).items())
    return out


def json_report(result: dict) -> dict:
    """`shadowstudy --json`: the markdown's numbers, one "table" entry per method x cone (means
    over poses, and per pose); top-level rel_mae and flip of the scene's own [shadows] method and
    cone (None if the study has no such row)."""
    summ = summary(result)
    default = next((s for s in summ if s["default"]), None)
    return {"command": "shadowstudy", "scene": result["scene"], "camera": result["camera"], "spp": result["spp"],
            "ssaa": result.get("ssaa"), "shadow_scale": result.get("shadow_scale", 1),
            "light": result.get("light", "dominant"), "sun_deg": result["sun_deg"],
            "poses": [{"pose": k, "time": t, "pixels": p}
                      for k, (t, p) in enumerate(zip(result["poses"], result["pixels"], strict=True))],
            "default": result.get("default"),
            "rel_mae": None if default is None else default["rel_mae"],
            "flip": None if default is None else default["flip"],
            "table": summ,
            "best": [{"method": m, "cone_deg": c, "rel_mae": e} for m, (c, e) in best_cones(summ).items()]}


def parse_view(text: str) -> Camera:
    """"px,py,pz,tx,ty,tz[,fov]" -> a Camera named "view"."""
    from baker.errors import DirlightError

    try:
        v = [float(x) for x in text.split(",")]
    except ValueError:
        v = []
    if len(v) not in (6, 7) or not np.isfinite(v).all() or np.allclose(v[:3], v[3:6]):
        raise DirlightError(f"--view needs px,py,pz,tx,ty,tz[,fov_deg] with distinct points, got {text!r}")
    return Camera("view", np.array(v[:3]), np.array(v[3:6]), v[6] if len(v) == 7 else 45.0)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study shadowstudy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--camera", help="default: the scene's first camera")
    p.add_argument("--view", help="px,py,pz,tx,ty,tz[,fov_deg]: a view of its own instead of a scene camera")
    p.add_argument("--poses", type=int, default=3)
    p.add_argument("--cones", default=",".join(f"{c:g}" for c in (2, 5, 10, 15, 20, 30)),
                   help="light-cone half-angles, degrees (comma-separated)")
    p.add_argument("--spp", type=int, default=1024)
    p.add_argument("--ssaa", type=int, default=4)
    p.add_argument("--outdir", type=Path, help="write ours | reference | region images per pose")
    p.add_argument("--shadow-scale", type=int, default=1, choices=(1, 2, 4),
                   help="run the occluder pass at 1/N resolution (upsampled)")
    p.add_argument("--light", choices=("dominant", "sun"),
                   help="the light cone's axis: each pixel's dominant direction or the sun's (default: the scene's)")
    p.add_argument("--json", type=Path, metavar="FILE",
                   help="also write every number of the table as one JSON object, with rel_mae and flip of the "
                        "scene's [shadows] method and cone at the top")
    args_.add_mode_arg(p)
    args_.add_bake_args(p, out=False)
    return p


def command(args) -> int:
    plain = args_.load(args.scene)  # the scene's own checks, before any bake
    if not plain.occluders:
        raise DirlightError(f"{args.scene} has no [[occluder]] entries to study")
    if args.light == "sun" and plain.sun is None:
        raise DirlightError(f"{args.scene}: --light sun needs a scene with a [sun]")
    scene, bake = args_.scene_and_bake(args)
    cones = args_.number_list(args.cones, "--cones", 0, 90, "half-angles in [0, 90] degrees")
    camera = parse_view(args.view) if args.view else args.camera
    if isinstance(camera, str):
        scene.camera(camera)
    if args.light == "sun" and scene.sun is None:
        raise DirlightError(f"{args.scene}: --light sun needs a scene with a [sun]")
    result = study(scene, bake, camera, args.poses, cones, args.spp, args.ssaa,
                   log=args_.log, outdir=args.outdir, shadow_scale=args.shadow_scale,
                   light=args.light, mode=args.mode)
    print(markdown(result))
    if args.json:
        from dirlight.jsonout import write_json

        write_json(args.json, json_report(result))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
