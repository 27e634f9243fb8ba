"""glTF materials as the scene loader reads them (baker/scene.py `Material`): factors, the normal
map and its scale, the metallic-roughness texture's channels, their orientation and encoding
(linear, not sRGB), the one-line errors on bad values, and what the generated scenes carry."""

from __future__ import annotations

import base64
import io
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from scenegen import write_quad_gltf

from baker.errors import DirlightError
from baker.scene import load_scene

ASSETS = Path(__file__).resolve().parents[1] / "assets" / "scenes"


def _png_uri(rgb: np.ndarray) -> str:
    buf = io.BytesIO()
    Image.fromarray(rgb.astype(np.uint8), mode="RGB").save(buf, format="PNG")
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode()


# PNG row 0 is the top of the image = glTF v = 0 = our v = 1: it must land in our LAST row
NORMAL_PNG = np.array([[[200, 128, 230], [200, 128, 230]],  # top row: tilted towards +X
                       [[128, 60, 220], [128, 60, 220]]])  # bottom row: tilted towards -Y
MR_PNG = np.array([[[7, 64, 200], [7, 64, 200]],  # top: roughness 64/255, metallic 200/255
                   [[7, 191, 0], [7, 191, 0]]])  # bottom: roughness 191/255, metallic 0


def write_gltf(folder: Path, material_edits: dict | None = None) -> Path:
    """One quad (z = 0, facing +Z) with a material that has a normal map and a
    metallic-roughness texture; material_edits update its JSON (None values delete keys)."""
    material = {
        "name": "glossy",
        "pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.4, 0.3, 1.0], "roughnessFactor": 0.5,
                                 "metallicFactor": 0.25, "metallicRoughnessTexture": {"index": 1}},
        "normalTexture": {"index": 0, "scale": 0.7},
    }
    for key, value in (material_edits or {}).items():
        if value is None:
            material.pop(key, None)
        elif isinstance(value, dict):
            material[key] = {**material.get(key, {}), **value}
        else:
            material[key] = value
    return write_quad_gltf(folder, material, [_png_uri(NORMAL_PNG), _png_uri(MR_PNG)])


def test_factors_normal_map_and_metallic_roughness_texture(tmp_path):
    mat = load_scene(write_gltf(tmp_path)).materials[0]
    assert mat.roughness == 0.5 and mat.metallic == 0.25 and mat.normal_scale == pytest.approx(0.7)
    np.testing.assert_allclose(mat.base_color, [0.5, 0.4, 0.3])
    # linear data, not sRGB-decoded; PNG top row -> our last row (v = 1)
    nt = mat.normal_texture
    assert nt.shape == (2, 2, 3) and nt.dtype == np.float32
    np.testing.assert_allclose(nt[-1], NORMAL_PNG[0] / 255.0, atol=1e-6)
    np.testing.assert_allclose(nt[0], NORMAL_PNG[1] / 255.0, atol=1e-6)
    mr = mat.metallic_roughness_texture
    assert mr.shape == (2, 2, 2) and mr.dtype == np.float32
    np.testing.assert_allclose(mr[-1], np.broadcast_to([64 / 255, 200 / 255], (2, 2)), atol=1e-6)
    np.testing.assert_allclose(mr[0], np.broadcast_to([191 / 255, 0.0], (2, 2)), atol=1e-6)


def test_defaults_without_textures(tmp_path):
    edits = {"normalTexture": None, "pbrMetallicRoughness": {"metallicRoughnessTexture": None}}
    gltf_path = write_gltf(tmp_path, edits)
    doc = json.loads((tmp_path / "quad.gltf").read_text())
    doc["materials"][0]["pbrMetallicRoughness"].pop("metallicRoughnessTexture")
    (tmp_path / "quad.gltf").write_text(json.dumps(doc))
    mat = load_scene(gltf_path).materials[0]
    assert mat.normal_texture is None and mat.metallic_roughness_texture is None and mat.normal_scale == 1.0
    assert mat.specular == 1.0  # no KHR_materials_specular: the full lobe


@pytest.mark.parametrize("factor", [0, 0.0, 0.35, 1.0])
def test_khr_materials_specular_factor(tmp_path, factor):
    # specularColorFactor is ignored (documented on Material): only the factor is read
    ext = {"KHR_materials_specular": {"specularFactor": factor, "specularColorFactor": [1.0, 0.5, 0.5]}}
    mat = load_scene(write_gltf(tmp_path, {"extensions": ext})).materials[0]
    assert mat.specular == pytest.approx(factor) and isinstance(mat.specular, float)
    default = load_scene(write_gltf(tmp_path, {"extensions": {"KHR_materials_specular": {}}})).materials[0]
    assert default.specular == 1.0  # the extension's default factor




@pytest.mark.parametrize("edits, needles", [
    ({"pbrMetallicRoughness": {"roughnessFactor": 1.5}}, ("glossy", "roughnessFactor")),
    ({"pbrMetallicRoughness": {"roughnessFactor": "shiny"}}, ("glossy", "roughnessFactor", "shiny")),
    ({"pbrMetallicRoughness": {"metallicFactor": -0.1}}, ("glossy", "metallicFactor")),
    ({"normalTexture": {"scale": "big"}}, ("glossy", "normalTexture.scale")),
    ({"normalTexture": {"scale": float("nan")}}, ("glossy", "normalTexture.scale")),
    ({"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5]}}, ("glossy", "baseColorFactor")),
    ({"pbrMetallicRoughness": {"baseColorFactor": ["0.5", 0.5, 0.5, 1]}}, ("glossy", "baseColorFactor")),
    ({"emissiveFactor": [True, 0, 0]}, ("glossy", "emissiveFactor")),
    ({"extensions": {"KHR_materials_specular": {"specularFactor": 1.5}}}, ("glossy", "specularFactor")),
    ({"extensions": {"KHR_materials_specular": {"specularFactor": -0.2}}}, ("glossy", "specularFactor")),
    ({"extensions": {"KHR_materials_specular": {"specularFactor": "none"}}}, ("glossy", "specularFactor")),
    ({"extensions": {"KHR_materials_specular": {"specularFactor": True}}}, ("glossy", "specularFactor")),
    ({"extensions": {"KHR_materials_specular": [0.0]}}, ("glossy", "KHR_materials_specular")),
])
def test_bad_material_values_are_one_line_errors(tmp_path, edits, needles):
    with pytest.raises(DirlightError) as err:
        load_scene(write_gltf(tmp_path, edits))
    msg = str(err.value)
    assert all(n in msg for n in needles) and "\n" not in msg, msg


def test_cornell_is_pure_lambert_and_the_others_keep_their_specular():
    # mitsuba.cornell_box() is `diffuse` throughout: KHR_materials_specular specularFactor 0
    cornell = load_scene(ASSETS / "cornell" / "scene.toml")
    assert len(cornell.materials) == 4 and all(m.specular == 0.0 for m in cornell.materials)
    for name in ("courtyard", "room"):
        assert all(m.specular == 1.0 for m in load_scene(ASSETS / name / "scene.toml").materials)


@pytest.mark.parametrize("name", ["courtyard", "room"])
def test_generated_scenes_have_normal_maps_and_glossy_materials(name):
    scene = load_scene(ASSETS / name / "scene.toml")
    used = {m.material for m in scene.meshes}
    mats = [scene.materials[i] for i in used]
    mapped = [m for m in mats if m.normal_texture is not None]
    assert len(mapped) >= 2, [m.name for m in mats]
    for m in mapped:
        n = 2.0 * m.normal_texture.astype(np.float64) - 1.0
        length = np.linalg.norm(n, axis=-1)
        assert np.all(np.abs(length - 1.0) < 0.02) and n[..., 2].min() > 0.3
        tilt = np.degrees(np.arccos(np.clip(n[..., 2] / length, -1, 1)))
        assert np.percentile(tilt, 99) > 10.0, f"{m.name}: normal map too faint to see"
    assert any(m.roughness <= 0.5 for m in mats), "no glossy material"
    assert all(m.metallic == 0.0 for m in mats)
    for m in mats:
        if m.metallic_roughness_texture is not None:
            r = m.roughness * m.metallic_roughness_texture[..., 0]
            assert 0.0 <= r.min() and r.max() <= 1.0 and np.ptp(r) > 0.1
