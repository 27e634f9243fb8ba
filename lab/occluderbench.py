"""`dirlight study occluderbench SCENE`: what the occluder passes cost, by count and by coverage.

Two sweeps at one camera (the scene's first), headless, each pass timed by name as in bench.py:
- counts: N spheres whose influence boxes together cover the same share of the screen (radius
  and influence scaled by 1/sqrt(N)), on a grid facing the camera in front of the scene;
- coverage: one sphere whose influence box covers a growing share of the screen.
The covered pixels are the projected influence boxes' area (convex hulls of their 8 corners).
The G-buffer pass of the same frames is the yardstick.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from baker.bakefolder import Bake
from baker.scene import Scene
from dirlight import args as args_
from viewer.bench import DEFAULT_SIZE, WARMUP_FRAMES, pass_medians, pass_timer
from viewer.camera import View
from viewer.context import headless_context
from viewer.passes.occluders import occluder_rows
from viewer.renderer import Renderer

DISTANCE = 4.0  # metres in front of the camera: the grid's plane
COUNTS = (1, 16, 64, 256)
COVERAGES = (0.01, 0.04, 0.16, 0.36)
COUNT_COVERAGE = 0.16  # the counts sweep's total share of the screen
INFLUENCE = 2.0  # influence distance in sphere radii


def grid_spheres(view: View, aspect: float, n: int, coverage: float) -> np.ndarray:
    """n spheres on a sqrt(n) x sqrt(n) grid in the plane DISTANCE ahead, their influence boxes
    (half-size INFLUENCE r) together about `coverage` of the screen -> (n, 4)."""
    fwd, right, up = _basis(view)
    half_h = DISTANCE * np.tan(np.radians(view.fov_y_deg) / 2)
    screen_area = (2 * half_h) * (2 * half_h * aspect)
    side = np.sqrt(coverage * screen_area / n)  # each box's face, seen head-on
    radius = side / (2 * INFLUENCE)
    k = int(np.ceil(np.sqrt(n)))
    pitch = min(2 * half_h / k, 2 * half_h * aspect / k)
    idx = np.arange(n)
    gx, gy = (idx % k - (k - 1) / 2) * pitch, (idx // k - (k - 1) / 2) * pitch
    # the boxes' near faces sit INFLUENCE r closer: keep the centres DISTANCE + that away
    centres = view.position + fwd * (DISTANCE + INFLUENCE * radius) + right[None] * gx[:, None] + up[None] * gy[:, None]
    return np.c_[centres, np.full(n, radius)]


def _basis(view: View) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    fwd = np.asarray(view.forward, np.float64) / np.linalg.norm(view.forward)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    return fwd, right, np.cross(right, fwd)


def covered_pixels(rows: np.ndarray, view_proj: np.ndarray, size: tuple[int, int]) -> float:
    """Sum over the occluders (row groups) of their influence boxes' projected area in pixels, as
    the occluder pass draws them (viewer/passes/occluders.py occluder_boxes); boxes reaching
    behind the camera count as the whole screen."""
    from scipy.spatial import ConvexHull

    from viewer.passes.occluders import occluder_boxes

    w, h = size
    total = 0.0
    unit = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], np.float64)
    for lo, hi in occluder_boxes(np.asarray(rows, np.float32))[1]:
        p = lo + unit * (hi - lo)
        clip = np.c_[p, np.ones(8)] @ view_proj.T
        if (clip[:, 3] <= 1e-6).any():
            total += w * h
            continue
        ndc = clip[:, :2] / clip[:, 3:]
        px = np.clip(np.c_[(ndc[:, 0] + 1) * w / 2, (ndc[:, 1] + 1) * h / 2], [0, 0], [w, h])
        total += ConvexHull(px).volume if np.ptp(px[:, 0]) > 0 and np.ptp(px[:, 1]) > 0 else 0.0
    return total


def _time(renderer: Renderer, timer, view: View, size, rows, frames: int, warmup: int) -> dict[str, float]:
    renderer.set_occluders(rows)
    return pass_medians(renderer, timer, view, size, frames, warmup)


def occluder_bench(scene: Scene, bake: Bake, counts=COUNTS, coverages=COVERAGES, size=DEFAULT_SIZE,
                   frames: int = 15, warmup: int = WARMUP_FRAMES, ctx=None, extra=None, scales=(1,)) -> dict:
    """-> {"clock", "size", "counts": [rows], "coverage": [rows], "extra": [rows]}; a row holds the
    occluder count, covered pixels and the median ms of every pass. The sweeps run with the
    occluder pass at 1/scales[0] resolution; extra: {label: rows} of other occluder sets (a
    character), timed at every scale in `scales`."""
    ctx = headless_context() if ctx is None else ctx
    timer = pass_timer(ctx)
    renderer = _renderer(ctx, scene, bake, scales[0])
    view = View.from_camera(scene.cameras[0])
    size = tuple(size)
    aspect = size[0] / size[1]
    out = {"clock": timer.clock, "size": list(size), "frames": frames, "counts": [], "coverage": [], "extra": []}
    t0 = time.perf_counter()
    try:
        vp = renderer.frame(view, size).view_proj
        base = _time(renderer, timer, view, size, np.zeros((0, 12), np.float32), frames, warmup)
        out["none"] = {"occluders": 0, "pixels": 0.0, "ms": base}
        for n in counts:
            s = grid_spheres(view, aspect, n, COUNT_COVERAGE)
            rows = occluder_rows(spheres=s, influence=INFLUENCE * s[:, 3], cone_rad=np.radians(10))
            out["counts"].append({"occluders": n, "pixels": covered_pixels(rows, vp, size),
                                  "ms": _time(renderer, timer, view, size, rows, frames, warmup)})
        for c in coverages:
            s = grid_spheres(view, aspect, 1, c)
            rows = occluder_rows(spheres=s, influence=INFLUENCE * s[:, 3], cone_rad=np.radians(10))
            out["coverage"].append({"occluders": 1, "share": c, "pixels": covered_pixels(rows, vp, size),
                                    "ms": _time(renderer, timer, view, size, rows, frames, warmup)})
        for scale in scales:
            if scale != renderer.targets.shadow_scale:
                renderer.release()
                renderer = _renderer(ctx, scene, bake, scale)
            for label, rows in (extra or {}).items():
                out["extra"].append({"label": f"{label}, 1/{scale} res.", "occluders": len(rows),
                                     "pixels": covered_pixels(rows, vp, size),
                                     "ms": _time(renderer, timer, view, size, rows, frames, warmup)})
    finally:
        renderer.release()
    out["seconds"] = time.perf_counter() - t0
    return out


def _renderer(ctx, scene: Scene, bake: Bake, scale: int) -> Renderer:
    from viewer.options import FrameOptions

    options = FrameOptions.for_scene(scene, deferred=True, characters=False)  # the shadows, not the geometry
    r = Renderer(ctx, scene, bake, options.with_shadows(scale=scale))
    r.set_props([])  # and the sphere and capsule occluders alone
    return r


def markdown(report: dict) -> str:
    w, h = report["size"]
    head = (f"| occluders | covered pixels (share of {w}x{h}) | occluders ms | gbuffer ms | lighting ms |\n"
            "|---|---|---|---|---|\n")

    def row(label, r):
        ms = r["ms"]
        return (f"| {label} | {r['pixels']:.0f} ({r['pixels'] / (w * h):.1%}) | {ms.get('occluders', 0):.2f} | "
                f"{ms.get('gbuffer', 0):.2f} | {ms.get('lighting', 0):.2f} |")

    lines = [f"clock: {report['clock']}; medians of {report['frames']} frames", "",
             "Same total coverage, more occluders:", "", head + row("0", report["none"])]
    lines += [row(str(r["occluders"]), r) for r in report["counts"]]
    lines += ["", "One occluder, growing coverage:", "", head.rstrip("\n")]
    lines += [row("1", r) for r in report["coverage"]]
    if report["extra"]:
        lines += ["", head.rstrip("\n")] + [row(f"{r['label']} ({r['occluders']})", r) for r in report["extra"]]
    return "\n".join(lines)


def scene_bench(scene, bake, size, frames: int, scales=(1, 2, 4)) -> dict:
    """occluder_bench with the two extra occluders `bench --occluders` adds, standing DISTANCE
    ahead of the scene's first camera on the ground below its line of sight: a 13-capsule walker
    (when the scene has occluders) and 16 spheres fitted to assets/characters/humanoid.glb."""

    from lab.spherefit import fit_spheres, load_mesh
    from viewer.camera import View
    from viewer.passes.occluders import occluder_rows

    extra = {}
    view = View.from_camera(scene.cameras[0])
    fwd = np.asarray(view.forward, np.float64) / np.linalg.norm(view.forward)
    here = np.asarray(view.position, np.float64) + DISTANCE * np.array([fwd[0], 0.0, fwd[2]]) / max(
        np.hypot(fwd[0], fwd[2]), 1e-9)
    here[1] = scene.bounds()[0][1]
    if scene.occluders:
        from baker.occluders import character_capsules

        caps = character_capsules(1.8, 0.25)
        caps[:, [0, 3]] += here[0]
        caps[:, [1, 4]] += here[1]
        caps[:, [2, 5]] += here[2]
        influence = scene.shadows.influence or 3.0 * caps[:, 6]
        extra["a 13-capsule walker"] = occluder_rows(capsules=caps, influence=influence,
                                                     cone_rad=np.radians(scene.shadows.cone_deg), group=0)
    humanoid = Path(__file__).resolve().parent.parent / "assets" / "characters" / "humanoid.glb"
    if humanoid.is_file():
        verts, faces, _ = load_mesh(humanoid)
        spheres = fit_spheres(verts, faces, 16)
        spheres[:, 0] += here[0] - verts[:, 0].mean()
        spheres[:, 1] += here[1] - verts[:, 1].min()
        spheres[:, 2] += here[2] - verts[:, 2].mean()
        influence = scene.shadows.influence or 3.0 * spheres[:, 3]
        extra["16 spheres fitted to the humanoid"] = occluder_rows(
            spheres, influence=influence, cone_rad=np.radians(scene.shadows.cone_deg), group=0)
    return occluder_bench(scene, bake, size=size, frames=frames, extra=extra, scales=scales)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study occluderbench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--frames", type=int, default=30, help="frames timed per configuration")
    p.add_argument("--size", type=args_.size, default=DEFAULT_SIZE)
    p.add_argument("--shadow-scale", type=int, default=None, choices=(1, 2, 4),
                   help="time the scene's character at this occluder-pass scale only (default: 1, 2 and 4)")
    p.add_argument("--props", action="store_true",
                   help="instead: the prop occluder pass per grid resolution against fitted sphere sets and a sphere "
                        "of the same coverage (at --camera, the middle placement of the props' paths)")
    p.add_argument("--camera", help="the camera of --props (default: the scene's first)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    args_.add_bake_args(p, out=False)
    return p


def command(args) -> int:
    import json

    scene, bake = args_.scene_and_bake(args, args.camera, props=args.props)
    if args.props:
        from lab import propstudy

        report = propstudy.prop_bench(scene, bake, args.camera, log=args_.log)
        print(json.dumps(report, sort_keys=True) if args.json else propstudy.bench_markdown(report))
        return 0
    report = scene_bench(scene, bake, size=args.size, frames=args.frames,
                         scales=(1, 2, 4) if args.shadow_scale is None else (args.shadow_scale,))
    print(json.dumps(report, indent=2) if args.json else markdown(report))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
