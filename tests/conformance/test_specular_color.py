"""KHR_materials_specular's specularColorFactor through the loader (baker/gltf.py to_material):
the three numbers as the file has them (linear RGB, > 1 allowed: the extension clamps f0, not
the factor), white where absent, specularTexture / specularColorTexture not sampled (one warning
line), anything but three non-negative finite numbers a one-line DirlightError.

Files from the hand writer (handwriter.py): a quad, one material per case."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cases import CHECKER_RGBA, QUAD_N, QUAD_P, QUAD_T, QUAD_UV, hand_prim, hand_single, png

from baker.errors import DirlightError
from baker.scene import Material, load_geometry

EXT = "KHR_materials_specular"


def _write(folder: Path, name: str, spec: dict | None, textures: bool = False) -> Path:
    """A quad whose one material carries KHR_materials_specular = spec (None: no extension);
    textures: the file holds one PNG for the extension's texture slots to name."""
    m: dict = {"pbrMetallicRoughness": {"baseColorFactor": [0.2, 0.3, 0.4, 1.0], "metallicFactor": 0.0}}
    if spec is not None:
        m["extensions"] = {EXT: spec}

    def prim(g):
        if textures:
            g.texture_png(png(CHECKER_RGBA))
        return hand_prim(g, QUAD_P, QUAD_T, QUAD_N, material=0, TEXCOORD_0=QUAD_UV)

    _, path = hand_single(folder, name, prim, materials=[m], ext=[EXT] if spec is not None else [])
    return path


def _material(path: Path) -> Material:
    _, materials, _ = load_geometry(path)
    assert len(materials) == 1
    return materials[0]


def test_dataclass_default_is_white():
    a = Material("a", np.ones(3), np.zeros(3))
    b = Material("b", np.ones(3), np.zeros(3))
    assert a.specular_color.shape == (3,) and np.array_equal(a.specular_color, [1.0, 1.0, 1.0])
    a.specular_color[0] = 0.5  # a default_factory: no array shared between materials
    assert b.specular_color[0] == 1.0


@pytest.mark.parametrize("spec", [None, {}, {"specularFactor": 0.5}], ids=["no-extension", "empty", "factor-only"])
def test_absent_colour_is_white(tmp_path, capsys, spec):
    mat = _material(_write(tmp_path, "white", spec))
    assert mat.specular_color.shape == (3,)
    np.testing.assert_array_equal(mat.specular_color, [1.0, 1.0, 1.0])
    assert mat.specular == (0.5 if spec and "specularFactor" in spec else 1.0)
    assert capsys.readouterr().err == ""


def test_colour_factor_read_as_written(tmp_path, capsys):
    # Above 1 kept (f0 = min(0.04 c, 1) k clamps later, in the BRDF), 0 kept, integers accepted.
    colour = [0.25, 2.5, 0]
    mat = _material(_write(tmp_path, "coloured", {"specularFactor": 0.75, "specularColorFactor": colour}))
    np.testing.assert_array_equal(mat.specular_color, [0.25, 2.5, 0.0])
    assert mat.specular == 0.75
    np.testing.assert_array_equal(mat.base_color, [0.2, 0.3, 0.4])  # the colour went to the right field
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("slots", [("specularTexture",), ("specularColorTexture",),
                                   ("specularTexture", "specularColorTexture")])
def test_specular_textures_ignored_with_one_warning(tmp_path, capsys, slots):
    spec = {"specularFactor": 0.5, "specularColorFactor": [1.0, 0.5, 0.25], **{s: {"index": 0} for s in slots}}
    mat = _material(_write(tmp_path, "textured", spec, textures=True))
    # the factors still apply, unmodulated by the textures
    assert mat.specular == 0.5
    np.testing.assert_array_equal(mat.specular_color, [1.0, 0.5, 0.25])
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 1, lines
    assert all(s in lines[0] for s in slots) and "ignored" in lines[0]
    assert "material 0" in lines[0]


@pytest.mark.parametrize("bad", [[1.0, 1.0], [1.0, 1.0, 1.0, 1.0], [1.0, -0.1, 1.0], "white", [1.0, "1", 1.0],
                                 [1.0, None, 1.0], 1.0, [1e400, 1.0, 1.0]],
                         ids=["two", "four", "negative", "string", "string-entry", "null", "scalar", "infinite"])
def test_bad_colour_factor_is_one_line_error(tmp_path, bad):
    path = _write(tmp_path, "bad", {"specularColorFactor": bad})
    with pytest.raises(DirlightError, match="specularColorFactor") as info:
        load_geometry(path)
    assert "\n" not in str(info.value)
