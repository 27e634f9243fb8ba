"""The shadows of dynamic occluders against path-traced truth: the region of a frame that an
occluder's shadow darkens, and our error there (`dirlight tune --occluders`; the shadow and prop
studies build on it: lab/shadowstudy.py, lab/propstudy.py).

For each pose (a time on the occluders' paths) the reference is rendered twice at the same seed:
with the occluders (viewer/reference.py `occluder_shapes`, or the placed prop meshes) and without.
The region "in and around the shadow" = pixels where the two references differ by more than
REGION_THRESHOLD of the plain one plus NOISE_SIGMAS times their median difference (on
REGION_BLOCK means, to see through the noise), dilated by REGION_DILATE pixels, minus the pixels
the occluders themselves cover (ray tests in numpy or embree) and COVER_MARGIN pixels around
them. The errors are taken over the region only: relative MAE of luminance and mean FLIP.
"""

from __future__ import annotations

import numpy as np

from baker.scene import PropOccluder, Scene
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


def render_ours(renderer, view: View, size: tuple[int, int], t: float, ssaa: int, shadows: bool = True,
                method: str = "exact", cone_deg: float | None = None) -> np.ndarray:
    """Our linear image of the scene at time t (occluders drawn; shadows on or off)."""
    from viewer.shot import render_view

    renderer.configure(renderer.options.with_shadows(enabled=shadows, method=method, cone_deg=cone_deg))
    return render_view(renderer, view, size, ssaa, t)


def prop_mask(view: View, size: tuple[int, int], placed: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    """(h, w) bool: pixel centres whose view ray hits a placed prop ([(PropMesh, rigid (4, 4))])."""
    from baker.tracer import Tracer

    w, h = size
    if not placed:
        return np.zeros((h, w), bool)
    tris = np.concatenate([m.placed(x).triangles for m, x in placed])
    d = pixel_rays(view, size).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(view.position, np.float64), d.shape)
    return (Tracer(tris.astype(np.float32)).intersect(o, d)["geomID"] >= 0).reshape(h, w)


def default_times(scene: Scene, count: int = 3) -> list[float]:
    """`count` times from one end of the (slowest) prop's path to the other."""
    spans = [float(np.linalg.norm(np.diff(o.path, axis=0), axis=1).sum() / o.speed)
             for o in scene.occluders if isinstance(o, PropOccluder) and o.speed > 0 and len(o.path) > 1]
    span = max(spans) if spans else 0.0
    return [round(float(t), 3) for t in np.linspace(0.0, span, count)]


class VolumeConfigs:
    """Prop shadow configurations to render a placement with: ("none", None) no shadow,
    ("volume", res) the props' occlusion volumes baked at grid resolution `res`, ("sun", res) the
    same volumes with the light cone around the sun instead of each pixel's dominant direction."""

    def __init__(self, scene: Scene, meshes: dict, resolutions, rays: int, log) -> None:
        from baker.props import bake_volume, prop_margin

        self.margins = {o: prop_margin(scene.occluders[o], scene, m.bounds()) for o, m in meshes.items()}
        self.volumes: dict[int, list] = {}
        self.bake_seconds: dict[int, float] = {}
        for res in resolutions:
            vols, secs = [], 0.0
            for owner, mesh in meshes.items():
                vol, st = bake_volume(mesh, self.margins[owner], res, rays, workers=2, owner=owner)
                vols.append(vol)
                secs += st["seconds"]
            self.volumes[res], self.bake_seconds[res] = vols, secs
            log(f"volume {res}: {'x'.join(map(str, vols[0].shape))} cells, {sum(v.nbytes for v in vols) / 1024:.0f} KiB, "
                f"baked in {secs:.2f} s")
        self.light = scene.shadows.light  # what every configuration but "sun" runs with

    def nbytes(self, kind: str, key) -> int:
        """Texture memory of one configuration."""
        return sum(v.nbytes for v in self.volumes[key]) if kind in ("volume", "sun") else 0

    def apply(self, renderer, kind: str, key, placements) -> None:
        """Set the renderer to one configuration."""
        renderer.configure(renderer.options.with_shadows(enabled=kind != "none",
                                                          light="sun" if kind == "sun" else self.light))
        renderer.set_prop_volumes(self.volumes[key] if kind in ("volume", "sun") else [])
        renderer.set_occluders(np.zeros((0, 12), np.float32))


def prop_region_rows(scene: Scene, bake, cam, times, configs, keys, spp: int, ssaa: int, variant,
                     cone_deg: float | None = None, log=print, on_image=None) -> tuple[list[dict], list[int]]:
    """Every placement (a time on the props' paths) x configuration (`keys` of `configs`) against
    the reference that holds the placed prop meshes -> (rows, region pixels per placement); a row:
    placement, time, kind, key, bytes, rel_mae, flip, pixels. The scene's characters are left out
    (the references hold none). on_image(placement, kind, key, ours, ref, region), if given, sees
    every image. variant: the shading variant (baker.variant.Variant) ours is drawn in."""
    from baker.props import prop_meshes
    from viewer.context import headless_context
    from viewer.options import FrameOptions
    from viewer.passes.props import scene_placements
    from viewer.reference import render_reference_timed
    from viewer.renderer import Renderer
    from viewer.shot import render_view

    view, size = View.from_camera(cam), tuple(scene.render_size)
    meshes = prop_meshes(scene)
    plain = render_reference_timed(scene, cam, size, spp, 0).image
    options = FrameOptions.for_scene(scene, variant, deferred=True, characters=False).with_shadows(scale=1)
    renderer = Renderer(headless_context(), scene, bake, options)
    rows, pixels = [], []
    try:
        for i, t in enumerate(times):
            placements = scene_placements(scene, t, cone_deg)
            placed = [(meshes[p.owner], p.matrix) for p in placements]
            ref = render_reference_timed(scene, cam, size, spp, 0, props=placed).image
            covered = prop_mask(view, size, placed)
            region = shadow_region(ref, plain, covered)
            pixels.append(int(region.sum()))
            log(f"placement {i}: t = {t:.2f} s, shadow region {region.sum()} px, prop covers {covered.sum()} px")
            renderer.set_props(placements)
            for kind, key in keys:
                configs.apply(renderer, kind, key, placements)
                ours = render_view(renderer, view, size, ssaa, t)
                rows.append({"placement": i, "time": t, "kind": kind, "key": key, "bytes": configs.nbytes(kind, key),
                             **region_metrics(ours, ref, region, scene.exposure)})
                if on_image is not None:
                    on_image(i, kind, key, ours, ref, region)
    finally:
        renderer.release()
    return rows, pixels
