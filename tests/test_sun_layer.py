"""The sun as its own layer (docs/sun.md): the baked shadow mask (baker/sunmask.py) against closed
forms, its two encodings magnified, a sun below the horizon and one grazing a wall, scenes without
a sun, the layer's images against the talk's pair, the GLSL (shaders/include/sun.glsl,
shading.glsl sun_light) against the numpy twins, and the probes' sun visibility.

The slab scene: a 6 x 6 m floor at y = 0 under a 4 x 0.1 x 12 m slab whose underside is at height H
and whose edge runs along z at x = 0; the sun towards (sin a, cos a, 0), angular radius r. The
slab's edge throws the floor's only shadow edge, at x_e = -H tan(a); the fraction of the sun's disk
a floor point at x sees is that of a uniform disk beyond a chord at u = (atan(-x / H) - a) / r,
f(u) = (arccos u - u sqrt(1 - u^2)) / pi (disk_visible): the references below are this closed
form, box-filtered or sampled, never the baker's output.
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from glprobe import MicroRender
from PIL import Image
from scenegen import _join_glb, _split_glb, add_point_light, box, quad, write_scene

from baker import sh, sunmask
from baker.atlas import build_atlas
from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.integrate import bilinear
from baker.scene import load_scene
from baker.sides import split_double_sided
from baker.variant import Base, Variant, default_variant
from viewer import shading
from viewer.camera import View, pixel_rays
from viewer.imageio import read_exr, write_png
from viewer.shaders import set_uniforms
from viewer.shot import render_linear, shot_options
from viewer.tonemap import tonemap

REPO = Path(__file__).resolve().parents[1]
E_SUN = 3.0  # W/m^2 on a surface facing the sun (grey)
TEXEL_DENSITY = 4.0  # texels per metre: 0.25 m texels
LIGHT_SAMPLES = 256  # sun rays per texel: 16 in each of the 4 x 4 sub-cells (sunmask.SUBDIV)
SLAB_X0 = -4.0  # the slab spans x in [SLAB_X0, 0]; its edge at x = 0 throws the floor's shadow edge
MAGNIFY = 16  # samples per texel in the magnification test: a pixel's footprint of 1/16 texel


def _exactly(scene, mode: str, **changes):
    """A shot's options for exactly the variant `mode` names (a plain mode: the talk's pair, the
    sun layer off), as render_linear(mode=...) took it."""
    return shot_options(scene, variant=Variant.parse(mode), **changes)


def _bake_toml(light_samples: int = LIGHT_SAMPLES) -> str:
    return (f"[bake]\ntexel_density = {TEXEL_DENSITY}\nsamples = 16\nbounces = 0\nlight_samples = {light_samples}\n"
            f"sun_samples = {light_samples}\n")


def _camera(name: str, position, target) -> str:
    return f'[[camera]]\nname = "{name}"\nposition = {list(map(float, position))}\ntarget = {list(map(float, target))}\n'


def _sun(direction, diameter_deg: float, irradiance: float = E_SUN) -> str:
    d = np.asarray(direction, np.float64)
    d = d / np.linalg.norm(d)
    return (f"[sun]\ndirection = {d.tolist()}\nirradiance = [{irradiance}, {irradiance}, {irradiance}]\n"
            f"angular_diameter_deg = {diameter_deg}\n")


def _bake(path: Path):
    scene = load_scene(path)
    return scene, read_bake(bake(scene, resolve_config(scene, workers=2), log=lambda m: None))


def _lambert(scene_toml: Path, names: set[str]) -> None:
    """Give the named materials KHR_materials_specular specularFactor 0: a pure Lambert surface,
    radiance = albedo / pi x irradiance (W = 1, no lobe: viewer/shading.py)."""
    glb = scene_toml.parent / "scene.glb"
    doc, rest = _split_glb(glb.read_bytes())
    for m in doc["materials"]:
        if m.get("name") in names:
            m.setdefault("extensions", {})["KHR_materials_specular"] = {"specularFactor": 0.0}
    doc.setdefault("extensionsUsed", []).append("KHR_materials_specular")
    glb.write_bytes(_join_glb(doc, rest))


def disk_visible(x, height, a: float, r: float) -> np.ndarray:
    """The closed form: the visible fraction of a uniform sun disk of angular radius r whose centre
    is a from the zenith towards +x, seen from floor points x under a straight edge along z at
    (0, height) that hides everything on the -x side of it."""
    u = np.clip((np.arctan(-np.asarray(x, np.float64) / height) - a) / r, -1.0, 1.0)
    return (np.arccos(u) - u * np.sqrt(1.0 - u * u)) / np.pi


class Chart:
    """A planar quad's lightmap chart: uv = [p, q, 1] @ M for world coordinates (p, q) of its
    plane (the floor: (x, z)), fitted to the atlas vertices (exact: one planar quad, one affine map)."""

    def __init__(self, scene, atlas, size, mesh: int, axes=(0, 2)):
        am = atlas[mesh]
        p = scene.meshes[mesh].positions[am.vmap].astype(np.float64)[:, list(axes)]
        a = np.c_[p, np.ones(len(p))]
        self.m, *_ = np.linalg.lstsq(a, am.uv1.astype(np.float64), rcond=None)
        assert np.abs(a @ self.m - am.uv1).max() < 1e-6, "the chart is not one affine image of the quad"
        self.size = np.asarray(size, np.float64)  # (W, H) texels
        self.texel_from_world = self.m[:2] * self.size  # (2, 2): d(texel coords) / d(world)
        self.metres = 1.0 / math.sqrt(abs(np.linalg.det(self.texel_from_world)))  # one texel's side

    def uv(self, pq) -> np.ndarray:
        pq = np.atleast_2d(np.asarray(pq, np.float64))
        return np.c_[pq, np.ones(len(pq))] @ self.m

    def texel_coords(self, pq) -> np.ndarray:
        """World (p, q) -> continuous texel coordinates, texel centres at integers."""
        return self.uv(pq) * self.size - 0.5

    def world(self, texel_xy) -> np.ndarray:
        """Texel coordinates (corner of texel (i, j) at (i - 0.5, j - 0.5)) -> world (p, q)."""
        uv = (np.asarray(texel_xy, np.float64) + 0.5) / self.size
        return np.linalg.solve(self.m[:2].T, (uv - self.m[2]).T).T


def _decoded(mask: np.ndarray, uv: np.ndarray, aa: float) -> tuple[np.ndarray, np.ndarray]:
    """The viewer's two decodings at uv: the 8-bit upload (sunmask.encode), bilinear, decoded by
    the numpy twins -> (visibility, distance) masks."""
    enc = bilinear(sunmask.encode(mask).astype(np.float64) / 255.0, uv)
    return sunmask.decode_visibility(enc[:, 0]), sunmask.decode_distance(enc[:, 1], enc[:, 2], aa)


def _crossing(x: np.ndarray, m: np.ndarray) -> float:
    """The x where a (rising) sampled profile first reaches 1/2, linear between samples."""
    k = int(np.argmax(m >= 0.5))
    assert k > 0 and m[0] < 0.5, "the profile does not rise through 1/2"
    return float(x[k - 1] + (0.5 - m[k - 1]) / (m[k] - m[k - 1]) * (x[k] - x[k - 1]))


def _save_diff(tmp_path: Path, name: str, a: np.ndarray, b: np.ndarray, exposure: float = 1.0) -> Path:
    """Both images and their |difference| (scaled to its maximum) as PNGs under tmp_path."""
    diff = np.abs(a - b)
    write_png(tmp_path / f"{name}_a.png", tonemap(a, exposure))
    write_png(tmp_path / f"{name}_b.png", tonemap(b, exposure))
    scaled = np.clip(diff / max(float(diff.max()), 1e-30) * 255.0, 0, 255).astype(np.uint8)
    path = tmp_path / f"{name}_diff.png"
    write_png(path, scaled)
    return path


def _check_images(tmp_path, name, a, b, ok: bool, message: str) -> None:
    if not ok:
        message += f"; diff image {_save_diff(tmp_path, name, a, b)}"
    assert ok, message


# ---------------------------------------------------------------- the slab scene
class Slab:
    """A baked slab scene (module doc) and what the tests read from it."""

    def __init__(self, folder: Path, a_deg: float | None, diameter_deg: float, height: float,
                 edge_on_texel_centre: bool = False):
        meshes = {"floor": quad([0, 0, 0], [6, 6], 1, "floor"),
                  "slab": box([SLAB_X0 / 2, height + 0.05, 0], [-SLAB_X0, 0.1, 12], "slab")}
        self.height, self.r = height, math.radians(diameter_deg / 2)
        a = math.radians(20.0 if a_deg is None else a_deg)
        extra = _bake_toml() + _camera("under", (2.5, 0.6, 0.3), (-1.0, 0.1, 0.0))
        path = write_scene(folder, meshes, _sun((math.sin(a), math.cos(a), 0), diameter_deg) + extra)
        if edge_on_texel_centre:
            # the atlas does not depend on the sun: find the floor texel centre nearest to the edge
            # of a 20-degree sun and turn the sun so that the edge runs through it (and so along the
            # boundary between its 2 x 2 central sub-cells)
            scene = load_scene(path)
            cfg = resolve_config(scene, workers=2)
            atlas, size = build_atlas(split_double_sided(scene).meshes, cfg.texel_density, cfg.lightmap_uv)
            chart = Chart(scene, atlas, size, self._floor(scene))
            j = chart.texel_from_world
            axis = int(np.argmax(np.abs(j[0])))  # the texel axis that x runs along
            assert abs(j[1, axis]) < 1e-9 * abs(j[0, axis]), "the floor's chart is not axis-aligned"
            c0 = chart.texel_coords([[0.0, 0.0]])[0, axis]
            n = round(c0 + j[0, axis] * (-height * math.tan(a)))
            a = math.atan(((n - c0) / j[0, axis]) / -height)
            path = write_scene(folder, meshes, _sun((math.sin(a), math.cos(a), 0), diameter_deg) + extra)
            self.planned_uv = atlas[self._floor(scene)].uv1
        self.a = a
        self.x_edge = -height * math.tan(a)
        self.scene, self.bake = _bake(path)
        self.floor = self._floor(self.scene)
        if edge_on_texel_centre:
            np.testing.assert_array_equal(self.bake.atlas[self.floor].uv1, self.planned_uv)
        self.chart = Chart(self.scene, self.bake.atlas, self.bake.size, self.floor)
        self.mask = self.bake.maps["sun_mask"]
        # the open interval of x where the disk is partly hidden (u in (-1, 1))
        self.penumbra = (-height * math.tan(a + self.r), -height * math.tan(a - self.r))

    @staticmethod
    def _floor(scene) -> int:
        return [m.name for m in scene.meshes].index("floor")

    def exact(self, x) -> np.ndarray:
        return disk_visible(x, self.height, self.a, self.r)

    def floor_texels(self, inset: float = 0.5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Floor texels whose centre lies more than `inset` m inside the floor -> rows j, columns i,
        world (x, z) (n, 2) of their centres (texels of other charts never map into the floor:
        charts do not overlap)."""
        h, w = self.bake.valid.shape
        jj, ii = np.mgrid[0:h, 0:w]
        xz = self.chart.world(np.c_[ii.ravel(), jj.ravel()])
        inside = (np.abs(xz) < 3.0 - inset).all(1) & self.bake.valid.ravel()
        return jj.ravel()[inside], ii.ravel()[inside], xz[inside]

    def box_filtered(self, i: np.ndarray, j: np.ndarray, taps: int = 64) -> np.ndarray:
        """The closed form averaged over each texel's square (taps x taps midpoints)."""
        s = (np.arange(taps) + 0.5) / taps - 0.5
        du, dv = (g.ravel() for g in np.meshgrid(s, s))
        out = np.empty(len(i))
        for k, (ik, jk) in enumerate(zip(i, j, strict=True)):
            out[k] = self.exact(self.chart.world(np.c_[ik + du, jk + dv])[:, 0]).mean()
        return out

    def penumbra_rays(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """(n,) sun rays of each texel whose outcome is random: the 16 rays of every sub-cell
        whose square reaches into the penumbra. The rays of the other sub-cells see the whole disk
        or none of it from every point of their square: lit or blocked for sure."""
        s = sunmask.SUBDIV
        corners = np.array([[0, 0], [1, 0], [0, 1], [1, 1]], np.float64)
        out = np.zeros(len(i), np.int64)
        for ci in range(s):
            for cj in range(s):
                for k, (ik, jk) in enumerate(zip(i, j, strict=True)):
                    sq = np.c_[ik - 0.5 + (ci + corners[:, 0]) / s, jk - 0.5 + (cj + corners[:, 1]) / s]
                    x = self.chart.world(sq)[:, 0]
                    if x.max() > self.penumbra[0] and x.min() < self.penumbra[1]:
                        out[k] += LIGHT_SAMPLES // (s * s)
        return out


@pytest.fixture(scope="module")
def slabs(tmp_path_factory):
    """name -> Slab, baked once per module: "centre" (2-degree sun, H 1 m, the edge through a row
    of floor texel centres), "sharp" (the real sun, 0.53 degrees, H 1 m, a = 20 degrees) and
    "soft" (8 degrees, H 3 m: a penumbra of about 1.9 texels)."""
    made: dict[str, Slab] = {}
    specs = {"centre": (None, 2.0, 1.0, True), "sharp": (20.0, 0.53, 1.0, False), "soft": (20.0, 8.0, 3.0, False)}

    def get(name: str) -> Slab:
        if name not in made:
            a, diam, height, centre = specs[name]
            made[name] = Slab(tmp_path_factory.mktemp(f"slab_{name}"), a, diam, height, centre)
        return made[name]

    return get


def test_half_shadowed_texel_at_every_encoding(slabs):
    """The edge runs through a row of texel centres (along the boundary of their 2 x 2 central
    sub-cells). Tolerances:
      V per texel: the closed form box-filtered over the texel's square (the expectation of the
        estimator: ray origins uniform over the square, directions uniform over the disk), to
        4 sigma + 1e-3 (half-float storage), sigma <= sqrt(m / 4) / 256 with m the texel's
        penumbra_rays (each random ray has variance <= 1/4; the rest are lit or blocked for sure):
        0 for texels wholly lit or shadowed, 0.088 for a texel the edge halves (m = 128).
      The row's mean V: 0.5 (the box filter of the disk's S about its middle; it is 0.5 to 1e-4) to
        4 sigma / sqrt(n) + 1e-3; each texel's 8-bit decoded visibility to 4 sigma + 1/510.
      Distance: D = 0 at those texels (2 lit sub-cells at +1/2 and 2 shadowed at -1/2), byte 127
        of the RG8 encoding exactly (it was 0.5 + D / 4 = 127.5 / 255 -> 128, D = +0.0078, before
        this test found it). The decoded mask smoothstep(-w/2, w/2, D) moves by 1.5 x |D| / w for
        an error |D| (its slope at the middle, 1.5 / w); the bounds below allow half an RG8 step
        of D (SDF_RANGE / 254 texels): w = 1 texel (a pixel per texel) 0.5 +- 0.012 (+ 0.005),
        w = max(W, 1/16) = W (the 0.15-texel penumbra, closed form) 0.5 +- 0.084 (+ 0.005).
      The 0.5 crossing of the bilinear, decoded masks (aa 1/16): within 1/4 texel of x_e (distance;
        its boundary is found on the 4 x 4 sub-cell grid, half a sub-cell = 1/8 texel off at most,
        + the 0.0078-texel rounding) and within 1/2 texel (visibility: the bilinear ramp between a
        half-lit texel centre and its neighbours puts 1/2 there to the row's MC noise)."""
    s = slabs("centre")
    t = s.chart.metres
    j, i, xz = s.floor_texels()
    v = s.mask[j, i, 0].astype(np.float64)
    ref = s.box_filtered(i, j)
    sigma = np.sqrt(s.penumbra_rays(i, j) / 4.0) / LIGHT_SAMPLES
    err = np.abs(v - ref)
    print(f"\ntexel {t:.4f} m, x_e {s.x_edge:.4f} m, penumbra {s.penumbra[1] - s.penumbra[0]:.4f} m; "
          f"max |V - box filter| {err.max():.4f} (bound there {4 * sigma[err.argmax()] + 1e-3:.4f}), "
          f"max |V - box| / sigma where sigma > 0: {(err / np.where(sigma > 0, sigma, np.inf)).max():.2f}")
    assert np.all(err <= 4 * sigma + 1e-3), f"V off its box filter by {err.max():.4f}"
    assert (sigma == 0).sum() > 0.8 * len(sigma)  # most texels are wholly lit or shadowed: exact

    row = np.abs(xz[:, 0] - s.x_edge) < 1e-3 * t  # the texels the edge halves
    n = int(row.sum())
    assert n >= 15, f"only {n} texels on the edge"
    np.testing.assert_allclose(ref[row], 0.5, atol=1e-4)  # the closed form: half the square lit
    sig = float(sigma[row].max())
    print(f"edge row: {n} texels, mean V {v[row].mean():.4f} (bound 0.5 +- {4 * sig / math.sqrt(n) + 1e-3:.4f}), "
          f"V in [{v[row].min():.4f}, {v[row].max():.4f}] (bound 0.5 +- {4 * sig + 1e-3:.4f}), D {np.unique(s.mask[j[row], i[row], 1])}, "
          f"W {s.mask[j[row], i[row], 2].mean():.4f} texels (closed form {(s.penumbra[1] - s.penumbra[0]) / t:.4f})")
    assert abs(v[row].mean() - 0.5) <= 4 * sig / math.sqrt(n) + 1e-3
    uv = s.chart.uv(xz[row])
    vis, _ = _decoded(s.mask, uv, 1.0)
    assert np.all(np.abs(vis - 0.5) <= 4 * sig + 1 / 510)
    assert np.all(np.abs(s.mask[j[row], i[row], 1]) < 1e-3)  # the boundary through the centre
    lsb = 2 * sunmask.SDF_RANGE / 255 / 2  # half a step of the RG8 distance, texels
    w_true = (s.penumbra[1] - s.penumbra[0]) / t
    for aa, bound in ((1.0, 1.5 * lsb / 1.0 + 0.005), (1 / MAGNIFY, 1.5 * lsb / max(w_true - 2 * lsb, 1 / MAGNIFY) + 0.005)):
        _, dist = _decoded(s.mask, uv, aa)
        print(f"decoded distance at the edge texels, aa {aa:.4f}: {np.unique(dist.round(5))} (bound 0.5 +- {bound:.4f})")
        assert np.all(np.abs(dist - 0.5) <= bound)

    x = s.x_edge + np.linspace(-2.0, 2.0, 4 * 64 + 1) * t  # 64 samples per texel, 2 texels each side
    for z in (-1.3, 0.05, 0.9, 2.1):
        uv = s.chart.uv(np.c_[x, np.full_like(x, z)])
        vis, dist = _decoded(s.mask, uv, 1 / MAGNIFY)
        cv, cd = (_crossing(x, m) - s.x_edge for m in (vis, dist))
        print(f"z {z:+.2f}: 1/2 crossing - x_e: visibility {cv / t:+.4f} texels (bound 1/2), distance {cd / t:+.4f} (bound 1/4)")
        assert abs(cd) <= t / 4 and abs(cv) <= t / 2


@pytest.mark.parametrize("name", ["sharp", "soft"])
def test_mask_magnified_16x_does_not_ring(slabs, name):
    """Both encodings sampled 16 times per texel (aa = 1/16 texel) along a line across the edge
    (perpendicular) and along one crossing it at 35 degrees, 4 texels each side of x_e:
      in [0, 1]; monotone along the perpendicular line (1e-6 float slack) for both, along the
      oblique one for distance (1e-6) and visibility (one 8-bit step, 1/255: the line also crosses
      rows whose V differ by Monte Carlo noise);
      no ringing: beyond the penumbra + 1.5 texels (a texel's square + the bilinear reach) both
      equal the closed form, 0 or 1, to 1e-6;
      mean |mask - closed form| along the perpendicular line: the distance encoding below
        sharp: (1/(2 SUBDIV) texel, the boundary's sub-cell rounding, + 0.1875 x 1/16 texel, the
        smoothstep's area off a step over a 1/16 ramp, + SDF_RANGE/255 texel, the RG8 rounding) /
        the line's 8 texels = 0.0186;
        soft: the smoothstep's mean departure from the disk's S over the penumbra (computed here
        from both closed forms) x the penumbra's share of the line + 0.003 for the 8-bit D and W;
      and below the visibility encoding's (its bilinear ramp is a texel wide: ~texel/4 / 8 texels
      = 0.031 on a sharp edge)."""
    s = slabs(name)
    t = s.chart.metres
    reach = 4 * t
    lo, hi = s.penumbra
    far = 0.5 * (hi - lo) + 1.5 * t
    n = int(2 * 4 * MAGNIFY) + 1
    results = {}
    for angle in (0.0, 35.0):
        c, sn = math.cos(math.radians(angle)), math.sin(math.radians(angle))
        tt = np.linspace(-reach, reach, n) / c  # the x span is the same on both lines
        x, z = s.x_edge + tt * c, 0.2 + tt * sn
        uv = s.chart.uv(np.c_[x, z])
        ref = s.exact(x)
        raw = bilinear(s.mask, uv)[:, 0]
        vis, dist = _decoded(s.mask, uv, 1 / MAGNIFY)
        assert np.all((raw >= 0) & (raw <= 1))
        for label, m in (("visibility", vis), ("distance", dist)):
            assert np.all((m >= 0) & (m <= 1)), label
            outside = np.abs(x - 0.5 * (lo + hi)) > far
            assert np.abs(m - ref)[outside].max() <= 1e-6, f"{label} rings beyond the penumbra"
            slack = 1 / 255 if (angle and label == "visibility") else 1e-6
            step = np.diff(m).min()
            assert step >= -slack, f"{label} not monotone along the {angle}-degree line: a step of {step:.2e}"
            results[(angle, label)] = (float(np.abs(m - ref).mean()), float(step))
    print(f"\n{name}: texel {t:.3f} m, penumbra {(hi - lo) / t:.2f} texels; mean |err|, smallest step: "
          + ", ".join(f"{a:.0f} deg {k}: {e:.4f}, {d:+.1e}" for (a, k), (e, d) in results.items()))
    e_vis, e_dist = results[(0.0, "visibility")][0], results[(0.0, "distance")][0]
    if name == "sharp":
        bound = (1 / (2 * sunmask.SUBDIV) + 0.1875 / MAGNIFY + sunmask.SDF_RANGE / 255) / 8
    else:
        tq = np.linspace(0, 1, 2001)  # across the penumbra, shadowed end to lit end
        u = 1 - 2 * tq  # the chord's offset: the disk hidden (u = 1) to whole (u = -1)
        departure = np.abs(tq * tq * (3 - 2 * tq) - (np.arccos(u) - u * np.sqrt(1 - u * u)) / np.pi).mean()
        bound = departure * (hi - lo) / (2 * reach) + 0.003
    print(f"{name}: distance mean |err| {e_dist:.4f} (bound {bound:.4f}), visibility {e_vis:.4f}")
    assert e_dist < bound
    assert e_dist < e_vis


# ---------------------------------------------------------------- the sun below the horizon
def test_sun_below_the_horizon(tmp_path, ctx):
    """A sun 11.5 degrees below the horizon over a floor under a sky: the bake is finite, the mask
    0 on the floor (every sun ray is below its horizon: V = 0, D = -SDF_RANGE, both decodings 0),
    the floor's _nosun maps equal the full ones (the sun's share is zero; tolerance half-float
    rounding, 2^-11 relative), and the "ad+sun" shot equals "ad" to 1e-6 of the image's maximum
    (same maps, + a sun term whose max(0, n.l) is 0: only float rounding may differ)."""
    path = write_scene(tmp_path / "below", {"floor": quad([0, 0, 0], [6, 6], 1, "floor")},
                       _sun((0.3, -0.2, 0.93), 0.53) + "[sky]\nradiance = [0.3, 0.35, 0.5]\n" + _bake_toml(64)
                       + _camera("a", (0.5, 2.0, 2.0), (0, 0, 0)))
    scene, b = _bake(path)
    assert scene.sun.direction[1] < 0 and b.has_sun_layer
    for name, img in [*b.maps.items(), ("sh", b.sh), ("sh_nosun", b.sh_nosun)]:
        assert np.isfinite(img).all(), name
    chart = Chart(scene, b.atlas, b.size, 0)
    g = np.linspace(-2.7, 2.7, 19)
    uv = chart.uv(np.stack(np.meshgrid(g, g), -1).reshape(-1, 2))
    mask = bilinear(b.maps["sun_mask"], uv)
    vis, dist = _decoded(b.maps["sun_mask"], uv, 1 / MAGNIFY)
    assert np.all(mask[:, 0] == 0) and np.all(vis == 0) and np.all(dist == 0)
    worst = {}
    for name in shading.MODE_MAPS[Base.AD] + ("irradiance", "ambient_unfiltered", "directional_unfiltered"):
        full, nosun = b.maps[name][b.valid], b.maps[name + "_nosun"][b.valid]
        np.testing.assert_allclose(nosun, full, rtol=2.0 ** -11, atol=1e-7, err_msg=name)
        worst[name] = float(np.abs(nosun - full).max())
    np.testing.assert_allclose(b.sh_nosun, b.sh, rtol=2.0 ** -11, atol=1e-7)
    cam = scene.camera("a")
    ad = render_linear(scene, b, cam, size=(64, 48), ssaa=2, ctx=ctx, options=_exactly(scene, "ad"))
    layer = render_linear(scene, b, cam, size=(64, 48), ssaa=2, ctx=ctx, options=_exactly(scene, "ad+sun"))
    diff = float(np.abs(ad - layer).max())
    print(f"\nmax |nosun - full| per map {worst}; max |ad+sun - ad| {diff:.2e} of {ad.max():.3f}")
    assert np.isfinite(ad).all() and np.isfinite(layer).all() and ad.mean() > 0.05
    _check_images(tmp_path, "below", ad, layer, diff <= 1e-6 * float(ad.max()),
                  f"ad+sun differs from ad by {diff:.3e}")


# ---------------------------------------------------------------- a sun grazing a wall
def test_sun_grazing_a_wall(tmp_path, ctx):
    """A vertical wall facing +x under a sun towards (0, 0.6, 0.8): n.l = 0 exactly, the disk's
    centre on the wall's horizon. The sun's share of the wall's irradiance (full map - _nosun) is
    what the half of the disk above the horizon gives: for a uniform cone of half-angle r around l,
    n perpendicular to l, E_half = E / (pi sin^2 r) x integral over the cone of max(0, n.w) dw
    = E (r - sin r cos r) / (pi sin^2 r) (~ E 2r / (3 pi)); and every sun ray above the horizon
    has n.w <= sin r, so any estimate is <= E sin r x 2 / (1 + cos r) (the estimator's weight).
    Tolerances: per wall point 0 <= dE <= E sin r 2 / (1 + cos r), +- 2^-11 x E_full (the two
    half-float maps' rounding); the wall's mean dE = E_half to that rounding + 3% (Monte Carlo).
    The wall is Lambert (specularFactor 0), with no normal map, so its "ad" radiance is
    albedo / pi x the pair's irradiance at the normal (the irradiance fit keeps it) and "ad+sun"
    the same from the _nosun pair + albedo / pi E max(0, n.l) mask = + 0: the images differ by
    albedo / pi x dE <= albedo / pi x E sin r on the wall (+ 1e-3 for the 8-bit direction, which
    differs between the two pairs: c x sqrt(3) / 255 x albedo / pi)."""
    albedo = 0.5
    path = write_scene(tmp_path / "wall", {"floor": quad([0, 0, 0], [6, 6], 1, "floor"),
                                           "wall": quad([0, 1, 0], [2, 4], 0, "wall", color=(albedo,) * 3)},
                       _sun((0.0, 0.6, 0.8), 2.0) + "[sky]\nradiance = [0.3, 0.35, 0.5]\n" + _bake_toml()
                       + _camera("a", (4.0, 1.2, 0.5), (0.0, 1.0, 0.0)))
    _lambert(path, {"wall"})
    scene, b = _bake(path)
    wall = [m.name for m in scene.meshes].index("wall")
    n_wall = scene.meshes[wall].normals[0].astype(np.float64)
    assert float(n_wall @ scene.sun.direction) == 0.0 and scene.materials[scene.meshes[wall].material].specular == 0
    for name, img in [*b.maps.items(), ("sh", b.sh), ("sh_nosun", b.sh_nosun)]:
        assert np.isfinite(img).all(), name
    r = math.radians(1.0)
    e_half = E_SUN * (r - math.sin(r) * math.cos(r)) / (math.pi * math.sin(r) ** 2)
    e_max = E_SUN * math.sin(r) * 2 / (1 + math.cos(r))
    chart = Chart(scene, b.atlas, b.size, wall, axes=(1, 2))
    yy, zz = np.meshgrid(np.linspace(0.15, 1.85, 12), np.linspace(-1.85, 1.85, 24))
    uv = chart.uv(np.c_[yy.ravel(), zz.ravel()])
    full = bilinear(b.maps["irradiance"], uv)
    de = full - bilinear(b.maps["irradiance_nosun"], uv)
    rounding = 2.0 ** -11 * float(full.max())
    print(f"\nwall: sun irradiance mean {de.mean():.5f} in [{de.min():.5f}, {de.max():.5f}]; closed form {e_half:.5f}, "
          f"bound {e_max:.5f}, half-float rounding {rounding:.5f}")
    assert np.all(de >= -rounding) and np.all(de <= e_max + rounding)
    assert abs(de.mean() - e_half) <= rounding + 0.03 * e_half

    cam = scene.camera("a")
    size = (64, 48)
    ad = render_linear(scene, b, cam, size=size, ssaa=2, ctx=ctx, options=_exactly(scene, "ad"))
    layer = render_linear(scene, b, cam, size=size, ssaa=2, ctx=ctx, options=_exactly(scene, "ad+sun"))
    assert np.isfinite(ad).all() and np.isfinite(layer).all()
    rays = pixel_rays(View.from_camera(cam), size)
    t_hit = -cam.position[0] / rays[..., 0]  # the wall's plane x = 0
    hit = cam.position + t_hit[..., None] * rays
    on = (t_hit > 0) & (np.abs(hit[..., 1] - 1.0) < 0.85) & (np.abs(hit[..., 2]) < 1.85)  # a margin of a pixel and more
    assert on.sum() > 200
    diff = np.abs(ad - layer)[on]
    tol = albedo / math.pi * E_SUN * math.sin(r) + 1e-3
    print(f"wall pixels {on.sum()}: ad {ad[on].mean():.4f}, ad+sun {layer[on].mean():.4f}, max |diff| {diff.max():.5f} "
          f"(tolerance {tol:.5f}; albedo/pi E_half = {albedo / math.pi * e_half:.5f})")
    _check_images(tmp_path, "wall", ad, layer, diff.max() <= tol, f"the wall's ad+sun differs from ad by {diff.max():.5f}")


# ---------------------------------------------------------------- no sun, no layer
def test_scene_without_a_sun_has_no_layer(tmp_path, ctx):
    """A closed room lit by a point light: no sun_mask.exr and no _nosun file in the bake folder,
    Bake.has_sun_layer False, default_variant "ad", a Renderer in ad+sun a DirlightError that
    says why, `dirlight shot --mode ad+sun` exit status 2 with one error line, and the shot
    without a mode bit for bit the shot with --mode ad (the same variant)."""
    from baker.errors import DirlightError
    from viewer.options import FrameOptions
    from viewer.renderer import Renderer

    path = write_scene(tmp_path / "room", {"room": box([0, 1.5, 0], [6, 3, 6], "room", inward=True)},
                       _bake_toml(16) + _camera("a", (2, 1.5, 2), (-1, 1, -1)))
    add_point_light(path.parent / "scene.glb", [0, 2, 0], 20.0)
    scene, b = _bake(path)  # into the default folder, where the CLI looks (its settings: the same key)
    assert scene.sun is None and len(scene.lights) == 1
    files = sorted(p.name for p in b.folder.iterdir())
    assert "sun_mask.exr" not in files and not [f for f in files if "nosun" in f], files
    assert not b.has_sun_layer and b.sh_nosun is None and b.probes.sun_sh is None
    assert str(default_variant(scene)) == "ad"
    with pytest.raises(DirlightError, match=r"has no \[sun\] for the sun layer"):
        Renderer(ctx, scene, b, FrameOptions.for_scene(scene, Variant.parse("ad+sun")))
    with pytest.raises(DirlightError, match=r"has no \[sun\] for the sun layer"):
        render_linear(scene, b, scene.camera("a"), size=(16, 12), ssaa=1, ctx=ctx, options=_exactly(scene, "ad+sun"))

    def shot(name: str, *mode: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "dirlight", "shot", str(path), "--camera", "a", "--out",
                               str(tmp_path / f"{name}.png"), "--size", "40x30", "--ssaa", "1", *mode],
                              capture_output=True, text=True, cwd=REPO, timeout=120)

    bad = shot("bad", "--mode", "ad+sun")
    lines = bad.stderr.splitlines()
    errors = [line for line in lines if line.startswith("dirlight:")]
    print(f"\nad+sun: exit {bad.returncode}, stderr {bad.stderr!r}")
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert len(errors) == 1 and errors[0] == lines[-1] and errors[0].startswith("dirlight: error: ad+sun: "), bad.stderr
    assert errors[0].endswith("has no [sun] for the sun layer"), bad.stderr
    assert not (tmp_path / "bad.png").exists() and not (tmp_path / "bad.exr").exists()
    plain, ad = shot("plain"), shot("ad", "--mode", "ad")
    assert plain.returncode == 0 and ad.returncode == 0, plain.stderr + ad.stderr
    a, _ = read_exr(tmp_path / "plain.exr")
    c, _ = read_exr(tmp_path / "ad.exr")
    assert a.shape == (30, 40, 3) and a.max() > 0 and np.isfinite(a).all()
    same = a.tobytes() == c.tobytes()
    same_png = np.array_equal(np.asarray(Image.open(tmp_path / "plain.png")), np.asarray(Image.open(tmp_path / "ad.png")))
    _check_images(tmp_path, "nomode", a, c, same and same_png, "the shot without a mode is not the --mode ad shot")


# ---------------------------------------------------------------- where the pair is exact
def test_layer_images_agree_with_the_pair_where_the_pair_is_exact(tmp_path, ctx):
    """A Lambert floor (specularFactor 0, no normal map) lit only by the sun (no sky, bounces 0),
    30 degrees from the zenith; the camera sees only floor, all of it in full sun.
      The layer: E albedo / pi n.l x mask, mask 1 (D clamped at +SDF_RANGE, V = 1) and the _nosun
        pair 0 (nothing but the sun): the closed form E albedo / pi cos(30 deg) per channel to 1e-5
        relative (float32 shading; the maps' half floats do not enter).
      The pair holds a single (0.53-degree) delta direction exactly (the irradiance fit keeps E at
        the normal); the viewer reads it as halves and an 8-bit direction: "ad" = "ad+sun" to
        2 x 2^-11 (a and c rounded) + sqrt(3) / 255 / cos(30 deg) (the direction's 8-bit rounding
        moves n.d by sqrt(3) / 255 at most) = 0.0089 relative, in both mask encodings."""
    a = math.radians(30.0)
    albedo = np.array([0.6, 0.5, 0.4])
    e_sun = np.array([3.0, 2.5, 2.0])
    path = write_scene(tmp_path / "lambert", {"floor": quad([0, 0, 0], [6, 6], 1, "floor", color=tuple(albedo))},
                       f"[sun]\ndirection = [{math.sin(a)}, {math.cos(a)}, 0.0]\nirradiance = {e_sun.tolist()}\n"
                       "angular_diameter_deg = 0.53\n" + _bake_toml(64) + _camera("a", (0.3, 2.0, 0.8), (0, 0, 0)))
    _lambert(path, {"floor"})
    scene, b = _bake(path)
    for name in ("ambient_nosun", "directional_nosun", "irradiance_nosun"):
        assert np.abs(b.maps[name]).max() < 1e-6, name
    cam = scene.camera("a")
    want = e_sun * albedo / math.pi * math.cos(a)
    ad = render_linear(scene, b, cam, size=(48, 36), ssaa=2, ctx=ctx, options=_exactly(scene, "ad"))
    pair_tol = 2 * 2.0 ** -11 + math.sqrt(3) / 255 / math.cos(a)
    for encoding in ("distance", "visibility"):
        layer = render_linear(scene, b, cam, size=(48, 36), ssaa=2, ctx=ctx,
                              options=_exactly(scene, "ad+sun", sun_mask=encoding))
        closed = float(np.abs(layer / want - 1).max())
        pair = float(np.abs(ad / layer - 1).max())
        print(f"\n{encoding}: max |ad+sun / closed form - 1| {closed:.2e} (tolerance 1e-5); "
              f"max |ad / ad+sun - 1| {pair:.2e} (tolerance {pair_tol:.4f})")
        _check_images(tmp_path, f"closed_{encoding}", layer, np.broadcast_to(want, layer.shape).astype(np.float32),
                      closed <= 1e-5, f"the layer is off the closed form by {closed:.2e}")
        _check_images(tmp_path, f"pair_{encoding}", ad, layer, pair <= pair_tol, f"ad is off ad+sun by {pair:.2e}")


# ---------------------------------------------------------------- GLSL against numpy
SIZE = 32
N = SIZE * SIZE
PROBE = """#version 330 core
#include "include/common.glsl"
#if defined VERTEX_SHADER
void main() { gl_Position = vec4(fullscreen_position(gl_VertexID), 0.0, 1.0); }
#elif defined FRAGMENT_SHADER
#if defined PROBE_MASK_DISTANCE
#define SUN_DISTANCE 1
#endif
#include "include/shading.glsl"
#include "include/sun.glsl"
uniform sampler2D u_in0;
uniform sampler2D u_in1;
uniform sampler2D u_in2;
uniform sampler2D u_in3;
uniform sampler2D u_in4;
uniform sampler2D u_in5;
uniform sampler2D u_mask;
uniform vec2 u_mask_size;
uniform int u_ramp;
out vec4 f_out;
void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
#if defined PROBE_SUN_LIGHT
    // i0 = (n0, roughness), i1 = (n, metallic), i2 = (v, spec.r), i3 = (albedo, specular), i4 = (l, spec.g), i5 = (E, spec.b)
    vec4 i0 = texelFetch(u_in0, p, 0), i1 = texelFetch(u_in1, p, 0), i2 = texelFetch(u_in2, p, 0);
    vec4 i3 = texelFetch(u_in3, p, 0), i4 = texelFetch(u_in4, p, 0), i5 = texelFetch(u_in5, p, 0);
    Surface s = make_surface(i0.xyz, i1.xyz, i2.xyz, i3.rgb, i0.w, i1.w, i3.a, vec3(i2.w, i4.w, i5.w));
    f_out = vec4(sun_light(s, i4.xyz, i5.rgb), 1.0);
#else
    // every 2 x 2 pixel quad reads one texel centre (its derivatives, so fwidth, are 0); with
    // u_ramp, x moves 1/8 texel per pixel from texel 0's centre at pixel 3
    vec2 q = vec2(p / 2) + 0.5;
    if (u_ramp == 1)
        q.x = (gl_FragCoord.x + 0.5) / 8.0;
    f_out = vec4(sun_mask(u_mask, q / u_mask_size), 0.0, 0.0, 1.0);
#endif
}
#endif
"""


def _unit(rng, n=N) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _f32(a) -> np.ndarray:
    return np.asarray(a, np.float32).astype(np.float64)


def _mask_texture(ctx, data: np.ndarray):
    """(h, w, c) uint8 -> the mask as the viewer uploads it: unorm 8-bit, LINEAR, CLAMP_TO_EDGE."""
    import moderngl

    h, w, c = data.shape
    tex = ctx.texture((w, h), c, np.ascontiguousarray(data, np.uint8).tobytes(), dtype="f1")
    tex.filter = (moderngl.LINEAR, moderngl.LINEAR)
    tex.repeat_x = tex.repeat_y = False
    return tex


def test_sun_shading_glsl_matches_numpy(ctx, tmp_path):
    """sun_light (shaders/include/shading.glsl) against viewer.shading.shade_sun (mask 1) over
    random normals, views and lights (a third below the horizon), roughness down to 0.045,
    metallic, specular factor and colour: per value to 3e-3 of max(|want|, 1e-2) (float32 GGX,
    as tests/test_shading.py). sun_mask (shaders/include/sun.glsl) against baker.sunmask's
    decoders: each 2 x 2 pixel quad reads one random texel centre (fwidth 0: w = max(W, AA_MIN)),
    to 1e-5 (float32 of k / 255 and the smoothstep, divided by widths >= AA_MIN); and a ramp of
    D magnified 8 times, whose 8-bit steps per pixel make every filtered value an exact byte,
    against decode_distance with aa = fwidth(D) computed from the same bytes, to 1e-4."""
    mr = MicroRender(ctx, tmp_path, PROBE, SIZE)
    made = []
    try:
        rng = np.random.default_rng(13)
        n0 = _unit(rng)
        n = shading._normalize(n0 + 0.4 * _unit(rng), n0)
        v = shading._normalize(n + 0.9 * _unit(rng), n)
        light = shading._normalize(n + 3.0 * _unit(rng), n)  # a third below the horizon
        light[:32] = shading._normalize(np.cross(n[:32], _unit(rng, 32)), n[:32])  # on the horizon
        rough = rng.uniform(0.15, 1.0, N)
        rough[:64] = np.linspace(0.045, 0.15, 64)
        metal = rng.uniform(0, 1, N)
        metal[64:192] = 0.0
        metal[192:256] = 1.0
        spec = np.where(np.arange(N) < N // 2, 1.0, rng.uniform(0, 1, N))
        spec_color = np.where((np.arange(N) < N // 2)[:, None], 1.0, rng.uniform(0, 3, (N, 3)))
        albedo = rng.uniform(0, 1, (N, 3))
        e = rng.uniform(0, 4, (N, 3))
        n0, n, v, light, rough, metal, spec, spec_color, albedo, e = map(
            _f32, (n0, n, v, light, rough, metal, spec, spec_color, albedo, e))
        gl = mr.run("SUN_LIGHT", [np.c_[n0, rough], np.c_[n, metal], np.c_[v, spec_color[:, 0]], np.c_[albedo, spec],
                                  np.c_[light, spec_color[:, 1]], np.c_[e, spec_color[:, 2]]])[:, :3]
        want = shading.shade_sun(albedo, metal, rough, n, v, light, e, np.ones(N), specular_factor=spec,
                                 specular_color=spec_color)
        err = np.abs(gl - want) / np.maximum(np.abs(want), 1e-2)
        below = np.sum(n * light, 1) < -1e-3  # clearly below (the 32 on the horizon may round either way)
        print(f"\nsun_light: max relative error {err.max():.2e} (tolerance 3e-3); {below.sum()} lights below the horizon")
        assert np.isfinite(gl).all() and err.max() < 3e-3
        assert below.sum() > 100 and np.all(gl[below] == 0) and np.all(want[below] == 0)

        def mask(name: str, data: np.ndarray, ramp: int) -> np.ndarray:
            tex = _mask_texture(ctx, data)
            made.append(tex)

            def setup(prog):
                tex.use(6)
                set_uniforms(prog, {"u_mask": 6, "u_mask_size": np.array(data.shape[1::-1], np.float32), "u_ramp": ramp})

            return mr.run(name, [], setup)[:, 0].reshape(SIZE, SIZE)

        py, px = np.mgrid[0:SIZE, 0:SIZE]
        texels = rng.integers(0, 256, (SIZE // 2, SIZE // 2, 2)).astype(np.uint8)
        texels[:4, :, 1] = rng.integers(0, 3, (4, SIZE // 2))  # hardly any penumbra: w = AA_MIN or one W step
        texels[4:6, :, 0] = rng.integers(124, 132, (2, SIZE // 2))  # D near 0: the ramp's middle
        seen = texels[py // 2, px // 2].astype(np.float64) / 255.0
        got_d = mask("MASK_DISTANCE", texels, 0)
        want_d = sunmask.decode_distance(seen[..., 0], seen[..., 1], 0.0)
        got_v = mask("MASK_VISIBILITY", texels[..., :1], 0)
        want_v = sunmask.decode_visibility(seen[..., 0])
        mid = (want_d > 0.01) & (want_d < 0.99)
        print(f"sun_mask, one texel per quad: distance max error {np.abs(got_d - want_d).max():.2e} ({mid.sum()} values "
              f"inside the ramp), visibility {np.abs(got_v - want_v).max():.2e} (tolerance 1e-5)")
        assert mid.sum() > 20
        assert np.abs(got_d - want_d).max() < 1e-5 and np.abs(got_v - want_v).max() < 1e-5

        width = 4  # texels along x: pixels 3..27 lie between texel 0's and texel 3's centres
        slope = rng.choice([8, 16, 24, 32], SIZE // 2)  # bytes per texel: slope / 8 per pixel
        base = np.round(127 - 1.5 * slope + rng.uniform(-4, 4, SIZE // 2)).astype(int)  # crossing D = 0 mid-ramp
        ramp_bytes = base[:, None] + slope[:, None] * np.arange(width)[None]
        w_bytes = np.where(np.arange(SIZE // 2) % 3 == 0, 0, rng.integers(0, 12, SIZE // 2))  # W = 0: w = fwidth
        ramp = np.stack([ramp_bytes, np.broadcast_to(w_bytes[:, None], ramp_bytes.shape)], -1).astype(np.uint8)
        got = mask("MASK_DISTANCE", ramp, 1)
        tx = np.clip((px - 3) / 8.0, 0, width - 1)  # texel coordinate, clamped to the edge texels
        i0 = np.minimum(np.floor(tx).astype(int), width - 2)
        f = tx - i0
        row = py // 2
        d_unorm = ((1 - f) * ramp_bytes[row, i0] + f * ramp_bytes[row, i0 + 1]) / 255.0
        assert np.allclose(d_unorm * 255, np.round(d_unorm * 255))  # exact bytes: no filter rounding
        d = (d_unorm * 255 - 127) / 127 * sunmask.SDF_RANGE
        aa = np.repeat(np.abs(d[:, 1::2] - d[:, 0::2]), 2, axis=1)  # fwidth: |dFdx| within the quad, dFdy = 0
        want = sunmask.decode_distance(d_unorm, w_bytes[row] / 255.0, aa)
        mid = (want > 0.01) & (want < 0.99)
        print(f"sun_mask, D ramp: max error {np.abs(got - want).max():.2e} (tolerance 1e-4), {mid.sum()} values inside the ramp, "
              f"fwidth {np.unique(aa.round(4))} texels")
        assert mid.sum() > 20 and np.abs(got - want).max() < 1e-4
    finally:
        mr.release()
        for tex in made:
            tex.release()


# ---------------------------------------------------------------- probes
def test_probe_sun_visibility(slabs):
    """The slab scene's probe grid (1 m, two layers under the slab): a probe sees the whole disk
    (sun_visibility 1, exactly: every ray misses) where the cone of rays from it passes the slab's
    edge, none (0, exactly) where the whole cone meets the slab's underside, and in between the
    closed form to 4 / 32 (4 sigma of 256 rays, sigma <= 1/32); the sun's SH at a fully lit probe is
    the delta's E Y_lm(l) to 2e-3 E (the disk's 1-degree radius: 1 - 2 / (1 + cos r) and the
    basis's curvature over the cone, both < 1e-3), 0 at a shadowed one. ProbeGrid.layer(True) is
    (sh - sun_sh, sun_visibility), layer(False) (sh, None)."""
    s = slabs("centre")
    grid = s.bake.probes
    assert grid.sun_sh is not None and grid.sun_visibility.shape == grid.sh.shape[:3]
    p = grid.positions().reshape(-1, 3)
    vis = grid.sun_visibility.reshape(-1).astype(np.float64)
    sun_sh = grid.sun_sh.reshape(-1, 9, 3).astype(np.float64)
    rise = s.height - p[:, 1]
    assert np.all(rise > 0.1), "every probe is under the slab's height"
    # where the ray towards the disk's near and far rims meets the underside's height
    x_lo, x_hi = p[:, 0] + rise * math.tan(s.a - s.r), p[:, 0] + rise * math.tan(s.a + s.r)
    shadowed = (x_lo > SLAB_X0 + 0.01) & (x_hi < -0.01)
    lit = x_lo > 0.01
    partial = ~shadowed & ~lit
    print(f"\nprobes: {len(p)}, {shadowed.sum()} shadowed (visibility {np.unique(vis[shadowed])}), {lit.sum()} lit "
          f"({np.unique(vis[lit])}), {partial.sum()} in a penumbra")
    assert shadowed.sum() >= 10 and lit.sum() >= 10
    assert np.all(vis[shadowed] == 0) and np.all(vis[lit] == 1)
    if partial.any():
        ref = disk_visible(p[partial, 0], rise[partial], s.a, s.r)  # the edge is rise above the probe
        assert np.all(np.abs(vis[partial] - ref) <= 4 / 32)
    delta = sh.project_delta(np.asarray(s.scene.sun.direction, np.float64), np.full(3, E_SUN))
    err_lit = np.abs(sun_sh[lit] - delta).max()
    print(f"sun SH at lit probes: max |sun_sh - E Y(l)| {err_lit:.2e} (tolerance {2e-3 * E_SUN:.1e}); "
          f"at shadowed ones {np.abs(sun_sh[shadowed]).max():.1e}")
    assert err_lit <= 2e-3 * E_SUN and np.all(sun_sh[shadowed] == 0)
    coeffs, visibility = grid.layer(True)
    np.testing.assert_array_equal(coeffs, grid.sh - grid.sun_sh)
    assert visibility is grid.sun_visibility
    coeffs, visibility = grid.layer(False)
    assert coeffs is grid.sh and visibility is None
