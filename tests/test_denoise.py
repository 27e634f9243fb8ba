"""The Open Image Denoise filter of the gathered light (baker/denoise.py, `[bake] denoise = "oidn"`).

A denoiser fails across chart borders, on thin bright lines and on hard shadow edges. Each case is
a generated scene with a closed form (a convex box under a sky of zenith-horizon gradient; a
floor under parallel roof rectangles, lit by a uniform sky through what the roofs leave open:
E = pi L (1 - sum of the roofs' view factors), exact), baked with one gather pass at a few
samples with the chart filter and with OIDN, and the OIDN bake's rel. MAE against the closed form
over the case's texels must be within the chart-filtered bake's. The closed forms carry no
noise; what separates a bake's map from its true error is the map's storage, half floats
(relative rounding 2^-11 per value), so each comparison allows 2 x 2^-11 (both bakes' rounding).
Then the chart isolation itself, the bad input (an unknown denoiser, "oidn" without pyoidn) and
the study. The tests that bake or run the command line are marked slow (docs/tests.md).
"""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scenegen import box, quad, write_scene

from baker.bake import bake, resolve_config
from baker.bakefolder import read_bake
from baker.extras import installed
from baker.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
HALF = 2.0 ** -11  # a half float's relative rounding: the bake folder's maps
SLACK = 2 * HALF  # two bakes' maps compared, each within HALF of what it baked
LUMA = np.array([0.2126, 0.7152, 0.0722])
CAMERA = '[[camera]]\nname = "a"\nposition = [0, 3, 6]\ntarget = [0, 0, 0]\n'
needs_oidn = pytest.mark.skipif(not installed("denoise"), reason="pyoidn (the [denoise] extra) is not installed")


# ---------------------------------------------------------------- closed forms
def _corner(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """View factor from a point to the rectangle [0, a] x [0, b] in a parallel plane at unit
    height, one corner straight above it (Howell's catalogue, B-3), odd in a and in b."""
    sa, sb = np.sqrt(1 + a * a), np.sqrt(1 + b * b)
    return (a / sa * np.arctan(b / sa) + b / sb * np.arctan(a / sb)) / (2 * np.pi)


def view_factor(points: np.ndarray, rect: tuple[float, float, float, float], height: float) -> np.ndarray:
    """points (n, 3) on the floor y = 0 facing up -> (n,) view factor of the rectangle x in
    [x0, x1], z in [z0, z1] at y = height facing down (superposition of four corners)."""
    x0, x1, z0, z1 = rect
    px, pz = points[:, 0], points[:, 2]
    f = 0.0
    for x, sx in ((x1, 1), (x0, -1)):
        for z, sz in ((z1, 1), (z0, -1)):
            f = f + sx * sz * _corner((x - px) / height, (z - pz) / height)
    return f


def test_the_view_factor_is_the_cosine_weighted_fraction_of_the_hemisphere():
    """The closed form against counting cosine-distributed directions through the rectangle."""
    rng = np.random.default_rng(0)
    u1, u2 = rng.random(400_000), rng.random(400_000)
    r, phi = np.sqrt(u1), 2 * np.pi * u2
    d = np.stack([r * np.cos(phi), np.sqrt(1 - u1), r * np.sin(phi)], 1)  # cosine-weighted about +y
    p = np.array([[0.3, 0.0, -0.2]])
    rect, h = (-0.5, 0.05, -3.0, 1.0), 0.4
    hit = p + d * (h / d[:, 1:2])
    inside = (hit[:, 0] > rect[0]) & (hit[:, 0] < rect[1]) & (hit[:, 2] > rect[2]) & (hit[:, 2] < rect[3])
    counted = inside.mean()
    assert abs(view_factor(p, rect, h)[0] - counted) < 4 * math.sqrt(counted * (1 - counted) / len(d))
    assert abs(view_factor(p, (-1e6, 1e6, -1e6, 1e6), h)[0] - 1) < 1e-5


# ---------------------------------------------------------------- the bakes
def _bake(path: Path, denoise: str, samples: int, name: str = ""):
    scene = load_scene(path)
    cfg = resolve_config(scene, samples=samples, bounces=0, workers=1, denoise=denoise)
    out = path.parent / f"{name or denoise}.bake"
    return scene, read_bake(bake(scene, cfg, out=out, log=lambda m: None))


def texel_points(scene, b, mesh: int) -> tuple[np.ndarray, np.ndarray]:
    """The valid texels of mesh `mesh` whose centre lies inside one of its triangles in the
    lightmap (where the bake samples the centre itself) -> (flat texel indices (n,), world
    positions of the centres (n, 3))."""
    w, h = b.size
    am = b.atlas[mesh]
    pos = scene.meshes[mesh].positions[am.vmap].astype(np.float64)
    uv = am.uv1.astype(np.float64) * [w, h] - 0.5  # texel coordinates
    index, points = [], []
    for tri in am.indices:
        a, bb, c = uv[tri]
        lo, hi = np.floor(np.minimum(np.minimum(a, bb), c)).astype(int), np.ceil(np.maximum(np.maximum(a, bb), c)).astype(int)
        ys, xs = np.mgrid[lo[1] : hi[1] + 1, lo[0] : hi[0] + 1]
        q = np.stack([xs.ravel(), ys.ravel()], 1).astype(np.float64)
        m = np.array([bb - a, c - a]).T
        lam = np.linalg.solve(m, (q - a).T).T
        bary = np.stack([1 - lam.sum(1), lam[:, 0], lam[:, 1]], 1)
        inside = (bary > 1e-6).all(1) & (q[:, 0] >= 0) & (q[:, 0] < w) & (q[:, 1] >= 0) & (q[:, 1] < h)
        index.append((q[inside, 1] * w + q[inside, 0]).astype(np.int64))
        points.append(bary[inside] @ pos[tri])
    index, points = np.concatenate(index), np.concatenate(points)
    keep = b.valid.reshape(-1)[index]
    _, first = np.unique(index[keep], return_index=True)
    return index[keep][first], points[keep][first]


def rel_mae(b, index: np.ndarray, expected: np.ndarray) -> float:
    """Σ|Y - Y_ref| / Σ Y_ref of the bake's irradiance map at flat texel indices against the
    expected irradiance (n, 3)."""
    y = b.maps["irradiance"].reshape(-1, 3)[index] @ LUMA
    y_ref = expected @ LUMA
    return float(np.abs(y - y_ref).sum() / y_ref.sum())


# ---------------------------------------------------------------- the chart isolation
def _two_charts(gap: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """labels (40, 60): a 20 x 20 chart 1, `gap` empty texels, a 20 x 20 chart 2, and a 2 x 2
    chart 3 (below MIN_TEXELS); valid: every labelled texel."""
    labels = np.zeros((40, 60), np.int32)
    labels[5:25, 5:25] = 1
    labels[5:25, 25 + gap : 45 + gap] = 2
    labels[30:32, 50:52] = 3
    return labels > 0, labels


def test_every_chart_gets_an_image_filled_from_its_own_texels_alone():
    from baker.denoise import MARGIN, MIN_TEXELS, charts, fill

    valid, labels = _two_charts()
    values = np.repeat(labels.reshape(-1, 1).astype(np.float32), 3, 1)  # each texel: its chart's id
    parts = charts(valid, labels)
    assert len(parts) == 2 and (labels == 3).sum() < MIN_TEXELS  # the 2 x 2 chart is left as it is
    for chart in parts:
        own = values[chart.src[0], 0]
        assert chart.shape == (20 + 2 * MARGIN, 20 + 2 * MARGIN)
        assert (labels.reshape(-1)[chart.src] == own).all() and len(chart.src) == 400
        assert (fill(values, chart) == own).all()  # not one texel of the neighbour, one texel away


@needs_oidn
def test_a_chart_s_denoised_values_do_not_depend_on_its_neighbour():
    """A lit noisy chart one texel from a dark flat one in UV: the dark chart's denoised values are
    the same bit for bit whatever the lit one holds; filtered in one image (as a whole-atlas
    denoiser would), they move with it."""
    from baker.denoise import KEY, _filter_images, charts, denoise_maps

    valid, labels = _two_charts()
    rng = np.random.default_rng(0)
    dark = (labels == 2).reshape(-1)
    outs, whole = [], []
    for level in (0.7, 7.0):
        img = np.zeros((labels.size, 3), np.float32)
        lit = (labels == 1).reshape(-1)
        img[lit] = level * (1 + 0.3 * rng.standard_normal((lit.sum(), 3)))
        img[dark] = 0.03
        (o,), _ = denoise_maps([img], [], charts(valid, labels))
        outs.append(o[dark])
        (w,) = _filter_images([(img.reshape(40, 60, 3) / 0.03, False, KEY)])
        whole.append(w.reshape(-1, 3)[dark] * 0.03)
    assert np.array_equal(outs[0], outs[1])
    assert not np.allclose(whole[0], whole[1], rtol=1e-3, atol=0)


# ---------------------------------------------------------------- the three cases
ZENITH, HORIZON = 1.0, 0.02  # the box's sky: its underside sees the horizon's radiance alone


def _box_scene(folder: Path) -> Path:
    toml = (f"[sky]\nzenith = [{ZENITH}, {ZENITH}, {ZENITH}]\nhorizon = [{HORIZON}, {HORIZON}, {HORIZON}]\n"
            "[bake]\ntexel_density = 8\nbounces = 0\n" + CAMERA)
    return write_scene(folder, {"box": box([0, 2, 0], [2, 2, 2], "box")}, toml)


def _box_expected(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Texel centres on the box (n, 3) -> (E (n,) under L = horizon + (zenith - horizon) max(y, 0):
    pi h on the underside, pi h + (z - h) 2 pi / 3 on the top, pi h + (z - h) 2 / 3 on a side;
    the underside's mask (n,))."""
    c = points - [0, 2, 0]
    axis = np.argmax(np.abs(c), 1)
    up = np.where(axis == 1, np.sign(c[np.arange(len(c)), 1]), 0)
    h, z = HORIZON, ZENITH
    e = np.where(up > 0, np.pi * h + (z - h) * 2 * np.pi / 3, np.where(up < 0, np.pi * h, np.pi * h + (z - h) * 2 / 3))
    return e, up < 0


@pytest.mark.slow
@needs_oidn
def test_the_dark_chart_beside_lit_ones_keeps_its_closed_form(tmp_path):
    """A box under a sky: its underside sees the dim horizon alone (E = pi h, 34x below the top),
    and its chart lies a few texels from the lit sides' in UV. Denoised chart by chart, the
    underside's error is within the chart filter's; the same bake's unfiltered map denoised as
    one image (light free to cross chart borders) is not (the case would see a leak)."""
    from baker.denoise import KEY, _filter_images

    path = _box_scene(tmp_path / "box")
    errors, bakes = {}, {}
    for d in ("none", "chart", "oidn"):
        scene, bakes[d] = _bake(path, d, 32)
        index, points = texel_points(scene, bakes[d], 0)
        e, under = _box_expected(points)
        errors[d] = rel_mae(bakes[d], index[under], np.repeat(e[under, None], 3, 1))
    w, _ = bakes["none"].size
    rows, cols = index // w, index % w
    gap = np.abs(rows[under, None] - rows[None, ~under]).clip(min=np.abs(cols[under, None] - cols[None, ~under])).min()
    assert gap <= 4  # the premise: lit texels within OIDN's reach of the dark chart in UV
    assert errors["oidn"] <= errors["chart"] + SLACK, errors
    none = bakes["none"].maps["irradiance"]
    scale = float(np.mean(none[bakes["none"].valid] @ LUMA))
    (whole,) = _filter_images([(none / scale, False, KEY)])
    y = (whole.reshape(-1, 3)[index[under]] * scale) @ LUMA
    leaked = float(np.abs(y - np.pi * HORIZON).sum() / (np.pi * HORIZON * under.sum()))
    assert leaked > errors["chart"] + SLACK, (leaked, errors)


@pytest.mark.slow
@needs_oidn
def test_the_mirrored_fill_beats_a_dilated_one_where_a_chart_is_all_border(tmp_path, monkeypatch):
    """The box's faces are 16 x 16 texels, every texel near an edge: filled by mirroring their own
    texels, their denoised error is below the error with the margin dilated from the chart
    (baker.post.dilate, which repeats the border texels outwards)."""
    from baker import denoise
    from baker.post import dilate

    def dilated(values: np.ndarray, chart) -> np.ndarray:
        h, w = chart.shape
        img, known = np.zeros((h * w, values.shape[1]), np.float32), np.zeros(h * w, bool)
        img[chart.dst], known[chart.dst] = values[chart.src], True
        return dilate(img.reshape(h, w, -1), known.reshape(h, w), rings=max(h, w))[0]

    path = _box_scene(tmp_path / "box")
    errors = {}
    for name in ("mirrored", "dilated"):
        if name == "dilated":
            monkeypatch.setattr(denoise, "fill", dilated)
        scene, b = _bake(path, "oidn", 32, name)
        index, points = texel_points(scene, b, 0)
        e, under = _box_expected(points)
        errors[name] = rel_mae(b, index[~under], np.repeat(e[~under, None], 3, 1))
    assert errors["mirrored"] <= errors["dilated"] + SLACK, errors


def _roof_scene(folder: Path, roofs: list[tuple[float, float, float, float]], height: float) -> Path:
    """A 3 x 3 m floor at y = 0 under roof rectangles (x0, x1, z0, z1) at `height`, facing down, a
    uniform sky of radiance 1 (the roofs at a quarter of the floor's texel density)."""
    meshes = {"floor": quad([0, 0, 0], [3, 3], 1, "floor")}
    toml = "[sky]\nradiance = [1.0, 1.0, 1.0]\n[bake]\ntexel_density = 8\nbounces = 0\n" + CAMERA
    for i, (x0, x1, z0, z1) in enumerate(roofs):
        meshes[f"roof{i}"] = quad([(x0 + x1) / 2, height, (z0 + z1) / 2], [x1 - x0, z1 - z0], 1, f"roof{i}", sign=-1.0)
        toml += f'[[mesh]]\nname = "roof{i}"\ntexel_scale = 0.25\n'
    return write_scene(folder, meshes, toml)


ROOF_CASES = {
    # a slit 0.1 m wide in a roof 0.1 m above the floor: a bright line about 1.5 texels wide, 100x
    # its surroundings
    "thin bright line": ([(-3.0, -0.05, -3.0, 3.0), (0.05, 3.0, -3.0, 3.0)], 0.1),
    # a roof's edge 0.05 m above the floor: the sky's shadow goes from 4% to 96% within one texel
    "hard shadow edge": ([(-3.0, 0.0, -3.0, 3.0)], 0.05),
}


@pytest.mark.slow
@needs_oidn
@pytest.mark.parametrize("case", list(ROOF_CASES))
def test_a_thin_line_and_a_hard_edge_keep_within_the_chart_filter_s_error(tmp_path, case):
    """E = pi (1 - the roofs' view factors) on the floor's texels within 3 texels of the line or
    edge (x = 0): the OIDN bake's rel. MAE there within the chart-filtered bake's."""
    roofs, height = ROOF_CASES[case]
    path = _roof_scene(tmp_path / "roof", roofs, height)
    errors = {}
    for d in ("chart", "oidn"):
        scene, b = _bake(path, d, 32)
        index, points = texel_points(scene, b, 0)
        near = np.abs(points[:, 0]) < 3.2 / 8  # the texel centres 1, 2 and 3 texels (1/8 m) from x = 0
        e = np.pi * (1 - sum(view_factor(points, r, height) for r in roofs))
        errors[d] = rel_mae(b, index[near], np.repeat(e[near, None], 3, 1))
    assert errors["oidn"] <= errors["chart"] + SLACK, errors


# ---------------------------------------------------------------- bad input
TOML = "[sky]\nradiance = [0.5, 0.5, 0.5]\n[bake]\ntexel_density = 2\nsamples = 8\nbounces = 0\ndenoise = {denoise!r}\n"
BLOCK = "import sys\nsys.modules['pyoidn'] = None\nfrom dirlight.cli import main\nsys.exit(main({argv!r}))\n"


def _one_line(r: subprocess.CompletedProcess) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("dirlight: error: "), r.stderr
    return lines[0]


@pytest.mark.slow
def test_an_unknown_denoiser_is_one_line_and_nothing_baked(tmp_path):
    scene = write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML.format(denoise="optix"))
    r = subprocess.run([sys.executable, "-m", "dirlight", "bake", str(scene)], capture_output=True, text=True,
                       cwd=ROOT, timeout=120)
    line = _one_line(r)
    assert "bake.denoise" in line and "optix" in line and "oidn" in line
    assert not [p for p in scene.parent.iterdir() if ".bake" in p.name]


@pytest.mark.slow
@pytest.mark.parametrize("how", ["scene", "flag"])
def test_oidn_without_pyoidn_is_one_line_naming_the_extra(tmp_path, how):
    """pyoidn blocked from import, as if the [denoise] extra were not installed: the scene's
    denoise = "oidn" (or --denoise oidn) is one line naming the install, before any bake work."""
    denoise = "oidn" if how == "scene" else "chart"
    scene = write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [2, 2], 1, "ground")}, TOML.format(denoise=denoise))
    argv = ["bake", str(scene)] + (["--denoise", "oidn"] if how == "flag" else [])
    r = subprocess.run([sys.executable, "-c", BLOCK.format(argv=argv)], capture_output=True, text=True, cwd=ROOT,
                       timeout=120)
    line = _one_line(r)
    assert "pyoidn" in line and "pip install 'dirlight[denoise]'" in line
    assert not [p for p in scene.parent.iterdir() if ".bake" in p.name]


# ---------------------------------------------------------------- the study
@pytest.mark.slow
@needs_oidn
def test_the_denoise_study_prints_every_filter_and_writes_its_json(tmp_path):
    """`dirlight study denoise` on a small scene with a sun, a few samples, with the ablation: one
    row per filter, the reference's noise floor, and the same numbers in the JSON."""
    import json

    from scenegen import box, quad, write_scene

    toml = ("[sun]\ndirection = [0.3, 1.0, 0.2]\nirradiance = [2.0, 2.0, 2.0]\n[sky]\nradiance = [0.4, 0.5, 0.6]\n"
            "[bake]\ntexel_density = 4\nbounces = 1\n" + CAMERA)
    scene = write_scene(tmp_path / "s", {"ground": quad([0, 0, 0], [6, 6], 1, "ground"),
                                         "b": box([0, 0.5, 0], [1, 1, 1], "b")}, toml)
    out = tmp_path / "r.json"
    r = subprocess.run([sys.executable, "-m", "dirlight", "study", "denoise", str(scene), "--samples", "8",
                        "--reference-samples", "32", "--noise-floor", "--ablation", "--workers", "1",
                        "--workdir", str(tmp_path / "w"), "--json", str(out)],
                       capture_output=True, text=True, cwd=ROOT, timeout=600)
    assert r.returncode == 0, r.stderr
    rows = json.loads(out.read_text())["rows"]
    assert [x["filter"] for x in rows] == ["none", "chart", "oidn"] and all(x["map"] == "irradiance_nosun" for x in rows)
    for x in rows:
        assert f"| 8 | {x['filter']} | {x['irradiance_rel_mae']:.4f} |" in r.stdout
    assert "the reference's own" in r.stdout and "OIDN on every pass" in r.stdout and "whole atlas" in r.stdout
    assert not [p for p in scene.parent.iterdir() if ".bake" in p.name]  # the bakes went to --workdir
