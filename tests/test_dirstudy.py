"""The directional study refits a bake in memory: at the bake's own settings it reproduces the
bake's maps, and the filter can only smooth the direction field."""

from __future__ import annotations

import numpy as np
from scenegen import box, quad, write_scene

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.scene import load_scene
from lab.dirstudy import refit

TOML = ("[sun]\ndirection = [0.4, 0.8, 0.3]\nirradiance = [3.0, 2.8, 2.5]\nangular_diameter_deg = 1.0\n"
        "[sky]\nradiance = [0.2, 0.25, 0.3]\n[bake]\ntexel_density = 6\nsamples = 32\nbounces = 1\n"
        "light_samples = 8\n" '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')


def test_refit_reproduces_the_bake_and_the_filter_smooths(tmp_path):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground"), "block": box([0, 0.5, 0], [1, 1, 1], "block")}
    scene = load_scene(write_scene(tmp_path / "s", meshes, TOML))
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    cfg = b.manifest["settings"]
    same, _ = refit(scene, b, cfg["direction_sigma"], cfg["fit"])
    v = b.valid
    for name in ("ambient", "directional"):
        scale = np.abs(b.maps[name][v]).max()
        assert np.abs(same.maps[name][v] - b.maps[name][v]).max() < 2e-3 * scale  # the bake's SH is half floats
    d0, d1 = (m / np.linalg.norm(m, axis=1, keepdims=True) for m in (same.maps["direction"][v], b.maps["direction"][v]))
    # 0.2 degrees of refit noise, + the stored direction's 8 bits a component (asin(sqrt(3) / 255))
    assert np.degrees(np.arccos(np.clip(np.sum(d0 * d1, -1), -1, 1))).max() < 0.2 + np.degrees(np.arcsin(np.sqrt(3) / 255))
    _, off = refit(scene, b, 0.0, cfg["fit"])
    _, wide = refit(scene, b, 3.0, cfg["fit"])
    assert wide["direction_step"]["mean"] < off["direction_step"]["mean"]
    assert off["direction_step"] == off["direction_step_unfiltered"]
    assert wide["hemisphere_rms"] >= off["hemisphere_rms"] - 1e-4  # the filtered direction fits the SH worse
