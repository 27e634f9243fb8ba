"""Seam stitching inside the bake: on by default, measured in the manifest, off with stitch=False."""

from __future__ import annotations

import numpy as np
from scenegen import quad, sphere, write_scene

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.scene import load_scene

TOML = ("[sun]\ndirection = [0.4, 0.8, 0.3]\nirradiance = [3.0, 2.8, 2.5]\nangular_diameter_deg = 2.0\n"
        "[sky]\nradiance = [0.2, 0.25, 0.3]\n[bake]\ntexel_density = 12\nsamples = 32\nbounces = 1\n"
        "light_samples = 8\n" '[[camera]]\nname = "a"\nposition = [0, 2, 4]\ntarget = [0, 0.5, 0]\n')


def test_a_smooth_sphere_gets_its_seams_stitched(tmp_path):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground"), "ball": sphere([0, 0.6, 0], 0.5, "ball")}
    scene = load_scene(write_scene(tmp_path / "s", meshes, TOML))
    on = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    st = on.manifest["stats"]["seams"]
    assert st["enabled"] and st["seam_edges"] - st["creases"] > 10
    for name in ("ambient", "directional", "irradiance", "sh_l00"):
        m = st[name]
        assert m["points"] > 0 and m["mean_after"] < m["mean_before"] / 20, (name, m)
    off = read_bake(bake(scene, resolve_config(scene, workers=1, stitch=False), out=tmp_path / "off.bake",
                         log=lambda m: None))
    assert off.manifest["stats"]["seams"] == {"enabled": False}
    # texels away from seams (outside every stitch footprint) change by < 1% of the map's mean; the SH
    # is stitched before the direction filter and the fit, so they may move a little, never much
    from baker import seams
    from baker.geometry import flatten

    system, _ = seams.prepare(flatten(scene, on.atlas), on.size)
    away = on.valid.ravel().copy()
    away[system.texels] = False
    for name in ("ambient", "directional", "irradiance"):
        a, b = on.maps[name].reshape(-1, 3)[away], off.maps[name].reshape(-1, 3)[away]
        scale = np.abs(b).mean()
        assert np.abs(a - b).mean() < 0.01 * scale, name
        assert np.abs(a - b).max() < 0.25 * scale, name


def test_the_seam_view_paints_stitched_seams_green(tmp_path, ctx):
    from viewer.passes.seams import seam_lines
    from viewer.renderer import Renderer
    from viewer.shot import render_linear, shot_options

    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground"), "ball": sphere([0, 0.6, 0], 0.5, "ball")}
    scene = load_scene(write_scene(tmp_path / "s", meshes, TOML))
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    lines = seam_lines(scene, b)
    assert len(lines) > 0 and (lines[:, 3] == 0).any()  # some stitched (not crease) seams
    cam = scene.camera("a")
    plain = render_linear(scene, b, cam, size=(96, 72), ssaa=1, ctx=ctx)
    painted = render_linear(scene, b, cam, size=(96, 72), ssaa=1, ctx=ctx, options=shot_options(scene, seams=True))
    changed = np.abs(painted - plain).max(-1) > 1e-3
    assert 0 < changed.sum() < 0.2 * changed.size
    green = changed & (painted[..., 1] > 4 * painted[..., 0] + 1.0)
    assert green.any()
    r = Renderer(ctx, scene, b)
    try:
        r.update(seams=True)
        assert r.options.seams and list(r.graph().names)[:2] == ["lightmap", "seams"]
        r.update(seams=False)
        assert not r.options.seams and "seams" not in r.graph().names
    finally:
        r.release()
