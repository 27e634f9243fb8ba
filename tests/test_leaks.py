"""No light through walls: a closed dark box on a sunlit floor, a wall lit on one side, and a
room of one-sided quads lit through its window against a path-traced reference (tests/leakroom.py)."""

from __future__ import annotations

import numpy as np
from scenegen import box, write_scene

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.query import irradiance_at
from baker.scene import load_scene

SUN = "[sun]\ndirection = [0.5, 0.7, 0.3]\nirradiance = [3, 3, 3]\nangular_diameter_deg = 2.0\n"
CAMERA = '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'


def _bake(path):
    scene = load_scene(path)
    return scene, read_bake(bake(scene, resolve_config(scene, workers=2), log=lambda m: None))


def test_closed_box_on_a_sunlit_floor_stays_dark_inside(tmp_path):
    # a hollow box: 0.25 m thick shell (outer box facing out, inner box facing in), on a floor
    meshes = {
        "floor": box([0, -0.1, 0], [8, 0.2, 8], "floor", (0.6, 0.6, 0.6)),
        "shell_out": box([0, 1.0, 0], [2.0, 2.0, 2.0], "shell_out", (0.8, 0.8, 0.8)),
        "shell_in": box([0, 1.0, 0], [1.5, 1.5, 1.5], "shell_in", (0.8, 0.8, 0.8), inward=True),
    }
    toml = SUN + "[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 8\nsamples = 128\nbounces = 2\n" + CAMERA
    scene, b = _bake(write_scene(tmp_path / "box", meshes, toml))
    inner = [m.name for m in scene.meshes].index("shell_in")
    t = np.linspace(-0.7, 0.7, 9)
    u, v = (a.ravel() for a in np.meshgrid(t, t))
    # the inner floor (y = 0.25) and the inner side wall at x = -0.75, read through the lightmap
    e_floor = irradiance_at(scene, b, inner, np.stack([u, np.full_like(u, 0.25), v], 1), [0, 1, 0])
    e_wall = irradiance_at(scene, b, inner, np.stack([np.full_like(u, -0.75), u + 1.0, v], 1), [1, 0, 0])
    outside = irradiance_at(scene, b, [m.name for m in scene.meshes].index("floor"),
                            np.array([[3.0, 0.0, 3.0]]), [0, 1, 0])
    assert outside.min() > 1.0  # the floor outside is sunlit
    assert np.abs(e_floor).max() < 1e-3 * outside.min()
    assert np.abs(e_wall).max() < 1e-3 * outside.min()


def test_wall_lit_on_one_side_has_a_dark_side(tmp_path):
    # black floor, no sky, no bounces: anything on the far side of the wall is a leak
    meshes = {
        "floor": box([0, -0.1, 0], [8, 0.2, 8], "floor", (0.0, 0.0, 0.0)),
        "wall": box([0, 1.5, 0], [0.3, 3.0, 6.0], "wall", (0.8, 0.8, 0.8)),
    }
    toml = ("[sun]\ndirection = [1.0, 0.35, 0.0]\nirradiance = [3, 3, 3]\nangular_diameter_deg = 1.0\n"
            "[bake]\ntexel_density = 8\nsamples = 64\nbounces = 0\n" + CAMERA)
    scene, b = _bake(write_scene(tmp_path / "wall", meshes, toml))
    wall = [m.name for m in scene.meshes].index("wall")
    floor = [m.name for m in scene.meshes].index("floor")
    z = np.linspace(-2.5, 2.5, 11)
    lit = irradiance_at(scene, b, wall, np.stack([np.full_like(z, 0.15), np.full_like(z, 1.5), z], 1), [1, 0, 0])
    dark = irradiance_at(scene, b, wall, np.stack([np.full_like(z, -0.15), np.full_like(z, 1.5), z], 1), [-1, 0, 0])
    # floor right at the base of the dark side: within half a texel of the wall
    base = irradiance_at(scene, b, floor, np.stack([np.full_like(z, -0.15 - 0.06), np.zeros_like(z), z], 1), [0, 1, 0])
    # and no shadow leaking out: the floor at the lit base reads the full sun (texels whose centre
    # lies under the wall are rejected and filled from their lit neighbours, not averaged in dark)
    sun = np.array([1.0, 0.35, 0.0]) / np.linalg.norm([1.0, 0.35, 0.0])
    lit_base = irradiance_at(scene, b, floor, np.stack([np.full_like(z, 0.15 + 0.06), np.zeros_like(z), z], 1), [0, 1, 0])
    assert lit.min() > 2.0
    assert np.abs(dark).max() < 1e-3 * lit.min()
    assert np.abs(base).max() < 1e-3 * lit.min()
    assert np.abs(lit_base / (3.0 * sun[1]) - 1).max() < 0.02


def test_room_of_one_sided_quads_matches_the_path_traced_reference(tmp_path):
    """The room of tests/leakroom.py (floor running under the walls, walls past the corners, an
    overhanging ceiling, a window, sunlit ground outside), baked, against Mitsuba's irradiance at
    the same points, built from the same description. Without the leak handling (docs/leaks.md): mean
    +10.8%, worst 4x4 block +59%, worst corner square +196%, worst 2.5 cm edge strip +148%."""
    import leakroom

    regs = leakroom.regions()
    ref, rendered = leakroom.cached_reference(regs)
    scene = leakroom.baker_scene(samples=1024)
    folder = bake(scene, resolve_config(scene, workers=2), out=tmp_path / "leakroom.bake", log=lambda m: None)
    baked = leakroom.baked_irradiance(scene, folder, regs)
    c = leakroom.compare(baked, ref, regs)
    report = leakroom.summary(c)
    ok = (abs(c["mean_error"]) < 0.03 and abs(c["worst_block"][0]) < 0.03 and abs(c["worst_corner"][0]) < 0.05
          and abs(c["worst_edge"][0]) < 0.15)
    if not ok:
        report += f"\ndiff image: {leakroom.diff_image(baked, ref, regs, tmp_path / 'leakroom_error.png')}"
    print(report + ("\n(reference rendered and stored)" if rendered else ""))
    # the room's mean and every 1 m block (4 x 4 per surface: corners included) within 3%; the
    # 0.3 m squares in the corners within 5% and the 2.5 cm strips along every edge within 15%
    # (a fifth of a texel from the wall at 8 texels/m: what bilinear lookups of a steep falloff
    # can do; the leaks were +150% there)
    assert ok, report
