"""A plain install (no extras) bakes, shoots and benches; a command that needs an extra says which
in one line and exits 2 before any work; what the frame cannot draw, or a GL device that is not
there, is one line and exit 2 before any bake (baker/extras.py, dirlight/args.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from scenegen import quad, write_scene

ROOT = Path(__file__).resolve().parent.parent
TOML = ('[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 8\nbounces = 1\n'
        '[render]\nsize = [32, 24]\n[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
# every module an extra brings (baker/extras.py EXTRAS), blocked from import as if not installed
BLOCKED = ("mitsuba", "flip_evaluator", "matplotlib", "distributed", "bokeh", "imgui_bundle", "drjit", "pyoidn")
BARE = ("import sys\nfor m in {blocked!r}: sys.modules[m] = None\n"
        "from dirlight.cli import main\nsys.exit(main({argv!r}))\n")


def _bare(argv: list[str], cwd: Path) -> subprocess.CompletedProcess:
    """The CLI in a process where no extra's module can be imported."""
    code = BARE.format(blocked=BLOCKED, argv=argv)
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd, timeout=300,
                          env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "HOME": str(cwd)})


@pytest.fixture(scope="module")
def plain_scene(tmp_path_factory) -> Path:
    return write_scene(tmp_path_factory.mktemp("plain"), {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML)


def test_a_plain_install_bakes_shoots_and_benches(plain_scene, tmp_path):
    """bake, shot and bench with every extra's module blocked: nothing of theirs is imported."""
    r = _bare(["bake", str(plain_scene), "--workers", "1"], tmp_path)
    assert r.returncode == 0, r.stderr
    r = _bare(["shot", str(plain_scene), "--out", str(tmp_path / "a.png"), "--ssaa", "1"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "a.png").is_file() and (tmp_path / "a.exr").is_file()
    r = _bare(["bench", str(plain_scene), "--frames", "2", "--size", "32x24"], tmp_path)
    assert r.returncode == 0, r.stderr
    assert "frame" in r.stdout


@pytest.mark.parametrize("argv,extra", [
    (["compare", "{scene}", "--camera", "a"], "reference"),
    (["accuracy", "{scene}"], "reference"),
    (["chart", "{scene}"], "reference"),
    (["tune", "{scene}", "--flip", "0.05"], "reference"),
    (["bench", "{scene}", "--chart", "{tmp}/c.png"], "charts"),
    (["bench", "{scene}", "--panel"], "panel"),
    (["bake", "{scene}", "--dask", "local:1", "--force"], "cluster"),
    (["study", "shadowstudy", "{scene}"], "reference"),
    (["study", "daskbench", "{scene}"], "cluster"),
    (["bake", "{scene}", "--denoise", "oidn", "--force"], "denoise"),
    (["study", "denoise", "{scene}"], "denoise"),
])
def test_a_command_without_its_extra_is_one_line_naming_it(plain_scene, tmp_path, argv, extra):
    argv = [a.format(scene=plain_scene, tmp=tmp_path) for a in argv]
    before = sorted(p.name for p in plain_scene.parent.iterdir())
    r = _bare(argv, tmp_path)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("dirlight: error: ") and f"pip install 'dirlight[{extra}]'" in lines[0], lines
    assert sorted(p.name for p in plain_scene.parent.iterdir()) == before  # nothing written, nothing baked


@pytest.mark.parametrize("argv,says", [
    (["shot", "{scene}", "--mode", "ad+probes", "--out", "{tmp}/x.png"], "reflection_probe"),
    (["shot", "{scene}", "--mode", "ad+sun", "--out", "{tmp}/x.png"], "[sun]"),
    (["bench", "{scene}", "--modes", "flat,ad+probes"], "reflection_probe"),
    (["accuracy", "{scene}", "--modes", "ad+sun"], "[sun]"),
    (["shot", "{scene}", "--gpu", "99", "--out", "{tmp}/x.png"], "EGL"),
])
def test_what_the_frame_cannot_draw_fails_before_any_bake(tmp_path, argv, says):
    """A variant the scene lacks the parts for, or an EGL device that is not there: one line and
    exit 2, and no bake folder (the scene has none yet, and none is started)."""
    scene = write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML)
    argv = [a.format(scene=scene, tmp=tmp_path) for a in argv]
    r = subprocess.run([sys.executable, "-m", "dirlight", *argv], capture_output=True, text=True, cwd=ROOT, timeout=120)
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and says in lines[0], r.stderr
    assert not [p for p in scene.parent.iterdir() if ".bake" in p.name]
