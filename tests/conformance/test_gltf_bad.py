"""Bad glTF (docs/gltf.md): truncated buffers, accessors out of range, indices past the vertex
count, NaN in any attribute, unsupported required extensions, missing images or buffers. Each
gives one error line on stderr, exit 2 and nothing written (no bake folder, no other file).

The files are the hand writer's (handwriter.py): a valid textured quad, broken in one place."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cases import CHECKER_RGBA, QUAD_N, QUAD_P, QUAD_T, QUAD_UV, hand_prim, png
from handwriter import FLOAT, Gltf, pack

from dirlight.cli import main

TOML = ('geometry = "{geometry}"\n[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 8\n'
        'bounces = 0\n[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n')
NAN = float("nan")


def _quad(image: str = "buffer") -> Gltf:
    """The valid file every case breaks: a quad with NORMAL, TANGENT, TEXCOORD_0, COLOR_0 and a
    base colour texture (in the buffer, or an external file)."""
    g = Gltf()
    g.texture_png(png(CHECKER_RGBA), where=image, name="albedo.png")
    g.material(pbrMetallicRoughness={"baseColorTexture": {"index": 0}})
    prim = hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV,
                     TANGENT=np.tile([1.0, 0, 0, 1], (4, 1)), COLOR_0=np.ones((4, 4)))
    g.scene([g.node(mesh=g.mesh([prim]))])
    return g


def _attr(g: Gltf, name: str) -> dict:
    return g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"][name]]


def _set_float(g: Gltf, accessor: dict, element: int, value: float) -> None:
    """Overwrite one float of an accessor in the binary buffer."""
    view = g.doc["bufferViews"][accessor["bufferView"]]
    at = view["byteOffset"] + accessor.get("byteOffset", 0) + 4 * element
    g.bin[at : at + 4] = pack([value], FLOAT)


def _nan(attr: str, element: int = 1):
    def breakage(folder: Path) -> Path:
        g = _quad()
        _set_float(g, _attr(g, attr), element, NAN)
        return g.write_glb(folder / "scene.glb")
    return breakage


def _truncated_glb(folder: Path) -> Path:
    g = _quad()
    return g.write_glb(folder / "scene.glb", bin_override=bytes(g.bin[:-16]))


def _truncated_bin(folder: Path) -> Path:
    path = _quad().write_gltf(folder / "scene.gltf")
    data = (folder / "scene.bin").read_bytes()
    (folder / "scene.bin").write_bytes(data[: len(data) // 2])
    return path


def _view_outside_buffer(folder: Path) -> Path:
    g = _quad()
    view = g.doc["bufferViews"][_attr(g, "POSITION")["bufferView"]]
    view["byteOffset"] = len(g.bin) - 8  # 48 bytes from 8 before the end
    return g.write_glb(folder / "scene.glb")


def _accessor_count(folder: Path) -> Path:
    g = _quad()
    _attr(g, "NORMAL")["count"] = 5  # the NORMAL bufferView holds 4
    return g.write_glb(folder / "scene.glb")


def _accessor_offset(folder: Path) -> Path:
    g = _quad()
    _attr(g, "TEXCOORD_0")["byteOffset"] = 8  # 4 VEC2 from byte 8 of a 32-byte view
    return g.write_glb(folder / "scene.glb")


def _index_past(folder: Path) -> Path:
    g = _quad()
    acc = g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["indices"]]
    view = g.doc["bufferViews"][acc["bufferView"]]
    g.bin[view["byteOffset"] + 4 : view["byteOffset"] + 8] = (4).to_bytes(4, "little")  # 4 vertices: 0..3
    return g.write_glb(folder / "scene.glb")


def _required_extension(folder: Path) -> Path:
    g = _quad()
    g.extension("KHR_draco_mesh_compression", required=True)
    return g.write_glb(folder / "scene.glb")


def _missing_image(folder: Path) -> Path:
    path = _quad(image="file").write_gltf(folder / "scene.gltf")
    (folder / "albedo.png").unlink()
    return path


def _missing_bin(folder: Path) -> Path:
    path = _quad().write_gltf(folder / "scene.gltf")
    (folder / "scene.bin").unlink()
    return path


BAD = {  # name -> (writes the broken file, words of which the error line holds one)
    "truncated_glb_chunk": (_truncated_glb, ("truncated",)),
    "truncated_external_bin": (_truncated_bin, ("truncated",)),
    "buffer_view_outside_buffer": (_view_outside_buffer, ("outside", "past", "range")),
    "accessor_count_out_of_range": (_accessor_count, ("past", "outside", "range")),
    "accessor_offset_out_of_range": (_accessor_offset, ("past", "outside", "range")),
    "index_past_vertex_count": (_index_past, ("past", "vertex", "range")),
    "nan_position": (_nan("POSITION"), ("nan",)),
    "nan_normal": (_nan("NORMAL"), ("nan",)),
    "nan_tangent": (_nan("TANGENT", 3), ("nan",)),
    "nan_texcoord": (_nan("TEXCOORD_0"), ("nan",)),
    "nan_color": (_nan("COLOR_0", 7), ("nan",)),
    "unsupported_required_extension": (_required_extension, ("KHR_draco_mesh_compression",)),
    "missing_image": (_missing_image, ("albedo.png",)),
    "missing_buffer_file": (_missing_bin, ("scene.bin",)),
}


def _write(folder: Path, name: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    geometry = BAD[name][0](folder)
    toml = folder / "scene.toml"
    toml.write_text(TOML.format(geometry=geometry.name))
    return toml


def _listing(folder: Path) -> dict[str, int]:
    return {str(p.relative_to(folder)): p.stat().st_size for p in sorted(folder.rglob("*"))}


def test_the_unbroken_file_bakes(tmp_path, capfd):
    """The file every case breaks is valid: it loads (so each failure below is its breakage)."""
    from baker.scene import load_scene

    tmp_path.mkdir(exist_ok=True)
    _quad().write_glb(tmp_path / "scene.glb")
    (tmp_path / "scene.toml").write_text(TOML.format(geometry="scene.glb"))
    scene = load_scene(tmp_path / "scene.toml")
    assert len(scene.meshes) == 1 and scene.meshes[0].colors is not None


@pytest.mark.parametrize("name", sorted(BAD))
def test_bad_gltf_one_line_exit_2_nothing_written(tmp_path, capfd, name):
    toml = _write(tmp_path / name, name)
    before = _listing(toml.parent)
    code = main(["bake", str(toml), "--workers", "1"])
    err = [ln for ln in capfd.readouterr().err.splitlines() if ln.strip()]
    assert code == 2, f"exit {code}, stderr {err}"
    assert len(err) == 1 and err[0].startswith("dirlight: error:"), err
    assert any(w.lower() in err[0].lower() for w in BAD[name][1]), f"the line does not name the problem: {err[0]}"
    assert _listing(toml.parent) == before, "files were written"


@pytest.mark.slow
@pytest.mark.parametrize("name", ["nan_position", "unsupported_required_extension"])
def test_bad_gltf_through_python_m_dirlight(tmp_path, name):
    """The same through the real entry point, `python3 -m dirlight bake SCENE`."""
    toml = _write(tmp_path / name, name)
    before = _listing(toml.parent)
    out = subprocess.run([sys.executable, "-m", "dirlight", "bake", str(toml), "--workers", "1"],
                         capture_output=True, text=True, timeout=300)
    err = [ln for ln in out.stderr.splitlines() if ln.strip()]
    assert out.returncode == 2 and len(err) == 1 and err[0].startswith("dirlight: error:"), (out.returncode, err)
    assert _listing(toml.parent) == before
