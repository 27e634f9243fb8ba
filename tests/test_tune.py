"""`dirlight tune` (docs/tune.md): the search's stability cases on a tiny scene, the reference's
halves, the per-mesh texel scale it writes, the mesh attribution and the scene.toml patch.

The tiny scene: a 4 m ground quad and a 1 m box under a uniform sky, one camera, 48 x 36 pixels;
references of 16 spp pieces; ladders of two values per knob, so a whole tune is a handful of
bakes of a few hundred texels."""

from __future__ import annotations

import json

import numpy as np
import pytest

from baker.errors import DirlightError
from baker.scene import load_scene
from baker.variant import Base, Variant
from dirlight import tune
from tests.scenegen import box, quad, write_scene

TOML = """
[sky]
radiance = [0.4, 0.45, 0.5]

[bake]
texel_density = 4.0
samples = 16
bounces = 1

[render]
size = [48, 36]

[[camera]]
name = "view"
position = [0.0, 2.5, 3.5]
target = [0.0, 0.0, 0.0]
fov_y_deg = 55.0
"""
LADDERS = tune.Ladders(density=(0.5, 1.0), samples=(8, 16), bounces=(0, 1))


@pytest.fixture(scope="module")
def scene_path(tmp_path_factory):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground", color=(0.6, 0.6, 0.6)),
              "block": box([0, 0.5, 0], [1, 1, 1], "block", color=(0.7, 0.3, 0.2))}
    return write_scene(tmp_path_factory.mktemp("tune") / "tiny", meshes, TOML)


def _tuner(scene_path, folder, budgets, **kw):
    scene = load_scene(scene_path)
    return tune.Tuner(scene, budgets, folder=folder, piece_spp=16, max_pieces=kw.pop("max_pieces", 1), ssaa=2, search_ssaa=1,
                      bench_frames=1, bench_size=(64, 36), workers=1, ladders=LADDERS, log=lambda m: None,
                      weights=kw.pop("weights", (0.0, 1.0, 0.0)),  # bytes alone: a cost without timing noise
                      sweep=kw.pop("sweep", False), **kw)


def test_a_budget_met_by_the_cheapest_point_is_taken_without_climbing(scene_path, tmp_path):
    t = _tuner(scene_path, tmp_path / "t", [tune.Budget("flip", 0.99)])
    r = t.run()
    assert r["met"] and r["measured"]["met"]
    phases = [s["phase"] for s in r["trace"]]
    assert phases[0] == "start" and not any(ph == "ascend" for ph in phases)
    assert set(phases[1:]) <= {"prune", "judge at ssaa 2"} and phases[-1] == "judge at ssaa 2"
    p = r["point"]
    assert (p["density"], p["samples"], p["bounces"]) == (0.5, 8, 0)  # every ladder at its cheap end
    assert r["chosen"]["mode"] == "flat"  # the cheapest mode, and every mode passes a budget of 0.99
    assert r["cost"]["bytes"] < r["default_cost"]["bytes"]


@pytest.fixture(scope="module")
def unmet(scene_path, tmp_path_factory):
    """A whole tune for a budget nothing meets: the search goes until no step helps."""
    return _tuner(scene_path, tmp_path_factory.mktemp("unmet") / "t", [tune.Budget("flip", 1e-4)]).run()


def test_the_sweeps_measure_each_knob_through_the_choice(scene_path, tmp_path):
    from dataclasses import replace

    r = _tuner(scene_path, tmp_path / "t", [tune.Budget("flip", 0.99)], sweep=True).run()
    p = tune.point_from(r["point"])
    measured = {tune.point_from(e["point"]) for e in r["evaluations"]}
    for knob, other in (("density", 1.0), ("samples", 16), ("bounces", 1)):
        assert replace(p, **{knob: other}) in measured


def test_a_budget_no_configuration_meets_says_so_and_returns_the_best_found(unmet):
    r = unmet
    assert not r["met"]
    assert r["stopped"]  # why it stopped: no step lowers the error, or the ladders ran out
    best = min(r["evaluations"], key=lambda row: min(m["excess"] for m in row["modes"].values()))
    assert r["point"] == best["point"]
    assert r["chosen"]["mode"] == min(best["modes"], key=lambda m: best["modes"][m]["excess"])


def test_an_unmet_budget_exits_1_and_still_writes_the_report(scene_path, tmp_path, capsys, monkeypatch):
    from dirlight import cli

    monkeypatch.setattr(tune, "Ladders", _FixedLadders)
    rc = cli.main(["tune", str(scene_path), "--flip", "0.0001", "--ref-spp", "16", "--max-ref-spp", "16", "--ssaa", "2",
                   "--search-ssaa", "1", "--bench-frames", "1", "--bench-size", "64x36", "--workers", "1",
                   "--max-bakes", "2", "--outdir", str(tmp_path / "out"), "--json", str(tmp_path / "t.json")])
    assert rc == 1
    err = capsys.readouterr().err
    assert "not met" in err and "--max-bakes 2" in (tmp_path / "out" / "tune.md").read_text()
    loaded = json.loads((tmp_path / "out" / "../t.json").read_text())
    assert loaded["met"] is False and loaded["stopped"] == "--max-bakes 2 reached"
    for name in ("tune.md", "tune_pareto.png", "tune_knobs.png", "patch.toml"):
        assert (tmp_path / "out" / name).is_file()


class _FixedLadders(tune.Ladders):
    @staticmethod
    def of(scene):
        return LADDERS


def test_a_scene_without_cameras_is_one_clear_error(tmp_path, capsys):
    from dirlight import cli

    path = write_scene(tmp_path / "nocam", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")},
                       "[sky]\nradiance = [0.5, 0.5, 0.5]\n")
    assert cli.main(["tune", str(path), "--flip", "0.05"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "camera" in err[0]
    with pytest.raises(DirlightError, match="camera"):
        tune.Tuner(load_scene(path), [tune.Budget("flip", 0.05)], folder=tmp_path / "t")


@pytest.mark.parametrize("argv, text", [
    (["--mae4", "0.02"], "needs a budget"),
    (["--flip", "0"], "budget must be in"),
    (["--flip", "0.05", "--max-ref-spp", "8"], "--max-ref-spp"),
    (["--flip", "0.05", "--modes", "ad-unfiltered"], "ad-unfiltered is a study's base"),
])
def test_bad_tune_flags_are_one_error_line(scene_path, capsys, argv, text):
    from dirlight import cli

    assert cli.main(["tune", str(scene_path), *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and text in err[0]


def test_an_interrupted_tune_resumes_from_its_cached_bakes(scene_path, tmp_path, monkeypatch, unmet):
    budget = [tune.Budget("flip", 1e-4)]  # never met: the search visits every point it can
    real = tune.Tuner.bake_point
    calls = []

    def interrupted(self, p, **kw):
        if len(calls) == 3:
            raise KeyboardInterrupt
        calls.append(p)
        return real(self, p, **kw)

    monkeypatch.setattr(tune.Tuner, "bake_point", interrupted)
    with pytest.raises(KeyboardInterrupt):
        _tuner(scene_path, tmp_path / "t", budget).run()
    monkeypatch.setattr(tune.Tuner, "bake_point", real)
    r = _tuner(scene_path, tmp_path / "t", budget).run()
    assert r["bakes"]["reused"] == 3  # the three finished before the interrupt were not baked again
    assert unmet["bakes"]["reused"] == 0  # the same tune, uninterrupted, in a folder of its own
    assert r["point"] == unmet["point"] and r["chosen"] == unmet["chosen"]
    assert r["bakes"]["made"] == unmet["bakes"]["made"] - 3


def test_the_reference_adds_pieces_until_its_halves_resolve_the_budget(monkeypatch, scene_path):
    """Pieces are truth + noise of sd 1 / sqrt(spp): the halves differ by ~ sqrt(2 / (k spp)); the
    loop must stop at the first k where that is below a third of the budget, or at max_pieces."""
    from viewer import reference
    from viewer.reference import ReferenceResult

    rng = np.random.default_rng(1)
    truth = np.full((36, 48, 3), 0.5, np.float32)
    seeds = []

    def fake(scene, camera, spp, seed, **kw):
        seeds.append(seed)
        return ReferenceResult((truth + rng.normal(0, 1 / np.sqrt(spp), truth.shape)).astype(np.float32), 1.0, False, None)

    monkeypatch.setattr(reference, "render_reference_timed", fake)
    scene = load_scene(scene_path)
    cam = scene.cameras[0]
    # rel. MAE of halves of k pieces: E|Y_a - Y_b| / Y, Y the Rec. 709 luminance of three independent channels
    sd_y = float(np.sqrt(np.sum(np.square([0.2126, 0.7152, 0.0722]))))
    budget = tune.Budget("rel_mae", 0.6)
    r = tune.render_reference(scene, cam, [budget], piece_spp=16, max_pieces=64, log=lambda m: None)
    expect = [k for k in range(1, 65)
              if np.sqrt(2 / np.pi) * np.sqrt(2 / (k * 16)) * sd_y / 0.5 < budget.value / 3][0]
    assert abs(len(seeds) // 2 - expect) <= 1  # the closed form, within one piece of noise
    assert sorted(seeds) == list(range(len(seeds)))  # seeds 0, 1, 2, ...: even one half, odd the other
    assert r.resolved["rel_mae"] and r.spp == len(seeds) * 16
    seeds.clear()
    capped = tune.render_reference(scene, cam, [tune.Budget("rel_mae", 0.01)], piece_spp=16, max_pieces=2,
                                   log=lambda m: None)
    assert len(seeds) == 4 and not capped.resolved["rel_mae"]


def test_mesh_ids_see_the_box_in_the_middle_and_the_ground_around_it(scene_path):
    scene = load_scene(scene_path)
    ids = tune.mesh_ids(scene, scene.cameras[0], (48, 36))
    names = [tune.mesh_key(m.name) for m in scene.meshes]
    assert names[ids[18, 24]] == "block"  # the camera looks at the box's foot: the centre pixel is the box
    assert names[ids[30, 4]] == "ground"  # low on the left: the ground in front of the box
    assert ids[0, 0] == -1  # the top-left corner looks past the 4 m ground, at the sky
    # the bottom row's centre ray leaves the eye 35.5 + 27.5 degrees below the horizon: it meets
    # y = 0 at z = 3.5 - 2.5 / tan(63 deg) = 2.23, past the ground's near edge at z = 2
    assert ids[35, 24] == -1


def test_a_mesh_texel_scale_of_2_gives_that_mesh_4x_its_texels(scene_path, tmp_path):
    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake

    scene = load_scene(scene_path)

    def ground_texels(scale):
        cfg = resolve_config(scene, samples=4, bounces=0, workers=1, texel_scale={"ground": scale})
        b = read_bake(bake(scene, cfg, out=tmp_path / f"s{scale}.bake", log=lambda m: None))
        return b.manifest["stats"]["texels"], b
    n1, _ = ground_texels(1.0)
    n2, _ = ground_texels(2.0)
    # ground 4 x 4 m at 4 texels/m: 256 texels, x4 at scale 2 (768 more); the box's 6 m^2 stay ~96
    assert 0.85 * 768 < n2 - n1 < 1.15 * 768
    with pytest.raises(DirlightError, match="texel scale"):
        resolve_config(scene, texel_scale={"ground": 100.0})


def test_mesh_tables_in_scene_toml_are_checked(scene_path, tmp_path):
    text = scene_path.read_text()
    for extra, msg in (('[[mesh]]\nname = "nope"\ntexel_scale = 2.0\n', "no mesh named"),
                       ('[[mesh]]\nname = "ground"\ntexel_scale = 0.0\n', "texel_scale"),
                       ('[[mesh]]\ntexel_scale = 2.0\n', "needs name"),
                       ('[render]\nmode = "sharp"\n', "render.mode")):
        p = scene_path.with_name("bad.toml")
        body = text.replace("[render]\nsize = [48, 36]\n", "") if "render" in extra else text
        p.write_text(body + "\n" + extra)
        with pytest.raises(DirlightError, match=msg):
            load_scene(p)


def test_the_patch_replaces_keys_in_place_adds_what_is_missing_and_loads(scene_path, tmp_path):
    folder = scene_path.parent
    original = "# my scene\n" + scene_path.read_text().replace("bounces = 1", "bounces = 1  # a comment") + \
        '\n[[mesh]]\nname = "block"\ntexel_scale = 4.0\n'
    chosen = {"texel_density": 2.5, "samples": 8, "bounces": 0, "render_mode": "flat", "sun_layer": False,
              "texel_scale": {"ground": 0.5}}
    text = tune.apply_patch(original, chosen, has_sun=False)
    assert text.startswith("# my scene\n") and "radiance = [0.4, 0.45, 0.5]" in text
    path = folder / "patched.toml"
    path.write_text(text)
    s = load_scene(path)
    assert (s.bake.texel_density, s.bake.samples, s.bake.bounces, s.render_mode) == (2.5, 8, 0, Base.FLAT)
    assert s.bake.texel_scale == (("ground", 0.5),)  # the old [[mesh]] table is replaced, not kept
    assert s.render_size == (48, 36) and s.cameras[0].name == "view"


def test_write_patch_keeps_a_backup_and_refuses_a_patch_that_does_not_load(scene_path, tmp_path):
    import shutil

    folder = tmp_path / "copy"
    shutil.copytree(scene_path.parent, folder, ignore=shutil.ignore_patterns("*.reference", "*.bake", "*.tune"))
    scene = load_scene(folder / "scene.toml")
    before = (folder / "scene.toml").read_text()
    chosen = {"texel_density": 2.0, "samples": 8, "bounces": 0, "render_mode": "ad", "sun_layer": False,
              "texel_scale": {}}
    backup = tune.write_patch(scene, chosen)
    assert backup.read_text() == before
    assert load_scene(folder / "scene.toml").bake.texel_density == 2.0
    with pytest.raises(DirlightError, match="does not load"):
        tune.write_patch(scene, {**chosen, "texel_scale": {"no such mesh": 2.0}})
    assert load_scene(folder / "scene.toml").bake.texel_density == 2.0  # unchanged by the refused patch


OCC_TOML = """
[sun]
direction = [0.3, 0.8, 0.4]
irradiance = [3.0, 3.0, 3.0]
angular_diameter_deg = 2.0

[sky]
radiance = [0.3, 0.3, 0.35]

[bake]
texel_density = 3.0
samples = 16
bounces = 1

[render]
size = [64, 48]

[[camera]]
name = "view"
position = [0.0, 3.0, 4.0]
target = [0.0, 0.3, 0.0]
fov_y_deg = 60.0

[[occluder]]
kind = "character"
path = [[-0.8, 0.0, 0.0], [0.8, 0.0, 0.0]]
speed = 0.5
height = 1.6

[[occluder]]
kind = "prop"
mesh = "prop.glb"
path = [[0.5, 0.0, -1.2]]
"""


@pytest.fixture(scope="module")
def occ_scene(tmp_path_factory):
    import trimesh

    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake

    folder = tmp_path_factory.mktemp("tuneocc") / "occ"
    path = write_scene(folder, {"ground": quad([0, 0, 0], [6, 6], 1, "ground")}, OCC_TOML)
    trimesh.creation.box(extents=[0.6, 0.6, 0.6]).apply_translation([0, 0.3, 0]).export(folder / "prop.glb")
    scene = load_scene(path)
    b = read_bake(bake(scene, resolve_config(scene, workers=1), log=lambda m: None))
    return scene, b


_VOLUMES: dict = {}  # the occluder scene's prop volumes, baked by the first budget's tune and read by the second's


@pytest.mark.parametrize("value", [0.99, 1e-6])
def test_the_occluder_knobs_take_the_cheapest_value_within_the_budget_of_the_finest(occ_scene, value, monkeypatch):
    """A budget anything meets picks the fewest primitives, the coarsest pass and the smallest grid;
    a budget of 1e-6 picks the cheapest value whose region FLIP is no worse than the finest's.
    Both budgets' tunes read one bake of the prop volumes (deterministic, seed 0; only their
    constructor keeps state), as they read one cache of Mitsuba references."""
    from dirlight import tuneoccluders
    from viewer import shadowregion

    real = shadowregion.VolumeConfigs

    def shared(scene, meshes, resolutions, rays, log):
        key = (str(scene.path), tuple(resolutions), rays)
        if key not in _VOLUMES:
            _VOLUMES[key] = real(scene, meshes, resolutions, rays, log)
        return _VOLUMES[key]

    monkeypatch.setattr(shadowregion, "VolumeConfigs", shared)
    scene, b = occ_scene
    occ = tuneoccluders.tune_occluders(scene, b, Variant.parse("ad+sun"), [tune.Budget("flip", value)], spp=64, ssaa=2,
                                       log=lambda m: None)
    c, p = occ["characters"], occ["props"]
    assert all(n > 0 for n in c["pixels"])  # each pose's shadow region was found
    assert len(c["rows"]) == 12 and len(p["rows"]) == 5
    flip = {(r["spheres"], r["scale"]): r["flip"] for r in c["rows"]}
    grid = {r["resolution"]: r["flip"] for r in p["rows"]}
    if value > 0.5:
        assert (c["chosen"]["spheres"], c["chosen"]["scale"], p["chosen"]["prop_resolution"]) == (1, 4, 4)
        return
    lod = min(k for k in (1, 3, 6, 13) if flip[(k, 1)] <= flip[(13, 1)] + value)
    assert c["chosen"]["spheres"] == lod
    assert c["chosen"]["scale"] == max(s for s in (1, 2, 4) if flip[(lod, s)] <= min(flip[(lod, 1)], flip[(13, 1)]) + value)
    assert p["chosen"]["prop_resolution"] == min(r for r in grid if grid[r] <= grid[48] + value)


def test_the_patch_sets_an_occluder_table_by_its_number(scene_path):
    text = scene_path.read_text() + '\n[[occluder]]\nkind = "sphere"\ncenter = [0, 1, 0]\nradius = 0.3\n' \
        '\n[[occluder]]\nkind = "character"\npath = [[0, 0, 0]]\nspheres = 13\n'
    chosen = {"texel_density": 4, "samples": 16, "bounces": 1, "render_mode": "ad", "sun_layer": False,
              "texel_scale": {}, "shadow_scale": 2, "prop_resolution": 8, "character_spheres": {1: 3}}
    out = tune.apply_patch(text, chosen, has_sun=False)
    path = scene_path.with_name("occ_patched.toml")
    path.write_text(out)
    s = load_scene(path)
    assert (s.occluders[0].kind, s.occluders[1].spheres) == ("sphere", 3)
    assert (s.shadows.scale, s.bake.prop_resolution) == (2, 8)
    with pytest.raises(DirlightError, match="number 3"):
        tune.apply_patch(text, {**chosen, "character_spheres": {2: 3}}, has_sun=False)


# ---------------------------------------------------------------- the reflection probes (docs/reflections.md)
PROBE = "\n[[reflection_probe]]\nposition = [0.0, 1.5, 0.0]\nbox_min = [-2.0, 0.0, -2.0]\nbox_max = [2.0, 3.0, 2.0]\n"


@pytest.fixture(scope="module")
def probe_scene_path(tmp_path_factory):
    meshes = {"ground": quad([0, 0, 0], [4, 4], 1, "ground", color=(0.6, 0.6, 0.6)),
              "block": box([0, 0.5, 0], [1, 1, 1], "block", color=(0.7, 0.3, 0.2))}
    return write_scene(tmp_path_factory.mktemp("tune_probes") / "tiny", meshes, TOML + PROBE + "resolution = 32\n")


def test_the_probes_are_a_knob_and_a_mode_only_where_the_scene_names_them(scene_path, probe_scene_path):
    plain, probed = load_scene(scene_path), load_scene(probe_scene_path)
    assert tune.Ladders.of(plain).knobs() == tune.KNOBS and tune.Ladders.of(plain).probes == (0,)
    lad = tune.Ladders.of(probed)
    assert lad.knobs() == (*tune.KNOBS, "probes") and lad.probes == (16, 32, 64, 128)
    assert lad.cheapest().probes == 16 and lad.step(lad.cheapest(), "probes", 1).probes == 32
    t = tune.Tuner(probed, [tune.Budget("flip", 0.5)], folder=probe_scene_path.parent / "t", log=lambda m: None)
    assert "ad+probes" in t.modes and "ad+probes" not in tune.Tuner(plain, [tune.Budget("flip", 0.5)]).modes
    # the scene as shipped keeps the plain bake key; another resolution is another bake
    from baker.bake import resolve_config

    assert t.default_point().probes == 32
    plain_key = resolve_config(probed, workers=t.workers).key(probed.content_hash)
    assert t.config(t.default_point()).key(probed.content_hash) == plain_key
    assert t.config(lad.cheapest()).reflection_resolution == 16
    # the probe mode's bytes: the lightmap's and the probe's levels, 6 bytes a texel (32, 16, 8, 4 a side)
    e = tune.Evaluation(lad.cheapest(), "k", "f", 1.0, 100, {})
    assert t.bytes_of(e, "ad+probes") - t.bytes_of(e, "ad") == 6 * (16 * 16 + 8 * 8 + 4 * 4)
    assert tune.probe_bytes(probed, 32) == 6 * (32 * 32 + 16 * 16 + 8 * 8 + 4 * 4)


def test_a_bake_at_the_knobs_resolution_captures_its_probes_at_it(probe_scene_path, tmp_path):
    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake

    scene = load_scene(probe_scene_path)
    b = read_bake(bake(scene, resolve_config(scene, workers=1, reflection_resolution=16), out=tmp_path / "b",
                       log=lambda m: None))
    assert b.manifest["stats"]["reflections"]["probes"][0]["resolution"] == 16
    assert b.reflections.probes[0].levels[0].shape[:2] == (16, 16)
    with pytest.raises(DirlightError, match="power of two"):
        bake(scene, resolve_config(scene, workers=1, reflection_resolution=24), out=tmp_path / "c", log=lambda m: None)


def test_a_budget_the_pair_meets_alone_drops_the_probes_from_the_patch(probe_scene_path, tmp_path):
    t = _tuner(probe_scene_path, tmp_path / "t", [tune.Budget("flip", 0.99)])
    r = t.run()
    assert r["met"] and r["chosen"]["mode"] == "flat" and r["chosen"]["reflection_probes"] == 0
    text = tune.apply_patch(probe_scene_path.read_text(), r["chosen"], has_sun=False)
    path = probe_scene_path.with_name("no_probes.toml")
    path.write_text(text)
    assert "reflection_probe" not in text and load_scene(path).reflection_probes == []
    assert "[[reflection_probe]] tables are removed" in r["patch"]


def test_the_patch_sets_every_probes_resolution(probe_scene_path):
    text = probe_scene_path.read_text() + PROBE.replace("0.0, 1.5, 0.0", "1.0, 1.5, 1.0")  # a second, without the key
    # the mode ad+probes: the base ad, the probes kept (at 64 texels a side)
    chosen = {"texel_density": 4, "samples": 16, "bounces": 1, "render_mode": "ad", "sun_layer": False,
              "texel_scale": {}, "reflection_probes": 64}
    path = probe_scene_path.with_name("probes_64.toml")
    path.write_text(tune.apply_patch(text, chosen, has_sun=False))
    s = load_scene(path)
    # [render] mode "ad": drawn as ad+probes where the scene names probes ("ad+probes" is no [render] mode)
    assert [p.resolution for p in s.reflection_probes] == [64, 64] and s.render_mode is Base.AD
    assert [list(p.position) for p in s.reflection_probes] == [[0, 1.5, 0], [1, 1.5, 1]]
