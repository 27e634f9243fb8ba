"""Bad input: one clear error line, a non-zero exit, and an existing bake left untouched."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenegen import _join_glb, quad, write_scene

from baker import bake as bake_mod
from dirlight.cli import main

TOML = ('[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 16\nbounces = 1\n'
        '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')


def _folder_digest(folder: Path) -> dict:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def baked_once(tmp_path_factory):
    """The valid scene baked once a module: its folder (scene, geometry, ok.bake)."""
    path = write_scene(tmp_path_factory.mktemp("bad_input") / "ok", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML)
    assert main(["bake", str(path), "--workers", "1"]) == 0
    return path.parent


@pytest.fixture
def baked(baked_once, tmp_path):
    """A valid scene with a finished bake, a copy of its own (mtimes kept); yields (scene.toml,
    bake folder, digest of the bake)."""
    import shutil

    shutil.copytree(baked_once, tmp_path / "ok")
    folder = tmp_path / "ok" / "ok.bake"
    return tmp_path / "ok" / "scene.toml", folder, _folder_digest(folder)


def _run(args, capsys) -> tuple[int, list[str]]:
    code = main(args)
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    return code, err


BREAKAGES = {
    "missing_file": (lambda p: p.unlink(), "scene file not found"),
    "malformed_toml": (lambda p: p.write_text("geometry = [unclosed\n"), "malformed TOML"),
    "unknown_key": (lambda p: p.write_text(p.read_text() + "colour = 3\n"), "unknown key 'colour'"),
    "unknown_bake_key": (lambda p: p.write_text(p.read_text().replace("bounces = 1", "bounces = 1\nbounce = 2")),
                         "unknown key 'bounce' in [bake]"),
    "missing_geometry": (lambda p: p.write_text(p.read_text().replace("scene.glb", "nope.glb")), "geometry file not found"),
    "malformed_gltf": (lambda p: (p.parent / "scene.glb").write_bytes(b"glTF\x02\x00\x00\x00garbage"), "malformed GLB"),
    "bad_value": (lambda p: p.write_text(p.read_text().replace("samples = 16", "samples = -4")), "bake.samples"),
    "no_geometry": (lambda p: (p.parent / "scene.glb").write_bytes(_empty_glb()), "no triangle geometry"),
    "sun_not_a_table": (lambda p: p.write_text("sun = 1\n" + p.read_text()), "[sun] must be a table"),
    "sky_not_a_table": (lambda p: p.write_text(p.read_text().replace("[sky]\nradiance = [0.5, 0.5, 0.5]\n", "")
                                               .replace("[bake]", 'sky = "x"\n[bake]')), "[sky] must be a table"),
    "bake_not_a_table": (lambda p: p.write_text(p.read_text().replace("[bake]\ntexel_density = 2\nsamples = 16\nbounces = 1\n",
                                                                      "").replace("[sky]", "bake = 3\n[sky]")),
                         "[bake] must be a table"),
    "render_not_a_table": (lambda p: p.write_text('render = [320, 240]\n' + p.read_text()), "[render] must be a table"),
}


def _empty_glb() -> bytes:
    return _join_glb({"asset": {"version": "2.0"}, "scenes": [{"nodes": []}], "scene": 0}, b"")


@pytest.mark.parametrize("name", sorted(BREAKAGES))
def test_bad_scene_gives_one_line_and_keeps_the_bake(baked, capsys, name):
    path, folder, digest = baked
    breakage, message = BREAKAGES[name]
    breakage(path)
    code, err = _run(["bake", str(path), "--workers", "1", "--force"], capsys)
    assert code != 0
    assert len(err) == 1 and err[0].startswith("dirlight: error:") and message in err[0], err
    assert _folder_digest(folder) == digest


def test_crashed_bake_keeps_the_previous_bake_and_resumes(baked, capsys, monkeypatch):
    path, folder, digest = baked
    path.write_text(path.read_text().replace("radiance = [0.5, 0.5, 0.5]", "radiance = [0.7, 0.5, 0.5]"))
    real = bake_mod.Workers.run_pass
    calls = []

    def crash_after_first_gather(self, kind, *a, **k):
        calls.append(kind)
        if calls.count("gather") == 2:
            raise RuntimeError("simulated crash")
        return real(self, kind, *a, **k)

    monkeypatch.setattr(bake_mod.Workers, "run_pass", crash_after_first_gather)
    with pytest.raises(RuntimeError):
        main(["bake", str(path), "--workers", "1"])
    assert _folder_digest(folder) == digest  # the old bake is intact
    assert (folder.parent / "ok.bake.partial" / "state.npz").is_file()
    monkeypatch.setattr(bake_mod.Workers, "run_pass", real)
    code, err = _run(["bake", str(path), "--workers", "1"], capsys)
    assert code == 0 and any("resuming after pass 0" in line for line in err)
    assert _folder_digest(folder) != digest
    assert not (folder.parent / "ok.bake.partial").exists()
    # the resumed bake equals an uninterrupted one, bit for bit (docs/commands.md)
    fresh = folder.parent / "fresh.bake"
    assert main(["bake", str(path), "--workers", "1", "--out", str(fresh)]) == 0
    _assert_same_bake(folder, fresh)


def _assert_same_bake(a: Path, b: Path) -> None:
    """Every array two bakes hold is identical (the manifests differ only in timings)."""
    from baker.bakefolder import read_bake

    x, y = read_bake(a), read_bake(b)
    assert np.array_equal(x.sh, y.sh) and np.array_equal(x.valid, y.valid)
    assert set(x.maps) == set(y.maps) and all(np.array_equal(x.maps[k], y.maps[k]) for k in x.maps)
    assert all(np.array_equal(p.uv1, q.uv1) and np.array_equal(p.indices, q.indices) for p, q in zip(x.atlas, y.atlas,
                                                                                                    strict=True))
    assert np.array_equal(x.probes.sh, y.probes.sh)
    settings = [{k: v for k, v in m.manifest["settings"].items() if k != "workers"} for m in (x, y)]
    assert settings[0] == settings[1] and x.manifest["bake_key"] == y.manifest["bake_key"]
    skip = {"manifest.json"}
    assert {k: v for k, v in _folder_digest(a).items() if k not in skip} == \
        {k: v for k, v in _folder_digest(b).items() if k not in skip}


def test_same_seed_same_bake_and_workers_do_not_matter(baked, tmp_path):
    """Two bakes of one scene at one seed, on 1 and on 2 worker processes: identical files
    (every EXR, the atlas, the probes); another seed differs."""
    path, folder, _ = baked
    two = tmp_path / "two.bake"
    assert main(["bake", str(path), "--workers", "2", "--out", str(two)]) == 0
    _assert_same_bake(folder, two)
    other = tmp_path / "seed1.bake"
    assert main(["bake", str(path), "--workers", "1", "--seed", "1", "--out", str(other)]) == 0
    from baker.bakefolder import read_bake

    assert not np.array_equal(read_bake(folder).sh, read_bake(other).sh)


def test_a_crash_between_the_folder_swaps_keeps_the_previous_bake(baked, monkeypatch, capsys):
    """write_bake renames the old folder away, then the new one into place: a crash between the two
    (simulated: the second rename fails) leaves NAME.old alone, which the next reader puts back."""
    import os

    from baker import atomic
    from baker.bakefolder import read_bake

    path, folder, digest = baked
    path.write_text(path.read_text().replace("radiance = [0.5, 0.5, 0.5]", "radiance = [0.6, 0.5, 0.5]"))
    real = os.rename

    def second_rename_fails(src, dst):
        if Path(dst) == folder:
            raise OSError(28, "No space left on device", str(dst))
        return real(src, dst)

    monkeypatch.setattr(atomic.os, "rename", second_rename_fails)
    code, err = _run(["bake", str(path), "--workers", "1"], capsys)
    errors = [line for line in err if line.startswith("dirlight:")]  # the rest is the bake's log
    assert code == 2 and len(errors) == 1 and errors[0].startswith("dirlight: error:") and "No space left" in errors[0]
    assert not folder.exists() and folder.with_name("ok.bake.old").is_dir()  # the crash's state
    monkeypatch.setattr(atomic.os, "rename", real)
    assert read_bake(folder).manifest["scene_hash"]  # recovered by the reader
    assert _folder_digest(folder) == digest and not folder.with_name("ok.bake.old").exists()
    assert not [p for p in folder.parent.iterdir() if p.name.startswith(".ok.bake.tmp-")]


def test_the_manifest_names_the_scene_relative_to_the_bake(baked):
    path, folder, _ = baked
    import json

    scene = json.loads((folder / "manifest.json").read_text())["scene"]
    assert not Path(scene).is_absolute() and (folder / scene).resolve() == path.resolve()


def test_console_script_reports_errors_without_traceback(tmp_path):
    r = subprocess.run([sys.executable, "-m", "dirlight", "bake", str(tmp_path / "none.toml")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [f"dirlight: error: scene file not found: {tmp_path / 'none.toml'}"]


@pytest.mark.parametrize("command", ["shot", "compare"])
def test_unknown_camera_is_one_line(baked, capsys, tmp_path, command):
    path, folder, digest = baked
    extra = ["--out", str(tmp_path / "x.png")] if command == "shot" else ["--outdir", str(tmp_path)]
    code, err = _run([command, str(path), "--camera", "nope", *extra], capsys)
    assert code == 2
    assert err == [f"dirlight: error: unknown camera 'nope' in {path.resolve()} (cameras: a)"]
    assert _folder_digest(folder) == digest
    assert not list(tmp_path.glob("x.*"))


@pytest.mark.parametrize("args,message", [
    (["study", "propstudy", "--resolutions", "1,8"], "--resolutions"),
    (["study", "propstudy", "--spheres", "a"], "--spheres"),
    (["study", "propstudy", "--times", "x"], "--times"),
    (["study", "propstudy"], "no [[occluder]] kind = \"prop\""),
    (["study", "occluderbench", "--props"], "no [[occluder]] kind = \"prop\""),
    (["bake", "--prop-resolution", "1"], "prop resolution"),
    (["bake", "--prop-resolution", "0"], "prop resolution"),
    (["bake", "--samples", "0"], "bake samples must be"),  # 0 was read as "the default" (docs/commands.md)
    (["bake", "--texel-density", "0"], "bake texel density must be"),
    (["bake", "--workers", "0"], "bake workers must be"),
    (["bake", "--bounces", "-1"], "bake bounces must be"),
])
def test_prop_commands_reject_bad_input_in_one_line(baked, capsys, args, message):
    path, folder, before = baked
    k = 2 if args[0] == "study" else 1  # the command's words, then the scene
    code, err = _run([*args[:k], str(path), *args[k:]], capsys)
    assert code != 0 and len(err) == 1 and message in err[0], err
    assert _folder_digest(folder) == before
