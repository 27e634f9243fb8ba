"""`dirlight shadowstudy SCENE`: our character shadows against Mitsuba renders that contain the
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

import numpy as np

from baker.scene import Camera, Scene
from viewer.camera import View, pixel_rays

REGION_THRESHOLD = 0.03  # relative darkening of REGION_BLOCK means that counts as shadow ...
REGION_BLOCK = 6  # pixels: the block means the darkening is judged on
NOISE_SIGMAS = 4.0  # ... plus this many times the references' own median |difference|
REGION_DILATE = 6  # pixels around it
COVER_MARGIN = 3  # pixels around the occluders themselves left out (their edges, not their shadow)
POSE_CANDIDATES = 48  # times tried over one walk loop when choosing poses


def capsule_mask(view: View, size: tuple[int, int], rows: np.ndarray) -> np.ndarray:
    """(h, w) bool: pixel centres whose view ray hits any capsule (rows a, r, b; row 0 = top)."""
    w, h = size
    d = pixel_rays(view, size).reshape(-1, 3)
    o = np.asarray(view.position, np.float64)
    hit = np.zeros(len(d), bool)
    for row in np.asarray(rows, np.float64):
        a, r, b = row[0:3], row[3], row[4:7]
        hit |= _ray_capsule(o, d, a, b, r)
    return hit.reshape(h, w)


def _ray_capsule(o: np.ndarray, d: np.ndarray, a: np.ndarray, b: np.ndarray, r: float) -> np.ndarray:
    """Rays o + t d (d (n, 3) unit, t > 0) against the capsule a-b of radius r -> (n,) bool: the
    closest approach of each ray to the segment is within r (sampled along the segment)."""
    hit = np.zeros(len(d), bool)
    for s in np.linspace(0.0, 1.0, 17):
        c = a + s * (b - a)
        t = np.maximum(d @ (c - o), 0.0)
        hit |= np.linalg.norm(o + t[:, None] * d - c, axis=1) <= r
    return hit


def choose_poses(scene: Scene, view: View, count: int = 3) -> list[float]:
    """`count` times, spread over the first walk loop, when the most of the occluders and of their
    sun shadows (each primitive's centre projected along the sun onto y = 0) is in view."""
    from baker.occluders import frame_occluders
    from viewer.camera import perspective

    w, h = scene.render_size
    vp = perspective(view.fov_y_deg, w / h, 0.05, 1000.0) @ view.view_matrix()
    sun = None if scene.sun is None else np.asarray(scene.sun.direction, np.float64)
    period = _loop_period(scene)
    times = np.linspace(0.0, period, POSE_CANDIDATES, endpoint=False)
    score = []
    for t in times:
        occ = frame_occluders(scene, float(t))
        pts = np.concatenate([occ.spheres[:, :3], occ.capsules[:, 0:3], occ.capsules[:, 3:6]])
        if sun is not None and sun[1] > 0.05:
            pts = np.concatenate([pts, pts - sun * (pts[:, 1:2] / sun[1])])
        clip = np.c_[pts, np.ones(len(pts))] @ vp.T
        ok = clip[:, 3] > 0
        ndc = clip[ok, :2] / clip[ok, 3:]
        score.append(np.mean(np.all(np.abs(ndc) < 0.85, axis=1)) * ok.mean() if ok.any() else 0.0)
    score = np.asarray(score)
    chosen: list[float] = []
    for k in np.argsort(-score, kind="stable"):
        if all(min(abs(times[k] - c), period - abs(times[k] - c)) > period / (2 * count) for c in chosen):
            chosen.append(float(times[k]))
        if len(chosen) == count:
            break
    return sorted(chosen)


def _loop_period(scene: Scene) -> float:
    """Seconds for the slowest moving occluder (the props left out: this study has none) to walk its
    path there and back (10 s if none moves)."""
    from baker.scene import PropOccluder

    periods = []
    for o in scene.occluders:
        if isinstance(o, PropOccluder):
            continue
        path = np.asarray(o.path, np.float64).reshape(-1, 3)
        if len(path) > 1 and o.speed > 0:
            periods.append(2 * np.linalg.norm(np.diff(path, axis=0), axis=1).sum() / o.speed)
    return max(periods) if periods else 10.0


def shadow_region(ref_occ: np.ndarray, ref_plain: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """(h, w) bool: in and around the occluders' shadow (see the module docstring)."""
    from scipy.ndimage import binary_dilation, uniform_filter

    from viewer.metrics import luminance

    yo, yp = uniform_filter(luminance(ref_occ), REGION_BLOCK), uniform_filter(luminance(ref_plain), REGION_BLOCK)
    rel = (yp - yo) / np.maximum(yp, 1e-6)
    # the two renders' own noise: most of the image is not shadowed, so the median |difference|
    # measures it; a shadow must stand NOISE_SIGMAS of it above the threshold
    noise = float(np.median(np.abs(rel)))
    dark = rel > REGION_THRESHOLD + NOISE_SIGMAS * noise
    region = binary_dilation(dark & ~covered, iterations=REGION_DILATE)
    return region & ~binary_dilation(covered, iterations=COVER_MARGIN)


def region_metrics(ours: np.ndarray, ref: np.ndarray, region: np.ndarray, exposure: float) -> dict:
    """Relative MAE of luminance and mean FLIP over the region's pixels."""
    from viewer.metrics import default_tonemap, flip_with_map, luminance

    tm = default_tonemap(exposure)
    _, fmap = flip_with_map(tm(ours), tm(ref))
    yo, yr = luminance(ours), luminance(ref)
    return {"rel_mae": float(np.abs(yo - yr)[region].sum() / max(yr[region].sum(), 1e-30)),
            "flip": float(fmap[region].mean()), "pixels": int(region.sum())}


CONES_DEG = (2.0, 5.0, 10.0, 15.0, 20.0, 30.0)


def render_ours(renderer, view: View, size: tuple[int, int], t: float, ssaa: int, shadows: bool = True,
                method: str = "exact", cone_deg: float | None = None) -> np.ndarray:
    """Our linear image of the scene at time t (occluders drawn; shadows on or off)."""
    from viewer.shot import render_view

    renderer.set_shadows(shadows)
    renderer.set_method(method)
    renderer.cone_deg = cone_deg
    return render_view(renderer, view, size, ssaa, t)


def study(scene: Scene, bake, camera=None, poses: int = 3, cones=CONES_DEG, spp: int = 1024,
          ssaa: int = 4, log=print, outdir=None, shadow_scale: int = 1, light: str | None = None,
          mode: str | None = None) -> dict:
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
    ctx = headless_context()
    from viewer.shading import default_variant, split_variant

    mode = mode or default_variant(scene, bake)
    try:
        renderer = Renderer(ctx, scene, bake, shadows=True, shadow_scale=shadow_scale, mode=split_variant(mode)[0],
                            sun_layer=split_variant(mode)[1])
    except ValueError as e:  # ad+sun without a sun layer
        from baker.errors import DirlightError

        raise DirlightError(str(e)) from None
    renderer.set_props([])  # the characters alone: the references hold no props (dirlight propstudy has them)
    renderer.set_light(light or scene.shadows.light)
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
            "shadow_scale": shadow_scale, "light": renderer.light, "mode": mode,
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
