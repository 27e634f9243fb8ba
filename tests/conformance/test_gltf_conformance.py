"""glTF 2.0 conformance (docs/gltf.md): each case's loaded arrays against what its writer wrote.

The cases (cases.py) are written by the hand writer, pygltflib or trimesh's exporter; what they
must load as is computed from their own description (describe.py), never through baker/."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from cases import CASES
from fixtures import conformance_dir, load_case  # noqa: F401  (pytest fixtures)
from matching import attribute_problems, match_meshes, material_problems

NAMES = sorted(CASES)


def _loaded(load_case, name):
    got = load_case(name)
    if got.error is not None:
        pytest.fail(f"{got.case.path.name}: load_geometry raised {type(got.error).__name__}: {got.error}")
    return got


@pytest.mark.parametrize("name", NAMES)
def test_arrays(load_case, name):
    """Positions and winding of every triangle, then normals, uv0, uv1, COLOR_0 and tangents,
    then each mesh's material (Mesh.material indexes the returned list)."""
    got = _loaded(load_case, name)
    pairs, problem = match_meshes(got.case.meshes, got.meshes)
    assert not problem, f"{name} ({got.case.writer}): {problem}"
    problems = [p for e, mesh, tri, rot in pairs for p in attribute_problems(e, mesh, tri, rot)]
    for e, mesh, _, _ in pairs:
        if "material" in e:
            assert 0 <= mesh.material < len(got.materials), f"{name}: Mesh.material {mesh.material} out of range"
            problems += material_problems(e["material"], got.materials[mesh.material])
    assert not problems, f"{name} ({got.case.writer}): " + "; ".join(problems)


@pytest.mark.parametrize("name", NAMES)
def test_invariants(load_case, name):
    """What holds for every mesh of every case: float32 arrays of matching lengths, int32
    indices in range, unit normals, the geometric normal (p1 - p0) x (p2 - p0) on the side of
    the corner normals, finite values."""
    got = _loaded(load_case, name)
    assert got.meshes, f"{name}: no meshes"
    for k, m in enumerate(got.meshes):
        n = len(m.positions)
        assert m.positions.dtype == np.float32 and m.positions.shape == (n, 3), f"mesh {k} positions"
        assert m.normals.dtype == np.float32 and m.normals.shape == (n, 3), f"mesh {k} normals"
        assert m.indices.dtype == np.int32 and m.indices.ndim == 2 and m.indices.shape[1] == 3, f"mesh {k} indices"
        assert m.indices.min() >= 0 and m.indices.max() < n, f"mesh {k}: indices out of range"
        for key, width in (("uv0", 2), ("uv1", 2), ("colors", 4), ("tangents", 4)):
            arr = getattr(m, key)
            assert arr is None or (arr.dtype == np.float32 and arr.shape == (n, width)), f"mesh {k} {key}"
        assert np.isfinite(m.positions).all() and np.isfinite(m.normals).all()
        assert np.allclose(np.linalg.norm(m.normals, axis=1), 1.0, atol=1e-4), f"mesh {k}: normals not unit"
        p = m.positions.astype(np.float64)[m.indices]
        geo = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        side = np.einsum("ij,ij->i", geo, m.normals.astype(np.float64)[m.indices].sum(1))
        assert (side > 0).all(), f"{name} mesh {k}: {int((side <= 0).sum())} triangles wound against their normals"
        assert 0 <= m.material < len(got.materials)


def test_lights(load_case):
    """KHR_lights_punctual: kind, position, direction, colour x intensity, range, cones."""
    got = _loaded(load_case, "lights_punctual")
    want = got.case.lights
    assert len(got.lights) == len(want), f"{len(got.lights)} lights, expected {len(want)}"
    for w in want:
        match = [li for li in got.lights if li.kind == w["kind"]]
        assert len(match) == 1, f"one {w['kind']} light expected"
        li = match[0]
        for key, value in w.items():
            if key == "kind":
                continue
            assert np.allclose(getattr(li, key), value, atol=1e-6), f"{w['kind']}.{key} = {getattr(li, key)}, expected {value}"


def test_points_and_lines_warn_once(load_case):
    """Points and lines (modes 0-3) are skipped with exactly one warning line on stderr (the
    loader runs in a fresh process so that nothing else writes there)."""
    case = load_case("points_lines_skipped").case
    code = ("import sys; from pathlib import Path; from baker.scene import load_geometry; "
            f"m, _, _ = load_geometry(Path({str(case.path)!r})); print(len(m))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "1", f"meshes: {out.stdout!r}"
    lines = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, f"expected one warning line, got {lines}"


def test_case_count_and_writers():
    """At least 25 cases, from more than one independent writer."""
    import tempfile
    from pathlib import Path

    assert len(CASES) >= 25
    with tempfile.TemporaryDirectory() as d:
        writers = {CASES[n](Path(d) / n if (Path(d) / n).mkdir() is None else None).writer for n in
                   ("materials_unnamed", "flat_box_trimesh", "material_defaults")}
    assert writers == {"pygltflib", "trimesh", "hand"}
