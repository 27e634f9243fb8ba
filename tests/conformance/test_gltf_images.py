"""glTF conformance where shading depends on it (docs/gltf.md): the viewer's image of a tiny
scene around a case's file against a Mitsuba 3 path-traced reference built directly from the
case's own description (the positions, normals, albedo, colours, uvs and masks the test wrote),
never through baker/scene.py.

Each test writes the .glb with the hand writer, a scene.toml around it (sun + gradient sky, one
camera), runs `python3 -m dirlight shot` (a draft bake, then the headless viewer's EXR), renders
the reference with Mitsuba (`scalar_rgb`, sun + sky as the same envmap the project's reference
uses: viewer.reference.environment_image, which takes only Sun and Sky) and compares. Every
material is pure Lambert (KHR_materials_specular specularFactor 0, Mitsuba `diffuse`), so the
BRDF's specular model does not enter. On failure the test writes ours/ref/FLIP/diff images
beside the case (the path is in the message).

Tolerances: measured on these scenes, then given a margin, and each stated where it is used;
each fault it guards against moves the numbers far more (the faults are named per test).

The references are kept in tests/data/gltf_images_reference.npz under a key of everything they
depend on (the description the test wrote, the camera, the light, the film, spp and seed), as
tests/leakroom.py keeps its room's: a case whose description changes renders afresh (about 6 s)
and stores its new reference."""

from __future__ import annotations

import hashlib
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from cases import BOX_P, BOX_T, QUAD_N, QUAD_P, QUAD_T, QUAD_UV, WEDGE_P, WEDGE_T, hand_prim, lambert, png
from describe import axis_angle, face_normals, image_rows_v_up, place, srgb_decode, texture_transform, trs, unit, v_up
from handwriter import UNSIGNED_BYTE, Gltf, pack

SIZE = (96, 72)  # pixels
SPP = 256  # Mitsuba samples per pixel
SUN_DIR = (0.45, 0.8, 0.4)
SUN_E = 3.0  # irradiance on a surface facing the sun
SKY_ZENITH, SKY_HORIZON = (0.25, 0.35, 0.55), (0.55, 0.6, 0.65)
GROUND_ALBEDO = (0.5, 0.5, 0.5)
MAX_DEPTH = 16  # reference path length; the bake has 3 bounces, the 4th+ are < 1% in these open scenes
TOML = f"""geometry = "scene.glb"
[sun]
direction = {list(SUN_DIR)}
irradiance = [{SUN_E}, {SUN_E}, {SUN_E}]
[sky]
zenith = {list(SKY_ZENITH)}
horizon = {list(SKY_HORIZON)}
[bake]
texel_density = 24
samples = 128
bounces = 3
light_samples = 32
[render]
size = [{SIZE[0]}, {SIZE[1]}]
[[camera]]
name = "view"
position = {{position}}
target = {{target}}
fov_y_deg = 50
"""


# ---------------------------------------------------------------- what the test wrote
class Shape:
    """One surface as the description has it: corners (m, 3, 3) positions and normals, and its
    albedo: a colour, or a texture (H, W, 3) linear with row 0 at v = 0 sampled at uv (m, 3, 2),
    or vertex colours (m, 3, 3); an opacity texture (H, W) for MASK (binary, nearest)."""

    def __init__(self, expected: dict, albedo=(1.0, 1.0, 1.0), texture=None, colors=None, opacity=None):
        self.positions, self.normals = expected["positions"], expected["normals"]
        self.uv = expected.get("uv0")
        self.albedo, self.texture, self.colors, self.opacity = albedo, texture, colors, opacity


def ground(g: Gltf, material: int) -> tuple[dict, Shape]:
    p = QUAD_P * 3.0
    prim = hand_prim(g, p, QUAD_T, QUAD_N, material=material)
    return prim, Shape(place(np.eye(4), QUAD_T, p, QUAD_N), GROUND_ALBEDO)


# ---------------------------------------------------------------- the Mitsuba reference
def _mitsuba():
    import mitsuba as mi

    if mi.variant() != "scalar_rgb":
        mi.set_variant("scalar_rgb")
    return mi


def _bitmap(mi, data, nearest=False) -> dict:
    return {"type": "bitmap", "bitmap": mi.Bitmap(np.ascontiguousarray(data, np.float32)), "raw": True,
            "filter_type": "nearest" if nearest else "bilinear", "wrap_mode": "repeat"}


def _mesh(mi, shape: Shape, name: str):
    m = len(shape.positions)
    if shape.colors is not None:
        reflectance = {"type": "mesh_attribute", "name": "vertex_color"}
    elif shape.texture is not None:
        reflectance = _bitmap(mi, shape.texture)
    else:
        reflectance = {"type": "rgb", "value": [float(c) for c in shape.albedo]}
    bsdf = {"type": "diffuse", "reflectance": reflectance}
    if shape.opacity is not None:
        bsdf = {"type": "mask", "opacity": _bitmap(mi, shape.opacity[..., None], nearest=True), "nested": bsdf}
    props = mi.Properties()
    props["bsdf"] = mi.load_dict(bsdf)
    has_uv = shape.uv is not None
    mesh = mi.Mesh(name, 3 * m, m, props=props, has_vertex_normals=True, has_vertex_texcoords=has_uv)
    if shape.colors is not None:
        mesh.add_attribute("vertex_color", 3, np.asarray(shape.colors, np.float32).ravel().tolist())
    params = mi.traverse(mesh)
    params["vertex_positions"] = np.asarray(shape.positions, np.float32).ravel()
    params["vertex_normals"] = np.asarray(shape.normals, np.float32).ravel()
    params["faces"] = np.arange(3 * m, dtype=np.uint32)
    if has_uv:
        params["vertex_texcoords"] = np.asarray(shape.uv, np.float32).ravel()
    params.update()
    return mesh


def reference(shapes: list[Shape], position, target, spp: int = SPP, seed: int = 0) -> np.ndarray:
    """(h, w, 3) linear radiance, row 0 at the top: pinhole camera (vertical fov 50, up +y, box
    filter), the sun + sky envmap of viewer.reference.environment_image."""
    from baker.scene import Sky, Sun
    from viewer.reference import environment_image

    mi = _mitsuba()
    env = environment_image(Sun(unit(np.array(SUN_DIR)), np.full(3, SUN_E)),
                            Sky(np.array(SKY_ZENITH), np.array(SKY_HORIZON)))
    # volpath, not path: its shadow rays pass a mask's holes (eval_null_transmission); path's
    # treat every surface as opaque, and the sun would then reach the ground under a masked roof
    # only by BSDF sampling of a 0.53-degree disk, i.e. hardly ever
    d = {"type": "scene", "integrator": {"type": "volpath", "max_depth": MAX_DEPTH},
         "sensor": {"type": "perspective", "fov_axis": "y", "fov": 50.0, "near_clip": 1e-3, "far_clip": 1000.0,
                    "to_world": mi.ScalarTransform4f().look_at(origin=list(map(float, position)),
                                                               target=list(map(float, target)), up=[0.0, 1.0, 0.0]),
                    "film": {"type": "hdrfilm", "width": SIZE[0], "height": SIZE[1], "rfilter": {"type": "box"},
                             "pixel_format": "rgb", "component_format": "float32"},
                    "sampler": {"type": "multijitter", "sample_count": spp, "seed": seed}},
         "environment": {"type": "envmap", "bitmap": mi.Bitmap(env)}}
    for k, s in enumerate(shapes):
        d[f"shape_{k}"] = _mesh(mi, s, f"shape_{k}")
    return np.asarray(mi.render(mi.load_dict(d), spp=spp, seed=seed), np.float32)[..., :3].copy()


REFERENCE_FILE = Path(__file__).resolve().parent.parent / "data" / "gltf_images_reference.npz"


def reference_key(shapes: list[Shape], position, target, spp: int = SPP, seed: int = 0) -> str:
    """Everything reference() renders from: the shapes as described, the camera, sun and sky, the
    film, the path length, spp and seed."""
    h = hashlib.sha256(repr((SIZE, SUN_DIR, SUN_E, SKY_ZENITH, SKY_HORIZON, MAX_DEPTH, spp, seed,
                             [float(c) for c in position], [float(c) for c in target])).encode())
    for s in shapes:
        for a in (s.positions, s.normals, s.uv, s.albedo, s.texture, s.colors, s.opacity):
            h.update(b"none" if a is None else np.ascontiguousarray(np.asarray(a, np.float64)).round(9).tobytes())
    return h.hexdigest()


def _stored() -> dict[str, np.ndarray]:
    try:
        with np.load(REFERENCE_FILE) as z:
            return {k: z[k] for k in z.files}
    except OSError:
        return {}


def cached_reference(name: str, shapes: list[Shape], position, target) -> np.ndarray:
    """reference() of a case, from REFERENCE_FILE when its key matches, else rendered and stored
    (under a lock: the cases of one run may render on several workers)."""
    import fcntl

    key = reference_key(shapes, position, target)
    stored = _stored()
    if str(stored.get(f"{name}.key", "")) == key:
        return stored[name]
    img = reference(shapes, position, target)
    with open(Path(tempfile.gettempdir()) / "dirlight-gltf-images-reference.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        stored = _stored()  # as the other writers left it
        stored.update({name: img, f"{name}.key": np.array(key)})
        tmp = REFERENCE_FILE.with_name(f".{REFERENCE_FILE.name}.{os.getpid()}.tmp.npz")
        np.savez_compressed(tmp, **stored)
        os.replace(tmp, REFERENCE_FILE)  # whole or not at all
    return img


# ---------------------------------------------------------------- ours, and the comparison
def ours(folder: Path, position, target) -> np.ndarray:
    from viewer.imageio import read_exr

    toml = folder / "scene.toml"
    toml.write_text(TOML.format(position=list(map(float, position)), target=list(map(float, target))))
    out = subprocess.run([sys.executable, "-m", "dirlight", "shot", str(toml), "--camera", "view", "--out",
                          str(folder / "ours.png"), "--quality", "draft", "--workers", "1"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]
    return read_exr(folder / "ours.exr")[0][..., :3]


def compare(folder: Path, name: str, mine: np.ndarray, ref: np.ndarray, max_mean: float, max_block_mae: float,
            max_flip: float) -> None:
    """Mean radiance ratio, rel. MAE of 4x4 block means, mean FLIP; images written on failure."""
    from viewer.metrics import compare_images, luminance, write_comparison

    res = compare_images(mine, ref, block=4)
    ratio = float(luminance(mine).mean() / luminance(ref).mean())
    msg = (f"{name}: mean ratio {ratio:.4f} (limit 1 +- {max_mean}), 4x4 rel. MAE {res['rel_mae']:.4f} "
           f"(limit {max_block_mae}), FLIP {res['flip_mean']:.4f} (limit {max_flip})")
    print(msg)
    if abs(ratio - 1) > max_mean or res["rel_mae"] > max_block_mae or res["flip_mean"] > max_flip:
        out = Path(tempfile.gettempdir()) / "dirlight-conformance-images"  # outlives pytest's tmp_path rotation
        paths = write_comparison(out, name, mine, ref, res)
        pytest.fail(f"{msg}; images: {paths['diff_png'].parent}")


def write_glb(g: Gltf, folder: Path) -> None:
    g.extension("KHR_materials_specular")
    g.write_glb(folder / "scene.glb")


# ---------------------------------------------------------------- the cases
def scene_flat_box(tmp_path: Path) -> tuple[list[Shape], tuple]:
    """A box of 8 shared corners without NORMAL beside the sun: flat faces, each lit by its own
    cosine. Smooth (averaged) normals, the old loader's, shade it like a sphere: its faces blend
    and the 4x4 error rises several-fold."""
    g = Gltf()
    g.material(**lambert(GROUND_ALBEDO))
    g.material(**lambert((0.8, 0.3, 0.2)))
    gp, gs = ground(g, 0)
    turn = axis_angle((0, 1, 0), math.radians(30))
    box = place(trs(r=turn), BOX_T, BOX_P)
    g.scene([g.node(mesh=g.mesh([gp])), g.node(mesh=g.mesh([hand_prim(g, BOX_P, BOX_T, material=1)]), rotation=turn)])
    write_glb(g, tmp_path)
    cam = ((-1.3, 1.5, 2.3), (-0.2, 0.35, -0.2))  # the sunlit +z face, the sky-lit -x face, the shadow
    return [gs, Shape(box, (0.8, 0.3, 0.2))], cam


def scene_negative_scale(tmp_path: Path) -> tuple[list[Shape], tuple]:
    """A tetrahedron with its face normals written in NORMAL (vertices split) under scale
    (1.5, 1, -0.7), a mirror: the winding must flip (else the viewer culls its front faces and
    shows the far faces' insides), and the normals go through the inverse transpose (the forward
    matrix would turn the sunlit slanted face's by 28 degrees: cos to the sun 0.99, not 0.86)."""
    p = WEDGE_P[WEDGE_T].reshape(-1, 3)
    t = np.arange(len(p)).reshape(-1, 3)
    n = face_normals(p[t]).reshape(-1, 3)
    g = Gltf()
    g.material(**lambert(GROUND_ALBEDO))
    g.material(**lambert((0.3, 0.7, 0.4)))
    gp, gs = ground(g, 0)
    node = {"translation": [-1.2, 0.02, -0.3], "scale": [1.5, 1.0, -0.7]}
    g.scene([g.node(mesh=g.mesh([gp])), g.node(mesh=g.mesh([hand_prim(g, p, t, n, material=1)]), **node)])
    write_glb(g, tmp_path)
    wedge = place(trs(t=node["translation"], s=node["scale"]), t, p, n)
    cam = ((0.3, 1.3, 1.9), (-0.2, 0.35, -0.07))  # facing the slanted face
    return [gs, Shape(wedge, (0.3, 0.7, 0.4))], cam


def scene_alpha_mask(tmp_path: Path) -> tuple[list[Shape], tuple]:
    """A one-sided roof (MASK, cutoff 0.5) whose alpha texture is 4-texel stripes along u: the
    viewer discards the holes and the baker's sun and sky rays pass them, so the ground under
    the roof is striped with sun. Solid holes for the bake put the ground in full shadow; no
    discard in the viewer shows the roof's white over the holes."""
    alpha = np.where((np.arange(16) // 4) % 2 == 0, 255, 0).astype(np.uint8)
    tex = np.zeros((16, 16, 4), np.uint8)
    tex[..., :3] = 220
    tex[..., 3] = alpha[None, :]
    g = Gltf()
    g.material(**lambert(GROUND_ALBEDO))
    roof_mat = lambert((1.0, 1.0, 1.0))
    roof_mat["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0}
    g.material(**roof_mat, alphaMode="MASK", alphaCutoff=0.5)
    g.texture_png(png(tex))
    gp, gs = ground(g, 0)
    roof_p = QUAD_P * 0.8 + [0, 1.2, 0]
    g.scene([g.node(mesh=g.mesh([gp, hand_prim(g, roof_p, QUAD_T, QUAD_N, material=1, TEXCOORD_0=QUAD_UV)]))])
    write_glb(g, tmp_path)
    rows = image_rows_v_up(tex)
    roof = Shape(place(np.eye(4), QUAD_T, roof_p, QUAD_N, uv0=v_up(QUAD_UV)), texture=srgb_decode(rows[..., :3] / 255.0),
                 opacity=rows[..., 3] / 255.0)
    cam = ((1.4, 2.8, 2.2), (-0.4, 0.3, -0.3))  # the roof from above and its striped shadow
    return [gs, roof], cam


def wall(center, yaw_deg: float, half_w: float, half_h: float) -> tuple[np.ndarray, np.ndarray]:
    """A vertical rectangle facing (sin yaw, 0, cos yaw): corners p0..p3 (bottom-left first,
    counter-clockwise from the front) and their normals; glTF uv is QUAD_UV (v = 0 at the top)."""
    yaw = math.radians(yaw_deg)
    u, up = np.array([math.cos(yaw), 0.0, -math.sin(yaw)]), np.array([0.0, 1.0, 0.0])
    c = np.asarray(center, float)
    p = np.array([c - u * half_w - up * half_h, c + u * half_w - up * half_h, c + u * half_w + up * half_h,
                  c - u * half_w + up * half_h])
    return p, np.tile(np.cross(u, up), (4, 1))


def scene_color0(tmp_path: Path) -> tuple[list[Shape], tuple]:
    """A wall with COLOR_0 red, green, blue, white (normalized UNSIGNED_BYTE VEC4) on a base
    colour of 0.9: albedo = 0.9 x the interpolated vertex colour. Ignoring COLOR_0 paints the wall
    grey-white (mean ratio ~1.5 over the wall, FLIP well above the limit)."""
    c8 = np.array([(255, 0, 0, 255), (0, 255, 0, 255), (0, 0, 255, 255), (255, 255, 255, 255)])
    p, n = wall((0.0, 0.8, 0.0), 30.0, 1.0, 0.8)
    g = Gltf()
    g.material(**lambert(GROUND_ALBEDO))
    g.material(**lambert((0.9, 0.9, 0.9)))
    gp, gs = ground(g, 0)
    prim = hand_prim(g, p, QUAD_T, n, material=1)
    prim["attributes"]["COLOR_0"] = g.add_accessor({"bufferView": g.raw_view(pack(c8.ravel(), UNSIGNED_BYTE)),
                                                    "componentType": UNSIGNED_BYTE, "normalized": True, "count": 4,
                                                    "type": "VEC4"})
    g.scene([g.node(mesh=g.mesh([gp, prim]))])
    write_glb(g, tmp_path)
    colours = 0.9 * c8[:, :3] / 255.0
    shape = Shape(place(np.eye(4), QUAD_T, p, n), colors=colours[QUAD_T])
    cam = ((1.6, 1.1, 3.2), (0.0, 0.7, 0.0))
    return [gs, shape], cam


def scene_texture_transform(tmp_path: Path) -> tuple[list[Shape], tuple]:
    """A wall with a 4 x 4 colour texture under KHR_texture_transform (offset, rotation 0.5 rad,
    scale (2, 0.5)), sampled bilinearly with REPEAT in both renderers. The transform left out,
    or its rotation turned the other way, moves every colour patch (FLIP far above the limit)."""
    rng = np.random.default_rng(12)
    tex = rng.integers(20, 255, size=(4, 4, 3)).astype(np.uint8)
    tt = {"offset": [0.25, 0.5], "rotation": 0.5, "scale": [2.0, 0.5]}
    p, n = wall((0.0, 0.8, 0.0), 20.0, 1.0, 0.8)
    g = Gltf()
    g.extension("KHR_texture_transform")
    g.material(**lambert(GROUND_ALBEDO))
    m = lambert((1.0, 1.0, 1.0))
    m["pbrMetallicRoughness"]["baseColorTexture"] = {"index": 0, "extensions": {"KHR_texture_transform": tt}}
    g.material(**m)
    g.texture_png(png(tex))
    gp, gs = ground(g, 0)
    g.scene([g.node(mesh=g.mesh([gp, hand_prim(g, p, QUAD_T, n, material=1, TEXCOORD_0=QUAD_UV)]))])
    write_glb(g, tmp_path)
    uv0 = v_up(texture_transform(QUAD_UV, **tt))
    shape = Shape(place(np.eye(4), QUAD_T, p, n, uv0=uv0), texture=srgb_decode(image_rows_v_up(tex) / 255.0))
    cam = ((0.9, 1.0, 3.0), (0.0, 0.75, 0.0))
    return [gs, shape], cam


# name -> (scene builder, |mean ratio - 1|, 4x4 rel. MAE, FLIP): the limits, and why.
# Measured on the draft bake against the 256-spp reference (`pytest -s` prints each), and
# against a reference with the fault the test guards against put in on purpose:
#   case               correct: ratio / MAE4 / FLIP     with the fault: ratio / MAE4 / FLIP
#   flat_box           0.997 / 0.006 / 0.020            smooth normals      1.034 / 0.041 / 0.101
#   negative_scale     0.991 / 0.010 / 0.022            normals by M        0.973 / 0.030 / 0.044
#   alpha_mask         0.997 / 0.006 / 0.016            solid roof          0.976 / 0.058 / 0.067
#   color0             1.018 / 0.020 / 0.035            COLOR_0 ignored     0.802 / 0.199 / 0.204
#   texture_transform  0.997 / 0.007 / 0.020 (*)        no transform        0.995 / 0.104 / 0.236
# (*) against the loader's rotation sign; against the extension's (describe.texture_transform)
# 0.980 / 0.102 / 0.230, which is why that case fails today (reported, docs/gltf.md).
# Each limit sits between the two columns, nearer the correct one: about 2x its MAE and FLIP.
# A winding fault (negative_scale) culls the visible faces: far beyond any limit.
IMAGES = {
    "flat_box": (scene_flat_box, 0.02, 0.02, 0.04),
    # the fault moves the ratio by 3% only; MAE4 and FLIP catch it
    "negative_scale": (scene_negative_scale, 0.02, 0.02, 0.035),
    "alpha_mask": (scene_alpha_mask, 0.02, 0.03, 0.035),
    # the bake's bounce off the coloured wall is the largest term of its 1.8% mean offset
    "color0": (scene_color0, 0.03, 0.04, 0.06),
    "texture_transform": (scene_texture_transform, 0.02, 0.03, 0.04),
}


@pytest.mark.parametrize("name", sorted(IMAGES))
def test_image_against_mitsuba(tmp_path, name):
    build, max_mean, max_block_mae, max_flip = IMAGES[name]
    shapes, cam = build(tmp_path)
    compare(tmp_path, name, ours(tmp_path, *cam), cached_reference(name, shapes, *cam), max_mean, max_block_mae, max_flip)
