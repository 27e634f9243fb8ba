"""The Mitsuba reference's radiometry and orientation contracts (viewer/reference.py).

Closed forms pin the units: an albedo-1 plane under a uniform sky L shows L; under the sun it
shows E cos(theta) / pi; under a point light I at height d it shows I / (pi d^2). Orientation
tests pin which way the camera, the envmap and texture V run.
"""

from __future__ import annotations

import base64
import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from baker.scene import BakeSettings, Camera, Light, Material, Mesh, Scene, Sky, Sun, load_scene  # noqa: E402
from viewer import reference  # noqa: E402
from viewer.reference import (  # noqa: E402
    environment_image,
    envmap_cosine_integral,
    envmap_eval,
    render_reference,
    render_reference_timed,
    uv_to_direction,
)

WHITE = Material("white", np.ones(3), np.zeros(3))


def quad(center, ex, ey, material: int = 0, uv: bool = True) -> Mesh:
    """Rectangle center +- ex +- ey, front face (normal ex x ey) counter-clockwise; uv (0, 0) at
    center - ex - ey, u along ex, v along ey (our OpenGL convention, v up)."""
    c, ex, ey = (np.asarray(a, np.float64) for a in (center, ex, ey))
    p = np.array([c - ex - ey, c + ex - ey, c + ex + ey, c - ex + ey], np.float32)
    n = np.cross(ex, ey)
    n /= np.linalg.norm(n)
    return Mesh("quad", p, np.tile(n, (4, 1)).astype(np.float32), np.array([[0, 1, 2], [0, 2, 3]], np.int32),
                material, np.array([[0, 0], [1, 0], [1, 1], [0, 1]], np.float32) if uv else None)


def make_scene(tmp_path: Path, meshes, materials, sun=None, sky=None, lights=()) -> Scene:
    return Scene(path=tmp_path / "scene.toml", meshes=list(meshes), materials=list(materials),
                 lights=list(lights), sun=sun, sky=sky, cameras=[], bake=BakeSettings(), occluders=[],
                 render_size=(32, 32), content_hash="test")


def render(scene: Scene, cam: Camera, size=(32, 32), spp=64, seed=0) -> np.ndarray:
    return render_reference_timed(scene, cam, size, spp, seed, use_cache=False, verbose=False).image


def facing_camera(point, normal, dist=1.0, fov=10.0) -> Camera:
    """A narrow camera in front of a surface, looking at `point` slightly off the normal (so the
    view is never straight up or down)."""
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    side = np.cross(n, [0.0, 1.0, 0.0]) if abs(n[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
    pos = np.asarray(point, np.float64) + dist * (n + 0.05 * side / np.linalg.norm(side))
    return Camera("c", pos, np.asarray(point, np.float64), fov)


def plane(normal, half: float = 50.0) -> Mesh:
    n = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    a = np.cross(n, [0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.cross(n, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)  # a x b = n
    return quad([0, 0, 0], half * a, half * b)


# ---------------------------------------------------------------- envmap mapping
def test_envmap_lookup_matches_mitsuba():
    mi = reference._mitsuba()
    import drjit as dr

    rng = np.random.default_rng(1)
    img = rng.random((9, 16, 3)).astype(np.float32)
    env = mi.load_dict({"type": "envmap", "bitmap": mi.Bitmap(img)})
    dirs = rng.normal(size=(200, 3))
    # the axes, near the poles (at the poles themselves u is undefined: a measure-zero set), and
    # either side of the u seam at -Z
    dirs = np.concatenate([dirs, [[0, 0, -1], [1, 0, 0], [0, 0, 1], [-1, 0, 0], [0.01, 1, 0.02],
                                  [-0.02, -1, 0.01], [1e-4, 0.3, -1], [-1e-4, 0.3, -1]]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    ours = envmap_eval(img, dirs)
    for d, expect in zip(dirs, ours, strict=True):
        si = dr.zeros(mi.SurfaceInteraction3f)
        si.wi = mi.Vector3f(*(-d))
        np.testing.assert_allclose(np.array(env.eval(si)), expect, rtol=1e-4, atol=1e-5)


def test_mapping_orientation():
    # u = 0 looks down -Z, u = 1/4 along +X; v = 0 is +Y
    np.testing.assert_allclose(uv_to_direction(0.0, 0.5), [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(uv_to_direction(0.25, 0.5), [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(uv_to_direction(0.3, 0.0), [0, 1, 0], atol=1e-12)


@pytest.mark.parametrize("diameter", [0.53, 2.0])
@pytest.mark.parametrize("direction", [(0.3, 0.8, 0.2), (0.0, 1.0, 0.0), (-0.5, 0.05, -0.4)])
def test_sun_disk_irradiance_by_brute_force(direction, diameter):
    """The sun's envmap disk, integrated by an independent quadrature over a cone around the sun
    through the numpy twin of Mitsuba's lookup, gives the stated irradiance."""
    s = np.asarray(direction) / np.linalg.norm(direction)
    sun = Sun(s, np.array([3.0, 2.0, 1.0]), diameter)
    env = environment_image(sun, None)
    # polar grid around s out to twice the disk radius plus two texels
    r_max = math.radians(diameter) + 4 * math.pi / (env.shape[0] - 1)
    n_r, n_phi = 400, 720
    r = (np.arange(n_r) + 0.5) / n_r * r_max
    phi = (np.arange(n_phi) + 0.5) / n_phi * 2 * math.pi
    a = np.cross(s, [0.0, 0.0, 1.0]) if abs(s[2]) < 0.9 else np.cross(s, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(s, a)
    rr, pp = np.meshgrid(r, phi, indexing="ij")
    d = (np.cos(rr)[..., None] * s + np.sin(rr)[..., None] * (np.cos(pp)[..., None] * a + np.sin(pp)[..., None] * b))
    vals = envmap_eval(env, d.reshape(-1, 3)).reshape(n_r, n_phi, 3)
    d_omega = np.sin(rr) * (r_max / n_r) * (2 * math.pi / n_phi)
    e = np.einsum("ijc,ij->c", vals, np.cos(rr) * d_omega)
    np.testing.assert_allclose(e, sun.irradiance, rtol=2e-3)
    # and the sun-only map is dark away from the disk
    assert envmap_eval(env, -s[None, :]).max() == 0.0


def test_uniform_sky_map_is_uniform_and_integrates_to_pi_l():
    sky = Sky(np.array([0.2, 0.3, 0.5]), np.array([0.2, 0.3, 0.5]))
    env = environment_image(None, sky)
    np.testing.assert_allclose(env.reshape(-1, 3), np.broadcast_to(sky.zenith, (env.size // 3, 3)), rtol=1e-6)
    e = envmap_cosine_integral(env[..., 0], np.array([0.0, 1.0, 0.0]), n_sub=2)
    assert e == pytest.approx(math.pi * 0.2, rel=1e-3)


# ---------------------------------------------------------------- radiometry closed forms
def test_uniform_sky_lit_plane_shows_sky_radiance(tmp_path):
    sky_l = np.array([0.5, 1.0, 2.0])
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], sky=Sky(sky_l, sky_l.copy()))
    img = render(scene, facing_camera([0, 0, 0], [0, 1, 0]))
    np.testing.assert_allclose(img.mean(axis=(0, 1)), sky_l, rtol=0.01)


def test_gradient_sky_lit_plane(tmp_path):
    """Upward plane under L = h + (z - h) cos(theta): E = pi h + (2 pi / 3)(z - h), so the albedo-1
    plane shows h + 2 (z - h) / 3 (only the upper hemisphere is seen)."""
    zenith, horizon = np.array([0.2, 0.4, 1.0]), np.array([1.0, 0.8, 0.6])
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], sky=Sky(zenith, horizon))
    img = render(scene, facing_camera([0, 0, 0], [0, 1, 0]))
    np.testing.assert_allclose(img.mean(axis=(0, 1)), horizon + 2 * (zenith - horizon) / 3, rtol=0.01)


def test_sun_lit_plane_closed_form(tmp_path):
    elevation = math.radians(50.0)
    sun = Sun(np.array([0.0, math.sin(elevation), math.cos(elevation)]), np.array([3.0, 2.0, 1.0]), 0.53)
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], sun=sun)
    img = render(scene, facing_camera([0, 0, 0], [0, 1, 0]))
    np.testing.assert_allclose(img.mean(axis=(0, 1)), sun.irradiance * math.sin(elevation) / math.pi, rtol=0.01)


@pytest.mark.parametrize("mirror", [None, 0, 2])
def test_sun_direction_on_tilted_planes(tmp_path, mirror):
    """A plane facing the sun gets E/pi; planes facing the sun's mirror image in x or z get
    E (n.s)/pi: this pins which way the envmap is oriented, not only how bright it is."""
    s = np.array([0.3, 0.8, 0.2]) / np.linalg.norm([0.3, 0.8, 0.2])
    n = s.copy()
    if mirror is not None:
        n[mirror] *= -1
    sun = Sun(s, np.array([1.0, 1.0, 1.0]), 1.0)
    scene = make_scene(tmp_path, [plane(n)], [WHITE], sun=sun)
    img = render(scene, facing_camera([0, 0, 0], n), size=(16, 16), spp=32)
    assert img[..., 0].mean() == pytest.approx(float(n @ s) / math.pi, rel=0.01)


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_point_and_spot_light_closed_form(tmp_path, kind):
    d, intensity = 2.0, np.array([4.0, 8.0, 12.0])
    light = Light(kind, np.array([0.0, d, 0.0]), np.array([0.0, -1.0, 0.0]), intensity,
                  inner_cone=math.radians(10.0), outer_cone=math.radians(20.0))
    scene = make_scene(tmp_path, [plane([0, 1, 0], half=5.0)], [WHITE], lights=[light])
    img = render(scene, facing_camera([0, 0, 0], [0, 1, 0], dist=0.2, fov=2.0), size=(8, 8), spp=32)
    # the view covers ~7 mm around the foot of the light: cos^3 falloff < 1e-5
    np.testing.assert_allclose(img.mean(axis=(0, 1)), intensity / (math.pi * d * d), rtol=0.01)


# ---------------------------------------------------------------- orientation
def test_camera_orientation_and_black_background(tmp_path):
    """An emitter in the world's +X +Y quadrant, seen from +Z, lights the image's top-right
    quarter only; with no sun and no sky everything else is exactly black."""
    lamp = Material("lamp", np.zeros(3), np.array([1.0, 2.0, 3.0]))
    scene = make_scene(tmp_path, [quad([0.5, 0.5, 0], [0.5, 0, 0], [0, 0.5, 0])], [lamp])
    cam = Camera("front", np.array([0.0, 0.0, 4.0]), np.zeros(3), 2 * math.degrees(math.atan(1.0 / 4.0)))
    img = render(scene, cam, size=(16, 16), spp=4)
    np.testing.assert_allclose(img[:8, 8:], np.broadcast_to([1.0, 2.0, 3.0], (8, 8, 3)), rtol=1e-5)
    assert img[8:].max() == 0.0 and img[:, :8].max() == 0.0


def test_vertical_fov_and_aspect(tmp_path):
    """fov_y is the vertical field of view whatever the aspect: a unit square in the +X +Y
    quadrant, seen with a half-height of exactly 1, fills the top half of a 32 x 16 image's
    rows and a quarter of its columns (16..23)."""
    lamp = Material("lamp", np.zeros(3), np.ones(3))
    scene = make_scene(tmp_path, [quad([0.5, 0.5, 0], [0.5, 0, 0], [0, 0.5, 0])], [lamp])
    cam = Camera("front", np.array([0.0, 0.0, 4.0]), np.zeros(3), 2 * math.degrees(math.atan(1.0 / 4.0)))
    img = render(scene, cam, size=(32, 16), spp=4)[..., 0]
    lit = np.zeros((16, 32), bool)
    lit[:8, 16:24] = True
    np.testing.assert_allclose(img[lit], 1.0, rtol=1e-5)
    assert img[~lit].max() == 0.0


QUADRANTS = {  # (v half, u half) of the texture -> linear albedo
    (0, 0): (1.0, 0.0, 0.0),  # v < 0.5, u < 0.5: red
    (0, 1): (0.0, 1.0, 0.0),  # v < 0.5, u > 0.5: green
    (1, 0): (0.0, 0.0, 1.0),  # v > 0.5, u < 0.5: blue
    (1, 1): (1.0, 1.0, 1.0),  # v > 0.5, u > 0.5: white
}


def quadrant_texture(n: int = 8) -> np.ndarray:
    """(n, n, 3) in our convention: row 0 at v = 0."""
    tex = np.zeros((n, n, 3), np.float32)
    for (vh, uh), c in QUADRANTS.items():
        tex[vh * n // 2 : (vh + 1) * n // 2, uh * n // 2 : (uh + 1) * n // 2] = c
    return tex


def check_quadrants(img: np.ndarray, factor=(1.0, 1.0, 1.0)) -> None:
    """The quad fills the image; image row 0 is the top, so v > 0.5 lands in the top half."""
    h, w = img.shape[:2]
    for (vh, uh), c in QUADRANTS.items():
        rows = slice(h // 2 + 1, h - 1) if vh == 0 else slice(1, h // 2 - 1)
        cols = slice(1, w // 2 - 1) if uh == 0 else slice(w // 2 + 1, w - 1)
        np.testing.assert_allclose(img[rows, cols].mean(axis=(0, 1)), np.asarray(c) * factor, atol=0.02,
                                   err_msg=f"texture quadrant v{'<>'[vh]}0.5 u{'<>'[uh]}0.5")


def test_texture_orientation(tmp_path):
    """uv (0, 0) is the quad's bottom-left corner and row 0 of our texture is v = 0, so the
    texture's v < 0.5, u < 0.5 quadrant (red) must appear at the bottom-left of the image."""
    factor = np.array([1.0, 0.5, 0.25])
    mat = Material("tex", factor, np.zeros(3), base_color_texture=quadrant_texture())
    one = np.ones(3)
    scene = make_scene(tmp_path, [quad([0, 0, 0], [1, 0, 0], [0, 1, 0])], [mat], sky=Sky(one, one.copy()))
    cam = Camera("front", np.array([0.0, 0.0, 4.0]), np.zeros(3), 2 * math.degrees(math.atan(1.0 / 4.0)))
    check_quadrants(render(scene, cam, size=(16, 16), spp=128), factor)


def _write_textured_gltf(folder: Path) -> None:
    """A glTF quad in the z = 0 plane, x, y in [-1, 1], facing +Z, whose PNG's quadrants hold the
    QUADRANTS colours (PNG top = v > 0.5). glTF uv (0, 0) is the image's top-left corner, so the
    top-left vertex (-1, 1) has uv (0, 0)."""
    from PIL import Image

    tex = quadrant_texture(8)
    png = folder / "quad.png"
    Image.fromarray((np.flipud(tex) * 255).astype(np.uint8)).save(png)  # file row 0 = top = v > 0.5
    pos = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    nrm = np.tile([0, 0, 1], (4, 1)).astype(np.float32)
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF: v down
    idx = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = pos.tobytes() + nrm.tobytes() + uv.tobytes() + idx.tobytes()
    views = [(0, 48), (48, 48), (96, 32), (128, 12)]
    gltf = {
        "asset": {"version": "2.0"},
        "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2},
                                    "indices": 3, "material": 0}]}],
        "materials": [{"name": "tex", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0},
                                                               "metallicFactor": 0.0}}],
        "textures": [{"source": 0}], "images": [{"uri": "quad.png"}],
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}],
        "bufferViews": [{"buffer": 0, "byteOffset": o, "byteLength": n} for o, n in views],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [-1, -1, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
            {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"},
        ],
    }
    (folder / "quad.gltf").write_text(json.dumps(gltf))
    (folder / "scene.toml").write_text(
        'geometry = "quad.gltf"\n[sky]\nradiance = [1.0, 1.0, 1.0]\n'
        '[[camera]]\nname = "front"\nposition = [0, 0, 4]\ntarget = [0, 0, 0]\n'
        f"fov_y_deg = {2 * math.degrees(math.atan(1.0 / 4.0))}\n")
    assert struct.calcsize("<f") == 4


def test_texture_orientation_from_gltf_file(tmp_path):
    """End to end through the scene loader: the PNG's top-left quadrant shows at the top-left."""
    _write_textured_gltf(tmp_path)
    scene = load_scene(tmp_path / "scene.toml")
    img = render(scene, scene.camera("front"), size=(16, 16), spp=128)
    # sRGB-decoded 0/255 values are exact, so the same colours come back linear
    check_quadrants(img)


# ---------------------------------------------------------------- cache
def test_cache_reuse_and_keys(tmp_path, monkeypatch):
    one = np.ones(3)
    scene = make_scene(tmp_path, [plane([0, 1, 0], half=2.0)], [WHITE], sky=Sky(one, one.copy()))
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    first = render_reference_timed(scene, cam, (8, 8), 4, 0, verbose=False)
    # <scene folder>/<scene name>.reference/, the scene's name being its folder's for scene.toml
    assert not first.cached and first.path.parent == tmp_path / f"{tmp_path.name}.reference"
    assert first.path.is_file()

    def no_mitsuba():
        raise AssertionError("the cache should have answered")

    monkeypatch.setattr(reference, "_mitsuba", no_mitsuba)
    again = render_reference_timed(scene, cam, (8, 8), 4, 0, verbose=False)
    assert again.cached and again.path == first.path and again.seconds == pytest.approx(first.seconds)
    np.testing.assert_array_equal(again.image, first.image)
    assert render_reference(scene, cam, (8, 8), 4, 0).shape == (8, 8, 3)
    scene.bake = BakeSettings(samples=7)  # what Mitsuba cannot see keeps the cache
    scene.content_hash = "scene.toml edited"
    assert render_reference_timed(scene, cam, (8, 8), 4, 0, verbose=False).cached
    with pytest.raises(AssertionError, match="cache"):  # another seed is another image
        render_reference(scene, cam, (8, 8), 4, 1)
    scene.materials[0] = Material("grey", np.full(3, 0.5), np.zeros(3))  # edited in memory
    with pytest.raises(AssertionError, match="cache"):
        render_reference(scene, cam, (8, 8), 4, 0)
    assert not list(first.path.parent.glob(".*"))  # no temporary files left behind


def test_custom_cache_dir(tmp_path):
    one = np.ones(3)
    scene = make_scene(tmp_path, [plane([0, 1, 0], half=2.0)], [WHITE], sky=Sky(one, one.copy()))
    res = render_reference_timed(scene, facing_camera([0, 0, 0], [0, 1, 0]), (8, 4), 4, 0,
                                 cache_dir=tmp_path / "elsewhere", verbose=False)
    assert res.path.parent == tmp_path / "elsewhere" and res.image.shape == (4, 8, 3)
    assert res.image.dtype == np.float32


@pytest.mark.parametrize("dark", ["none", "zero"])
def test_no_sun_no_sky_has_no_envmap(tmp_path, dark):
    zero = np.zeros(3)
    kw = {} if dark == "none" else {"sun": Sun(np.array([0.0, 1.0, 0.0]), zero), "sky": Sky(zero, zero.copy())}
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], **kw)
    d = reference.mitsuba_scene_dict(scene, facing_camera([0, 0, 0], [0, 1, 0]), (8, 8), 4, 0)
    assert not any(isinstance(v, dict) and v.get("type") == "envmap" for v in d.values())
    assert render(scene, facing_camera([0, 0, 0], [0, 1, 0]), size=(8, 8), spp=4).max() == 0.0


def test_empty_scene_and_degenerate_normals(tmp_path):
    one = np.ones(3)
    empty = make_scene(tmp_path, [], [WHITE], sky=Sky(one, one.copy()))
    cam = Camera("c", np.array([0.0, 1.0, 3.0]), np.zeros(3), 40.0)
    np.testing.assert_allclose(render(empty, cam, size=(8, 8), spp=4), 1.0, rtol=1e-5)  # only sky
    broken = plane([0, 1, 0], half=5.0)
    broken.normals[:] = 0.0  # e.g. from a zero-area fan: fall back to the face normal
    broken.normals[0] = np.nan
    scene = make_scene(tmp_path, [broken], [WHITE], sky=Sky(one, one.copy()))
    img = render(scene, facing_camera([0, 0, 0], [0, 1, 0]), size=(8, 8), spp=16)
    assert np.all(np.isfinite(img)) and img.mean() == pytest.approx(1.0, rel=0.05)
