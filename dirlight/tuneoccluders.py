"""`dirlight tune --occluders`: the dynamic occluders' knobs, after the bake's (dirlight/tune.py).

Each is judged where it matters, in the shadow region of posed frames against Mitsuba renders that
contain the occluders (viewer/shadowregion.py's region: the pixels the occluders darken, less
their own), on the chosen bake in the chosen mode:
- per character, its level of detail (`spheres` in CHARACTER_LODS primitives), against the
  reference of the finest (13: the capsule walker itself);
- the occluder passes' resolution (`[shadows] scale` 1, 2 or 4: 1/scale of the frame per axis);
- per prop, its occlusion-grid resolution (`[bake] prop_resolution`).

The region's absolute error is set by the method (the talk's cone around the dominant direction
is not the true visibility: 0.17 rel. MAE for the courtyard's table at any grid), not by the knob;
so a knob's value meets the budget when its region error exceeds the finest value's by at most the
budget (`within`), and the cheapest such value is chosen (fewest primitives, coarsest pass,
smallest grid). Not tuned here: the influence distance and the probe spacing (a probe grid is part
of the bake; docs/tune.md says why).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from baker.scene import CHARACTER_LODS, SHADOW_SCALES, CharacterOccluder, PropOccluder, Scene

REGION_METRIC = {"flip": "flip", "rel_mae": "rel_mae", "rel_mae_block4": "rel_mae"}  # budget -> region metric
POSES = 3
SPP = 1024  # the studies' reference spp (their renders are cached and shared)
SSAA = 4  # as the studies


def nearest_camera(scene: Scene, points: np.ndarray):
    """The scene camera closest to the mean of `points` (k, 3)."""
    c = np.asarray(points, np.float64).reshape(-1, 3).mean(0)
    return min(scene.cameras, key=lambda cam: float(np.linalg.norm(np.asarray(cam.position) - c)))


def within(err: dict, best: dict, budgets) -> bool:
    """err exceeds best by at most each budget, in the budget's region metric."""
    return all(err[REGION_METRIC[b.metric]] - best[REGION_METRIC[b.metric]] <= b.value for b in budgets)


def characters(scene: Scene, bake, variant, budgets, spp: int = SPP, ssaa: int = SSAA, log=print) -> dict | None:
    """Character level of detail, then the occluder passes' scale at it (module docstring), drawn
    in `variant` (baker.variant.Variant)."""
    from viewer.camera import View
    from viewer.context import headless_context
    from viewer.options import FrameOptions
    from viewer.passes.occluders import scene_rows
    from viewer.reference import render_reference_timed
    from viewer.renderer import Renderer
    from viewer.shadowregion import capsule_mask, choose_poses, region_metrics, render_ours, shadow_region

    chars = [i for i, o in enumerate(scene.occluders) if isinstance(o, CharacterOccluder)]
    if not chars:
        return None
    finest = replace(scene, occluders=[replace(o, spheres=CHARACTER_LODS[-1]) if i in chars else o
                                       for i, o in enumerate(scene.occluders)])
    cam = nearest_camera(scene, np.concatenate([scene.occluders[i].path for i in chars]))
    view, size = View.from_camera(cam), tuple(scene.render_size)
    times = choose_poses(finest, view, POSES)
    plain = render_reference_timed(scene, cam, size, spp, 0).image
    refs = []
    for t in times:
        rows = scene_rows(finest, t)
        ref = render_reference_timed(finest, cam, size, spp, 0, occluders=rows).image
        region = shadow_region(ref, plain, capsule_mask(view, size, rows))
        if region.any():  # a pose whose shadow the camera does not see judges nothing
            refs.append((t, ref, region))
        else:
            log(f"tune: characters at t = {t:.2f} s: no shadow region in view of {cam.name}; pose left out")
    if not refs:
        return {"camera": cam.name, "skipped": f"no pose shows a character's shadow to camera {cam.name}"}
    results = {}
    for lod in CHARACTER_LODS:
        s = replace(scene, occluders=[replace(o, spheres=lod) if i in chars else o
                                      for i, o in enumerate(scene.occluders)])
        for scale in SHADOW_SCALES:
            r = Renderer(headless_context(), s, bake, FrameOptions.for_scene(s, variant, deferred=True).with_shadows(scale=scale))
            r.set_props([])  # the characters alone, as the references hold them
            try:
                ms = [region_metrics(render_ours(r, view, size, t, ssaa, True, scene.shadows.method,
                                                 scene.shadows.cone_deg), ref, reg, scene.exposure)
                      for t, ref, reg in refs]
            finally:
                r.release()
            results[(lod, scale)] = {k: float(np.mean([m[k] for m in ms])) for k in ("rel_mae", "flip")}
            log(f"tune: characters at {lod} primitives, occluder passes at 1/{scale}: region rel. MAE "
                f"{results[(lod, scale)]['rel_mae']:.4f}, FLIP {results[(lod, scale)]['flip']:.4f}")
    best = results[(CHARACTER_LODS[-1], 1)]
    lod = min(k for k in CHARACTER_LODS if within(results[(k, 1)], best, budgets))
    scale = max(s for s in SHADOW_SCALES if within(results[(lod, s)], results[(lod, 1)], budgets)
                and within(results[(lod, s)], best, budgets))
    return {"camera": cam.name, "poses": [t for t, _, _ in refs], "pixels": [int(reg.sum()) for _, _, reg in refs],
            "rows": [{"spheres": k, "scale": sc, **v} for (k, sc), v in results.items()],
            "chosen": {"spheres": lod, "scale": scale}, "characters": chars,
            "default": {"spheres": [scene.occluders[i].spheres for i in chars], "scale": scene.shadows.scale}}


RESOLUTIONS = (4, 8, 16, 32, 48)  # prop grid resolutions tried
PROP_RAYS = 256  # rays per grid cell of the volumes tried (the bake's default)


def props(scene: Scene, bake, variant, budgets, spp: int = SPP, ssaa: int = SSAA, log=print) -> dict | None:
    """The smallest prop-grid resolution within the budget of the finest (module docstring)."""
    from baker.props import prop_meshes
    from viewer.shadowregion import VolumeConfigs, default_times, prop_region_rows

    owners = [i for i, o in enumerate(scene.occluders) if isinstance(o, PropOccluder)]
    if not owners:
        return None
    cam = nearest_camera(scene, np.concatenate([scene.occluders[i].path for i in owners]))
    times = default_times(scene)
    configs = VolumeConfigs(scene, prop_meshes(scene), RESOLUTIONS, PROP_RAYS, log)
    rows, pixels = prop_region_rows(scene, bake, cam, times, configs, [("volume", r) for r in RESOLUTIONS],
                                    spp, ssaa, variant, log=log)
    seen = [i for i, n in enumerate(pixels) if n > 0]  # placements whose shadow is in view
    if not seen:
        return {"camera": cam.name, "skipped": f"no placement shows a prop's shadow to camera {cam.name}"}
    summ = [{"key": k, "bytes": sel[0]["bytes"],
             **{m: float(np.mean([r[m] for r in sel])) for m in ("rel_mae", "flip")}}
            for k in RESOLUTIONS
            for sel in [[r for r in rows if r["key"] == k and r["placement"] in seen]]]
    best = max(summ, key=lambda s: s["key"])
    pick = min(s["key"] for s in summ if within(s, best, budgets))
    return {"camera": cam.name, "times": [times[i] for i in seen],
            "rows": [{"resolution": s["key"], "rel_mae": s["rel_mae"], "flip": s["flip"], "bytes": s["bytes"]}
                     for s in summ],
            "chosen": {"prop_resolution": pick},
            "default": {"prop_resolution": scene.bake.prop_resolution}}


def tune_occluders(scene: Scene, bake, variant, budgets, spp: int = SPP, ssaa: int = SSAA, log=print) -> dict:
    """Both phases, in `variant` -> {"characters": ... | None, "props": ... | None}."""
    return {"characters": characters(scene, bake, variant, budgets, spp, ssaa, log),
            "props": props(scene, bake, variant, budgets, spp, ssaa, log)}
