"""The Mitsuba reference's radiometry, orientation and material contracts (viewer/reference.py).

Closed forms pin the units: an albedo-1 plane under a uniform sky L shows L (W_amb + S), its
diffuse base's and specular layer's shares of uniform light; under the sun it shows E cos(theta)
f(l, v); under a point light I at height d it shows I / d^2 f(l, v). f is glTF 2.0 Appendix B
(baker/brdf.py), which the reference's BSDF plugin (viewer/gltf_bsdf.py) transcribes; the
expectations here come from quadratures written in this file or from baker.brdf's pointwise f.
Orientation tests pin which way the camera, the envmap, texture V and the normal map's axes run;
the sphere tests pin the material mapping against the surface model.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")

from scenegen import write_quad_gltf  # noqa: E402

from baker import brdf  # noqa: E402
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

WHITE = Material("white", np.ones(3), np.zeros(3))  # roughness 1: Appendix B's dielectric, albedo 1


# ---------------------------------------------------------------- the surface model in numpy
def specular_reflected(nv, roughness, radiance=None, n: int = 64) -> np.ndarray:
    """int L(l) f_spec(l, v) (n.l) dl over the hemisphere around n = +z, v = (sin, 0, nv), for the
    dielectric layer of baker.brdf (Schlick F of f0 0.04 x Vis D): a quadrature over half vectors
    through the GGX CDF written here, with any radiance(wl (..., 3) local) (default 1).
    nv (k,) -> (k,)."""
    nv = np.clip(np.atleast_1d(np.asarray(nv, np.float64)), 1e-4, 1.0)
    a = float(brdf.alpha(roughness))
    x, wx = np.polynomial.legendre.leggauss(n)
    x, wx = (x + 1) / 2, wx / 2
    p, wp = np.polynomial.legendre.leggauss(2 * n)
    p, wp = (p + 1) * np.pi, wp * np.pi
    ct = np.sqrt((1 - x) / (1 + (a * a - 1) * x))
    st = np.sqrt(np.maximum(1 - ct * ct, 0))
    h = np.stack([st[:, None] * np.cos(p), st[:, None] * np.sin(p), np.broadcast_to(ct[:, None], (n, 2 * n))], -1)
    out = np.zeros(nv.shape)
    for i, c in enumerate(nv):
        v = np.array([math.sqrt(1 - c * c), 0.0, c])
        vh = h @ v
        wl = 2 * vh[..., None] * h - v
        ok = (wl[..., 2] > 0) & (vh > 0)
        # f nl dl = Vis D F nl 4 (v.h) dh, D dh = dx dphi / (2 pi cos t)
        val = brdf.smith_vis(wl[..., 2], c, a) * wl[..., 2] * 4 * vh / (2 * np.pi * ct[:, None])
        val = np.where(ok, val * (0.04 + 0.96 * (1 - np.clip(vh, 0, 1)) ** 5), 0.0)
        if radiance is not None:
            val = val * radiance(wl)
        out[i] = np.sum(wx[:, None] * wp[None, :] * val)
    return out


def diffuse_reflected(nv, radiance=None, n: int = 64) -> np.ndarray:
    """1/pi int L(l) (1 - F(v.h)) (n.l) dl, F Schlick of f0 0.04: what the diffuse base of a white
    dielectric reflects of radiance(wl (..., 3) local) (default 1); theta Gauss-Legendre, phi
    midpoint. nv (k,) -> (k,)."""
    t, wt = np.polynomial.legendre.leggauss(n)
    t, wt = (t + 1) * np.pi / 4, wt * np.pi / 4
    p = (np.arange(4 * n) + 0.5) * 2 * np.pi / (4 * n)
    wl = np.stack([np.sin(t)[:, None] * np.cos(p), np.sin(t)[:, None] * np.sin(p),
                   np.broadcast_to(np.cos(t)[:, None], (n, 4 * n))], -1)
    out = []
    for c in np.atleast_1d(np.asarray(nv, np.float64)):
        v = np.array([math.sqrt(1 - c * c), 0.0, c])
        vh = np.sqrt((1 + wl @ v) / 2)
        val = (1 - (0.04 + 0.96 * (1 - vh) ** 5)) * wl[..., 2] * np.sin(t)[:, None] / np.pi
        if radiance is not None:
            val = val * radiance(wl)
        out.append(np.sum(wt[:, None] * val) * 2 * np.pi / (4 * n))
    return np.array(out)


def white(n, light, v) -> float:
    """f(l, v) of WHITE (albedo 1, roughness 1, dielectric): baker.brdf's whole material."""
    return float(brdf.evaluate(np.asarray(n, np.float64), np.asarray(light, np.float64), v, np.ones(3), 1.0)[0])


def view_dir(cam: Camera, point) -> np.ndarray:
    v = np.asarray(cam.position, np.float64) - np.asarray(point, np.float64)
    return v / np.linalg.norm(v)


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
    if reference.variant() == "scalar_rgb":
        got = []
        for d in dirs:
            si = dr.zeros(mi.SurfaceInteraction3f)
            si.wi = mi.Vector3f(*(float(c) for c in -d))
            got.append(np.array(env.eval(si)))
        got = np.array(got)
    else:
        si = dr.zeros(mi.SurfaceInteraction3f, len(dirs))
        si.wi = mi.Vector3f(np.ascontiguousarray(-dirs.T, np.float32))
        got = np.array(env.eval(si)).T
    np.testing.assert_allclose(got, ours, rtol=1e-4, atol=1e-5)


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
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    nv = view_dir(cam, [0, 0, 0])[1]
    shares = diffuse_reflected(nv)[0] + specular_reflected(nv, 1.0)[0]  # ~0.96 + ~0.03
    img = render(scene, cam)
    np.testing.assert_allclose(img.mean(axis=(0, 1)), sky_l * shares, rtol=0.005)


def test_gradient_sky_lit_plane(tmp_path):
    """Upward plane under L = h + (z - h) cos(theta) (only the upper hemisphere is seen): the
    albedo-1 plane shows the diffuse base's and the specular layer's shares of that sky (by
    quadrature; without the 1 - F weight the base alone would be h + 2 (z - h) / 3)."""
    zenith, horizon = np.array([0.2, 0.4, 1.0]), np.array([1.0, 0.8, 0.6])
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], sky=Sky(zenith, horizon))
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    nv = view_dir(cam, [0, 0, 0])[1]
    cos = lambda wl: np.maximum(wl[..., 2], 0.0)  # noqa: E731 - local z = world y
    share_h = diffuse_reflected(nv)[0] + specular_reflected(nv, 1.0)[0]
    share_z = diffuse_reflected(nv, radiance=cos)[0] + specular_reflected(nv, 1.0, radiance=cos)[0]
    img = render(scene, cam)
    expect = horizon * share_h + (zenith - horizon) * share_z
    np.testing.assert_allclose(img.mean(axis=(0, 1)), expect, rtol=0.005)


def test_sun_lit_plane_closed_form(tmp_path):
    elevation = math.radians(50.0)
    sun = Sun(np.array([0.0, math.sin(elevation), math.cos(elevation)]), np.array([3.0, 2.0, 1.0]), 0.53)
    scene = make_scene(tmp_path, [plane([0, 1, 0])], [WHITE], sun=sun)
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    f = white([0, 1, 0], sun.direction, view_dir(cam, [0, 0, 0]))
    img = render(scene, cam)
    np.testing.assert_allclose(img.mean(axis=(0, 1)), sun.irradiance * math.sin(elevation) * f, rtol=0.01)


@pytest.mark.parametrize("mirror", [None, 0, 2])
def test_sun_direction_on_tilted_planes(tmp_path, mirror):
    """A plane facing the sun gets E f; planes facing the sun's mirror image in x or z get
    E (n.s) f: this pins which way the envmap is oriented, not only how bright it is."""
    s = np.array([0.3, 0.8, 0.2]) / np.linalg.norm([0.3, 0.8, 0.2])
    n = s.copy()
    if mirror is not None:
        n[mirror] *= -1
    sun = Sun(s, np.array([1.0, 1.0, 1.0]), 1.0)
    scene = make_scene(tmp_path, [plane(n)], [WHITE], sun=sun)
    cam = facing_camera([0, 0, 0], n)
    img = render(scene, cam, size=(16, 16), spp=32)
    f = white(n, s, view_dir(cam, [0, 0, 0]))
    assert img[..., 0].mean() == pytest.approx(float(n @ s) * f, rel=0.01)


@pytest.mark.parametrize("kind", ["point", "spot"])
def test_point_and_spot_light_closed_form(tmp_path, kind):
    d, intensity = 2.0, np.array([4.0, 8.0, 12.0])
    light = Light(kind, np.array([0.0, d, 0.0]), np.array([0.0, -1.0, 0.0]), intensity,
                  inner_cone=math.radians(10.0), outer_cone=math.radians(20.0))
    scene = make_scene(tmp_path, [plane([0, 1, 0], half=5.0)], [WHITE], lights=[light])
    cam = facing_camera([0, 0, 0], [0, 1, 0], dist=0.2, fov=2.0)
    img = render(scene, cam, size=(8, 8), spp=32)
    # the view covers ~7 mm around the foot of the light: cos^3 falloff < 1e-5
    f = white([0, 1, 0], [0, 1, 0], view_dir(cam, [0, 0, 0]))
    np.testing.assert_allclose(img.mean(axis=(0, 1)), intensity * f / (d * d), rtol=0.01)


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
    # specularFactor 0: Lambert exactly, so each quadrant shows its colour (Appendix B's layer
    # would add its share of the sky and take 4 % off the base)
    mat = Material("tex", factor, np.zeros(3), base_color_texture=quadrant_texture(), specular=0.0)
    one = np.ones(3)
    scene = make_scene(tmp_path, [quad([0, 0, 0], [1, 0, 0], [0, 1, 0])], [mat], sky=Sky(one, one.copy()))
    cam = Camera("front", np.array([0.0, 0.0, 4.0]), np.zeros(3), 2 * math.degrees(math.atan(1.0 / 4.0)))
    check_quadrants(render(scene, cam, size=(16, 16), spp=128), factor)


def _write_textured_gltf(folder: Path) -> None:
    """A glTF quad in the z = 0 plane, x, y in [-1, 1], facing +Z, whose PNG's quadrants hold the
    QUADRANTS colours (PNG top = v > 0.5). glTF uv (0, 0) is the image's top-left corner, so the
    top-left vertex (-1, 1) has uv (0, 0) (tests/scenegen.py write_quad_gltf)."""
    from PIL import Image

    tex = quadrant_texture(8)
    png = folder / "quad.png"
    Image.fromarray((np.flipud(tex) * 255).astype(np.uint8)).save(png)  # file row 0 = top = v > 0.5
    material = {"name": "tex", "pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "metallicFactor": 0.0},
                "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}}  # Lambert exactly
    write_quad_gltf(folder, material, ["quad.png"], f"fov_y_deg = {2 * math.degrees(math.atan(1.0 / 4.0))}\n")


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


# ---------------------------------------------------------------- the material mapping
def test_quadratures_here_agree_with_the_model_tables():
    # fresnel_mix's f0 for ior 1.5, and this file's quadratures against baker.brdf's (A, B, C)
    assert ((1 - brdf.DIELECTRIC_IOR) / (1 + brdf.DIELECTRIC_IOR)) ** 2 == pytest.approx(brdf.DIELECTRIC_F0)
    terms = brdf.specular_albedo_terms([0.3, 0.7], [0.5, 0.5])
    np.testing.assert_allclose(specular_reflected([0.3, 0.7], 0.5), 0.04 * terms[:, 0] + terms[:, 1], rtol=1e-9)
    np.testing.assert_allclose(diffuse_reflected([0.3, 0.7]), 1 - 0.04 * (1 - terms[:, 2]) - terms[:, 2], rtol=1e-6)


SPHERE_SIZE, SPHERE_SUB = 48, 4  # image pixels per side; sub-pixel rays per axis for the expectation
SPHERE_CAM = Camera("c", np.array([0.0, 0.3, 4.0]), np.zeros(3), 32.0)  # unit sphere at the origin


def sphere_pixels(sun_dir=None) -> dict:
    """Per pixel of SPHERE_CAM's image, SPHERE_SUB^2 rays through its box footprint hit the unit
    sphere: n.v (h, w, k), the normals and view vectors, and the pixels wholly on the sphere."""
    cam, m = SPHERE_CAM, SPHERE_SIZE * SPHERE_SUB
    fwd = (cam.target - cam.position) / np.linalg.norm(cam.target - cam.position)
    right = np.cross(fwd, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = math.tan(math.radians(cam.fov_y_deg) / 2)
    o = (np.arange(m) + 0.5) / m
    x, y = np.meshgrid((2 * o - 1) * t, (1 - 2 * o) * t)  # row 0 = top
    d = fwd + x[..., None] * right + y[..., None] * up
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    b = d @ cam.position
    disc = b * b - (cam.position @ cam.position - 1.0)
    hit = disc > 0
    p = cam.position + (-b - np.sqrt(np.maximum(disc, 0)))[..., None] * d
    n = np.where(hit[..., None], p, [0.0, 0.0, 1.0])
    n /= np.linalg.norm(n, axis=-1, keepdims=True)

    def per_pixel(a):
        k = SPHERE_SUB
        return a.reshape(SPHERE_SIZE, k, SPHERE_SIZE, k, *a.shape[2:]).swapaxes(1, 2).reshape(
            SPHERE_SIZE, SPHERE_SIZE, k * k, *a.shape[2:])

    inside = per_pixel(hit).all(axis=-1)
    return {"n": per_pixel(n), "v": per_pixel(-d), "nv": per_pixel(np.sum(n * -d, -1)), "inside": inside}


def render_sphere(tmp_path, bsdf, sky=None, sun=None, spp=256, seed=0) -> np.ndarray:
    """Mitsuba's analytic unit sphere with `bsdf`, in reference.mitsuba_scene_dict's world (same
    camera, envmap) -> (h, w) mean over RGB."""
    mi = reference._mitsuba()
    scene = make_scene(tmp_path, [], [], sun=sun, sky=sky)
    d = reference.mitsuba_scene_dict(scene, SPHERE_CAM, (SPHERE_SIZE, SPHERE_SIZE), spp, seed)
    d["sphere"] = {"type": "sphere", "radius": 1.0, "bsdf": bsdf}
    return np.asarray(mi.render(mi.load_dict(d), spp=spp, seed=seed), np.float32)[..., :3].mean(axis=-1)


NV_BINS = (0.15, 0.4, 0.6, 0.8, 0.9, 1.0)  # rings of the sphere by n.v; averaging a ring beats the noise


def ring_errors(img, expect, px) -> list[tuple[float, float, float]]:
    """(lo, hi, mean relative error) per NV_BINS ring of the pixels wholly on the sphere."""
    nv = px["nv"].mean(axis=-1)
    out = []
    for lo, hi in zip(NV_BINS[:-1], NV_BINS[1:], strict=True):
        m = px["inside"] & (nv >= lo) & (nv < hi)
        if m.sum() >= 20:
            out.append((lo, hi, float(np.mean(img[m] / expect[m] - 1.0))))
    return out


def sky_shares(nv, roughness, albedo=0.5, k=1.0) -> np.ndarray:
    """albedo W_amb + S of a dielectric under a uniform sky of radiance 1, at each n.v (...,) (this
    file's quadratures on a 200-point n.v grid, interpolated), with specularFactor k."""
    grid = np.linspace(0.0, 1.0, 201)[1:]
    dif, spec = diffuse_reflected(grid), specular_reflected(grid, roughness)
    # k scales F_d (f0 and f90), so the base keeps 1 - k (1 - W_amb) and the layer reflects k S
    return albedo * (1 - k * (1 - np.interp(nv, grid, dif))) + k * np.interp(nv, grid, spec)


@pytest.mark.parametrize("roughness", [0.2, 0.6])
def test_sphere_under_white_sky_matches_the_surface_model(tmp_path, roughness):
    """Albedo 0.5 under a uniform sky of radiance 1 reflects 0.5 W_amb(n.v) + S(n.v) (Appendix B:
    the base weighted by 1 - F(v.h), the layer's albedo; this file's quadratures, and the viewer's
    own 32 x 32 table). The naive choices printed below are Mitsuba's built-ins, measured, not asserted."""
    mi = reference._mitsuba()
    one = np.ones(3)
    sky = Sky(one, one.copy())
    px = sphere_pixels()
    model = sky_shares(px["nv"], roughness).mean(axis=-1)
    nv = np.clip(px["nv"], 0, 1)
    lut = brdf.specular_lut()
    viewer = (0.5 * brdf.diffuse_albedo_weight(nv, 0.0, lut) + brdf.specular_albedo(nv, roughness, lut=lut)).mean(-1)

    mat = Material("m", np.full(3, 0.5), np.zeros(3), roughness=roughness)
    img = render_sphere(tmp_path, reference._bsdf(mi, mat, True), sky=sky)
    inside = px["inside"]
    rel = img[inside] / model[inside] - 1.0
    rings = {name: ring_errors(img, e, px) for name, e in (("model", model), ("viewer", viewer))}
    print(f"\nroughness {roughness}: ours vs baker.brdf per pixel mean {rel.mean():+.4f}, worst {np.abs(rel).max():.4f}; "
          + "; ".join(f"per n.v ring vs {k} {[(lo, round(e, 4)) for lo, _, e in r]}" for k, r in rings.items()))
    assert len(rings["model"]) >= 4
    for name in ("model", "viewer"):
        for lo, hi, err in rings[name]:
            assert abs(err) < 0.01, f"n.v in [{lo}, {hi}): {err:+.4f} against the {name}"
    assert abs(float(rel.mean())) < 0.005 and float(np.abs(rel).max()) < 0.1  # per pixel: 256 spp noise

    naive = {
        "principled": {"type": "principled", "base_color": {"type": "rgb", "value": [0.5] * 3},
                       "roughness": roughness, "metallic": 0.0},
        "roughplastic": {"type": "roughplastic", "distribution": "ggx", "alpha": roughness**2, "int_ior": 1.5,
                         "diffuse_reflectance": {"type": "rgb", "value": [0.5] * 3}},
    }
    for name, d in naive.items():  # measured, not asserted
        other = render_sphere(tmp_path, mi.load_dict(d), sky=sky, spp=64)
        r = other[inside] / model[inside] - 1.0
        rings = [(lo, round(e, 3)) for lo, _, e in ring_errors(other, model, px)]
        print(f"roughness {roughness}: {name} vs the viewer's model: mean {r.mean():+.3f}, rings {rings}")


def test_specular_factor_maps_to_diffuse_or_a_scaled_lobe(tmp_path):
    """KHR_materials_specular: factor 0 is Mitsuba's plain `diffuse` of the albedo (what
    mitsuba.cornell_box() uses; the same image, sample for sample) and under a white sky shows
    albedo x L; factor 0.5 halves both the layer and the base's loss to it (roughness 0.4)."""
    mi = reference._mitsuba()
    one = np.ones(3)
    sky = Sky(one, one.copy())
    px = sphere_pixels()
    inside = px["inside"]
    lambert = Material("m", np.full(3, 0.5), np.zeros(3), roughness=0.4, specular=0.0)
    bsdf = reference._bsdf(mi, lambert, True)
    assert "SmoothDiffuse" in str(bsdf) and "GltfAppendixB" not in str(bsdf)
    img = render_sphere(tmp_path, bsdf, sky=sky)
    plain = render_sphere(tmp_path, mi.load_dict({"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5] * 3}}),
                          sky=sky)
    np.testing.assert_allclose(img, plain, rtol=1e-6, atol=1e-7)
    rel = img[inside] / 0.5 - 1.0
    print(f"\nspecular 0: per pixel mean {rel.mean():+.5f}, worst {np.abs(rel).max():.4f}")
    assert abs(float(rel.mean())) < 0.002 and float(np.abs(rel).max()) < 0.05  # 256 spp noise

    half = Material("m", np.full(3, 0.5), np.zeros(3), roughness=0.4, specular=0.5)
    bsdf = reference._bsdf(mi, half, True)
    assert "GltfAppendixB" in str(bsdf) and "f90 = 0.5" in str(bsdf)
    img = render_sphere(tmp_path, bsdf, sky=sky)
    rings = ring_errors(img, sky_shares(px["nv"], 0.4, k=0.5).mean(axis=-1), px)
    print(f"specular 0.5: per n.v ring {[(lo, round(e, 4)) for lo, _, e in rings]}")
    assert len(rings) >= 4 and all(abs(e) < 0.01 for _, _, e in rings), rings
    full = ring_errors(img, sky_shares(px["nv"], 0.4).mean(axis=-1), px)  # the unscaled layer is measurably brighter
    assert min(-e for _, _, e in full) > 0.005, full


@pytest.mark.parametrize("roughness, textured", [(0.3, False), (0.5, True)])
def test_sphere_highlight_under_the_sun(tmp_path, roughness, textured):
    """A black sphere (albedo 0: specular only) under a sun shows E (n.l) f_spec(n, l, v): the
    lobe's shape pins alpha = roughness^2 and the height-correlated Smith Vis, and `textured` the roughness
    read from a metallic-roughness texture's G channel (factor 1 x texel)."""
    mi = reference._mitsuba()
    s = np.array([0.6, 0.5, 0.8]) / np.linalg.norm([0.6, 0.5, 0.8])
    sun = Sun(s, np.full(3, 2.0), 0.53)
    if textured:
        mr = np.tile(np.array([roughness, 0.0], np.float32), (4, 4, 1))
        mat = Material("m", np.zeros(3), np.zeros(3), roughness=1.0, metallic_roughness_texture=mr)
    else:
        mat = Material("m", np.zeros(3), np.zeros(3), roughness=roughness)
    px = sphere_pixels()
    wl = np.broadcast_to(s, px["n"].shape)
    nl = np.maximum(np.sum(px["n"] * wl, -1), 0.0)
    expect = (2.0 * nl * brdf.specular(px["n"], wl, px["v"], roughness)).mean(axis=-1)
    img = render_sphere(tmp_path, reference._bsdf(mi, mat, True), sun=sun, spp=64)
    lit = px["inside"] & (expect > 0.1 * expect.max())  # the highlight
    assert lit.sum() > 30
    rel = img[lit] / expect[lit] - 1.0
    print(f"\nroughness {roughness} (textured {textured}): highlight energy {img[lit].sum() / expect[lit].sum():.4f}, "
          f"worst pixel {np.abs(rel).max():.3f}, mean |error| {np.abs(rel).mean():.4f}")
    # sum over the highlight: the lobe's energy; per pixel: its shape (64 spp, sun importance-sampled).
    # Measured: energy within 0.03 %, worst pixel 0.8 % (roughness 0.3) and 0.1 % (0.5, textured).
    assert img[lit].sum() / expect[lit].sum() == pytest.approx(1.0, abs=0.005)
    assert float(np.abs(rel).max()) < 0.03, f"worst pixel {np.abs(rel).max():.3f}"
    dark = px["inside"] & (expect == 0)  # facing away from the sun (only the disk's bilinear rim)
    assert dark.sum() > 30 and img[dark].max() < 1e-3 * img.max()


# ---------------------------------------------------------------- normal maps
def constant_normal_map(n) -> np.ndarray:
    n = np.asarray(n, np.float64) / np.linalg.norm(n)
    return np.tile(((n + 1) / 2).astype(np.float32), (4, 4, 1))


@pytest.mark.parametrize("axis, scale", [("u", 1.0), ("v", 1.0), ("u", 0.5)])
def test_normal_map_orientation_in_mitsuba(tmp_path, axis, scale):
    """A floor whose normal map tilts by 25 degrees towards +u (or +v), under a sun from that side
    at 35 degrees elevation, is lit by sin(35 + 25) f, and with the mirrored map by
    sin(35 - 25) f (f the whole material at the tilted normal): the map's +X is +u and +Y is +v of our
    (v up) uv0, in Mitsuba's frame (dp/du, n x dp/du) as in MikkTSpace with w = +1. glTF's scale
    multiplies X and Y before normalising."""
    tilt, elevation = math.radians(25.0), math.radians(35.0)
    # floor facing +Y: u along +x, v along -z (quad(): u along ex, v along ey, normal ex x ey)
    floor = quad([0, 0, 0], [5.0, 0, 0], [0, 0, -5.0])
    side = np.array([1.0, 0.0, 0.0]) if axis == "u" else np.array([0.0, 0.0, -1.0])
    sun = Sun(np.cos(elevation) * side + np.sin(elevation) * np.array([0.0, 1.0, 0.0]), np.ones(3), 0.53)
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    values = {}
    for sign in (1, -1):
        t = np.array([sign * math.sin(tilt), 0, math.cos(tilt)]) if axis == "u" else \
            np.array([0, sign * math.sin(tilt), math.cos(tilt)])
        mat = Material("bumpy", np.ones(3), np.zeros(3), normal_texture=constant_normal_map(t), normal_scale=scale)
        scene = make_scene(tmp_path, [floor], [mat], sun=sun)
        img = render(scene, cam, size=(8, 8), spp=32)
        # the expected shading normal, in world space: tangent-space (x, y, z) -> x side + z up
        ts = t * [scale, scale, 1.0]
        ts /= np.linalg.norm(ts)
        n_world = (ts[0] if axis == "u" else ts[1]) * side + ts[2] * np.array([0.0, 1.0, 0.0])
        f = white(n_world, sun.direction, view_dir(cam, [0, 0, 0]))
        values[sign] = (float(img[..., 0].mean()), float(n_world @ sun.direction) * f)
    for sign, (got, expect) in values.items():
        assert got == pytest.approx(expect, rel=0.01), f"tilt {'+-'[sign < 0]}{axis}"
    assert values[1][0] / values[-1][0] == pytest.approx(values[1][1] / values[-1][1], rel=0.015)
    if scale == 1.0:
        assert values[1][0] / values[-1][0] > 4.0  # sin 60 / sin 10: unmistakable


def test_normal_map_without_uv_is_ignored(tmp_path):
    one = np.ones(3)
    tilted = Material("bumpy", np.ones(3), np.zeros(3), normal_texture=constant_normal_map([0.5, 0, 1]))
    floor = quad([0, 0, 0], [50, 0, 0], [0, 0, -50], uv=False)
    flat = make_scene(tmp_path, [floor], [WHITE], sky=Sky(one, one.copy()))
    bumpy = make_scene(tmp_path, [floor], [tilted], sky=Sky(one, one.copy()))
    cam = facing_camera([0, 0, 0], [0, 1, 0])
    np.testing.assert_allclose(render(bumpy, cam, (8, 8), 16), render(flat, cam, (8, 8), 16), rtol=1e-5)


def test_material_maps_combine_factors_and_textures():
    mr = np.zeros((2, 4, 2), np.float32)
    mr[..., 0], mr[..., 1] = 0.5, 0.25
    nt = constant_normal_map([0.3, -0.2, 1.0])
    mat = Material("m", np.array([0.5, 0.4, 0.3]), np.zeros(3), roughness=0.8, metallic=0.4,
                   base_color_texture=np.full((2, 2, 3), 0.5, np.float32), normal_texture=nt, normal_scale=2.0,
                   metallic_roughness_texture=mr)
    maps = reference.material_maps(mat, True)
    np.testing.assert_allclose(maps["albedo"], np.broadcast_to([0.25, 0.2, 0.15], (2, 2, 3)))
    np.testing.assert_allclose(maps["roughness"], np.full((2, 4), 0.4))
    np.testing.assert_allclose(maps["metallic"], np.full((2, 4), 0.1))
    n = 2.0 * nt.astype(np.float64) - 1.0
    np.testing.assert_allclose(maps["normal"], n * [2.0, 2.0, 1.0], atol=1e-6)
    flat = reference.material_maps(mat, False)  # no uv0: means, no normal map
    assert flat["normal"] is None and np.shape(flat["albedo"]) == (3,) and np.ndim(flat["roughness"]) == 0
    mi = reference._mitsuba()
    assert "NormalMap" in str(reference._bsdf(mi, mat, True))  # metallic > 0 and a map: it loads
    assert "NormalMap" not in str(reference._bsdf(mi, mat, False))


def test_cache_key_sees_every_material_input(tmp_path):
    import dataclasses

    base = Material("m", np.full(3, 0.5), np.zeros(3), roughness=0.5, normal_texture=constant_normal_map([0, 0, 1]),
                    metallic_roughness_texture=np.full((2, 2, 2), 0.5, np.float32))
    cam = facing_camera([0, 0, 0], [0, 1, 0])

    def key(mat):
        return reference.cache_key(make_scene(tmp_path, [plane([0, 1, 0])], [mat]), cam, (8, 8), 4, 0)

    edits = {"roughness": 0.6, "metallic": 0.1, "normal_scale": 0.5, "specular": 0.0,
             "normal_texture": constant_normal_map([0.1, 0, 1]), "metallic_roughness_texture": None,
             "base_color_texture": np.full((2, 2, 3), 0.5, np.float32)}
    keys = {key(base)} | {key(dataclasses.replace(base, **{k: v})) for k, v in edits.items()}
    keys.add(key(dataclasses.replace(base, normal_texture=None)))
    assert len(keys) == len(edits) + 2
