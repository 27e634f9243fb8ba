"""Sphere-set fitting (lab/spherefit.py, `dirlight study fitspheres`): a sphere is fitted by one
sphere, the humanoid's error falls as spheres are added, the report and the CLI run, and bad input
is one DirlightError line.

`make test` runs the study's smoke test (one tiny run of the command: a ball, one sphere), its bad
input and the humanoid asset's checks; the fits themselves are its full case (`full`, in
`make test-all`)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from baker.errors import DirlightError
from dirlight.cli import main
from lab.spherefit import fit_error, fit_report, fit_spheres, load_mesh

ROOT = Path(__file__).resolve().parents[1]
HUMANOID = ROOT / "assets" / "characters" / "humanoid.glb"


def _glb(path: Path, mesh, name: str = "thing") -> Path:
    import trimesh

    scene = trimesh.Scene()
    scene.add_geometry(mesh, geom_name=name, node_name=name)
    path.write_bytes(scene.export(file_type="glb"))
    return path


@pytest.mark.full
def test_a_sphere_is_fitted_by_one_sphere():
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=3, radius=0.7)
    m.apply_translation([1.0, 2.0, -3.0])
    (s,) = fit_spheres(m.vertices, m.faces, 1, seed=3)
    np.testing.assert_allclose(s[:3], [1.0, 2.0, -3.0], atol=0.01)
    assert s[3] == pytest.approx(0.7, rel=0.02)
    e = fit_error(m.vertices, m.faces, s[None])
    assert e["iou"] > 0.95 and e["sym_diff"] < 0.05 and e["mean_surface_distance"] < 0.02
    assert e["volume"] == pytest.approx(m.volume)


@pytest.mark.full
def test_fit_is_deterministic_and_shaped():
    import trimesh

    m = trimesh.creation.box(extents=[1.0, 2.0, 0.5])
    a = fit_spheres(m.vertices, m.faces, 3, seed=1)
    assert a.shape == (3, 4) and np.all(np.isfinite(a)) and np.all(a[:, 3] > 0)
    np.testing.assert_array_equal(a, fit_spheres(m.vertices, m.faces, 3, seed=1))


@pytest.fixture(scope="module")
def humanoid():
    return load_mesh(HUMANOID)


@pytest.mark.full
def test_humanoid_error_falls_with_more_spheres(humanoid):
    v, f, name = humanoid
    assert name == "humanoid"
    errors = [fit_error(v, f, fit_spheres(v, f, n)) for n in (1, 4, 16)]
    ious = [e["iou"] for e in errors]
    dists = [e["mean_surface_distance"] for e in errors]
    assert ious[0] < ious[1] < ious[2] and ious[2] > 0.55, ious
    assert dists[0] > dists[1] > dists[2] and dists[2] < 0.03, dists  # metres, on a 1.8 m body


def test_humanoid_asset_is_a_closed_small_body(humanoid):
    import trimesh

    v, f, _ = humanoid
    m = trimesh.Trimesh(v, f, process=True)
    assert m.is_watertight and m.body_count == 1 and m.euler_number == 2  # one closed genus-0 surface
    lo, hi = m.bounds
    assert hi[1] - lo[1] == pytest.approx(1.79, abs=0.02) and abs(lo[1]) < 0.01  # 1.8 m, feet on y = 0
    assert 0.04 < m.volume < 0.08  # m^3: a slim adult
    assert HUMANOID.stat().st_size < 300 * 1024


def test_make_character_rebuilds_the_asset():
    sys.path.insert(0, str(ROOT / "assets"))
    try:
        import make_character
    finally:
        sys.path.pop(0)
    v, f = make_character.build()
    stored_v, stored_f, _ = load_mesh(HUMANOID)
    assert len(f) == len(stored_f)
    np.testing.assert_allclose(v.min(0), stored_v.min(0), atol=1e-5)
    np.testing.assert_allclose(v.max(0), stored_v.max(0), atol=1e-5)


@pytest.mark.full
def test_fit_report_table(tmp_path):
    import trimesh

    path = _glb(tmp_path / "box.glb", trimesh.creation.box(extents=[1.0, 0.5, 0.5]), "crate")
    text = fit_report(path, counts=(1, 2), mesh_name="crate")
    lines = text.splitlines()
    assert lines[0].startswith("crate: 12 triangles")
    assert lines[2].startswith("| spheres | volume IoU |")
    rows = [ln for ln in lines if ln.startswith("| 1 |") or ln.startswith("| 2 |")]
    assert len(rows) == 2
    iou = [float(r.split("|")[2]) for r in rows]
    assert 0.3 < iou[0] < iou[1] <= 1.0


def test_cli_prints_the_table(tmp_path, capsys):
    import trimesh

    path = _glb(tmp_path / "ball.glb", trimesh.creation.icosphere(subdivisions=2, radius=0.5))
    assert main(["study", "fitspheres", str(path), "--counts", "1"]) == 0
    out = capsys.readouterr().out
    assert "| 1 |" in out and "volume IoU" in out


@pytest.mark.parametrize("args, message", [
    (["missing.glb"], "mesh file not found"),
    (["{ball}", "--mesh", "nope"], "no mesh named 'nope' (meshes: thing)"),
    (["{ball}", "--counts", "1,two"], "--counts must be comma-separated integers"),
    (["{ball}", "--counts", "0"], "sphere counts must be between 1 and 256"),
    (["{open}"], "not closed"),
    (["{text}"], "cannot read the mesh"),
])
def test_cli_bad_input_is_one_line(tmp_path, capsys, args, message):
    import trimesh

    ball = _glb(tmp_path / "ball.glb", trimesh.creation.icosphere(subdivisions=1))
    box = trimesh.creation.box()
    opened = _glb(tmp_path / "open.glb", trimesh.Trimesh(box.vertices, box.faces[:-2]))
    text = tmp_path / "notes.glb"
    text.write_text("not a mesh")
    args = [a.format(ball=ball, open=opened, text=text) for a in args]
    code = main(["study", "fitspheres", *args])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert code != 0 and len(err) == 1 and err[0].startswith("dirlight: error:") and message in err[0], err


def test_bad_arrays_raise():
    import trimesh

    m = trimesh.creation.box()
    with pytest.raises(ValueError):
        fit_spheres(m.vertices, m.faces, 0)
    with pytest.raises(ValueError):
        fit_spheres(m.vertices[:, :2], m.faces, 2)
    with pytest.raises(DirlightError):
        fit_spheres(m.vertices, m.faces[:-1], 2)


@pytest.mark.full
def test_a_union_of_touching_closed_parts_is_fitted():
    """A prop built of boxes that touch along edges (not one watertight surface) is fitted through
    ShellUnion: its volume and the spheres' inside match the two boxes."""
    import trimesh

    a = trimesh.creation.box((1.0, 0.2, 0.2))
    b = trimesh.creation.box((0.2, 0.2, 1.0))
    b.apply_translation((0.6, 0.0, 0.4))  # shares the edge x = 0.5 with a's end face: 4 faces there
    m = trimesh.util.concatenate([a, b])
    assert not trimesh.Trimesh(m.vertices, m.faces, process=True).is_watertight
    s = fit_spheres(m.vertices, m.faces, 4, seed=1)
    report = fit_error(m.vertices, m.faces, s)
    assert abs(report["volume"] - 0.08) < 0.004  # 0.04 + 0.04, Monte Carlo
    from lab.spherefit import ShellUnion

    assert ShellUnion(m.vertices, m.faces).contains(s[:, :3]).all()  # every centre in one of the bars
    assert report["iou"] > 0.3, report
