"""The leak room (docs/leaks.md), written once as a description and built twice: as a baker Scene
(Mesh / Material objects made here, not through baker/scene.py's loader) and as a Mitsuba scene
dict (one-sided `rectangle`s with `diffuse` BSDFs), and the path-traced irradiance at points.

The room (4 x 4 m, 2.5 m high) is made of one-sided quads facing inwards, as real levels are:
  - the floor is the outside ground: one 9 x 9 m quad that runs under the walls (terrain with the
    walls stood on it), sunlit outside and lit only through the window inside;
  - four walls of zero thickness that run PAST each other's ends at the corners (OVERLAP), one of
    them with a window (the wall is four quads round the hole);
  - a ceiling that overhangs the walls by OVERLAP on every side;
so there are floor texels straddling every wall's base, wall texels sticking out past the corners
and ceiling texels outside the walls: the places where light leaks in.
Materials are plain Lambert (KHR_materials_specular factor 0) in both worlds; a one-sided
surface's back is black and opaque in both (Mitsuba's one-sided `diffuse`, baker/integrate.py).
Sun: Mitsuba's `directional` emitter (a delta; the baker's sun cone is given a tiny diameter),
sky: uniform radiance, Mitsuba's `constant` emitter.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from baker.bakefolder import read_bake
from baker.scene import BakeSettings, Material, Mesh, Scene, Sky, Sun

HALF = 2.0  # m, half the room's width (x and z)
HEIGHT = 2.5  # m
OVERLAP = 0.15  # m, walls past the corners and the ceiling past the walls
GROUND = 4.5  # m, half the ground quad's width
WINDOW = (-1.5, 1.5, 0.7, 2.1)  # x0, x1, y0, y1 of the hole in the wall at z = -HALF
ALBEDO = {"ground": 0.5, "wall": 0.6, "ceiling": 0.7}
# towards the sun: through the window onto the floor only, the patch's edges (x = +-1.5,
# z = -2 + y / 1.4 for the window's y0, y1) half-way between the 1 m comparison blocks' lines, so
# that the lightmap's blur of a sharp sun edge (a texel, the sun-layer issue's territory, not a
# leak) stays inside a block
SUN_DIR = np.array([0.0, 1.4, -1.0]) / np.linalg.norm([0.0, 1.4, -1.0])
SUN_E = 3.0  # W/m^2 on a surface facing the sun
SKY_L = 0.25  # W/(m^2 sr), uniform
BOUNCES = 3


@dataclass
class Quad:
    """A parallelogram c0, c1, c2 = c1 + c3 - c0, c3, counter-clockwise seen from its front."""

    name: str
    c0: np.ndarray
    c1: np.ndarray
    c3: np.ndarray
    material: str

    @property
    def corners(self) -> np.ndarray:
        return np.array([self.c0, self.c1, self.c1 + self.c3 - self.c0, self.c3], np.float64)

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.c1 - self.c0, self.c3 - self.c0)
        return n / np.linalg.norm(n)

    def point(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """(s, t) in [0, 1]^2 -> points c0 + s (c1 - c0) + t (c3 - c0)."""
        return self.c0 + s[:, None] * (self.c1 - self.c0) + t[:, None] * (self.c3 - self.c0)


def _q(name, c0, c1, c3, material) -> Quad:
    return Quad(name, np.array(c0, float), np.array(c1, float), np.array(c3, float), material)


def quads() -> list[Quad]:
    h, e, y = HALF, HALF + OVERLAP, HEIGHT
    x0, x1, y0, y1 = WINDOW
    out = [
        _q("ground", [-GROUND, 0, GROUND], [GROUND, 0, GROUND], [-GROUND, 0, -GROUND], "ground"),  # faces +y
        _q("ceiling", [-e, y, -e], [e, y, -e], [-e, y, e], "ceiling"),  # faces -y
        _q("wall_px", [h, 0, -e], [h, 0, e], [h, y, -e], "wall"),  # at x = +h, faces -x
        _q("wall_nx", [-h, 0, e], [-h, 0, -e], [-h, y, e], "wall"),  # at x = -h, faces +x
        _q("wall_pz", [e, 0, h], [-e, 0, h], [e, y, h], "wall"),  # at z = +h, faces -z
        # the window wall at z = -h, faces +z: four quads round the hole
        _q("win_left", [-e, 0, -h], [x0, 0, -h], [-e, y, -h], "wall"),
        _q("win_right", [x1, 0, -h], [e, 0, -h], [x1, y, -h], "wall"),
        _q("win_below", [x0, 0, -h], [x1, 0, -h], [x0, y0, -h], "wall"),
        _q("win_above", [x0, y1, -h], [x1, y1, -h], [x0, y, -h], "wall"),
    ]
    return out


# ---------------------------------------------------------------- the baker's scene
def baker_scene(samples: int = 256, texel_density: float = 8.0, bounces: int = BOUNCES) -> Scene:
    mats = {name: i for i, name in enumerate(ALBEDO)}
    materials = [Material(name=n, base_color=np.full(3, a), emission=np.zeros(3), specular=0.0, index=i)
                 for n, i in mats.items() for a in [ALBEDO[n]]]
    meshes = []
    for q in quads():
        c = q.corners.astype(np.float32)
        meshes.append(Mesh(name=q.name, positions=c, normals=np.tile(q.normal.astype(np.float32), (4, 1)),
                           indices=np.array([[0, 1, 2], [0, 2, 3]], np.int32), material=mats[q.material]))
    h = hashlib.sha256(repr([(q.name, q.corners.tolist(), q.material) for q in quads()]).encode())
    return Scene(path=Path("leakroom/scene.toml"), meshes=meshes, materials=materials, lights=[],
                 sun=Sun(direction=SUN_DIR.copy(), irradiance=np.full(3, SUN_E), angular_diameter_deg=0.1),
                 sky=Sky(zenith=np.full(3, SKY_L), horizon=np.full(3, SKY_L)), cameras=[],
                 bake=BakeSettings(texel_density=texel_density, samples=samples, bounces=bounces),
                 occluders=[], content_hash=h.hexdigest())


# ---------------------------------------------------------------- the Mitsuba reference
def mitsuba_dict(max_depth: int) -> dict:
    import mitsuba as mi

    d = {"type": "scene", "integrator": {"type": "path", "max_depth": max_depth},
         "sky": {"type": "constant", "radiance": {"type": "rgb", "value": [SKY_L] * 3}},
         "sun": {"type": "directional", "direction": (-SUN_DIR).tolist(),
                 "irradiance": {"type": "rgb", "value": [SUN_E] * 3}}}
    for q in quads():
        eu, ev = (q.c1 - q.c0) / 2, (q.c3 - q.c0) / 2
        centre = q.c0 + eu + ev
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = eu, ev, q.normal, centre
        d[q.name] = {"type": "rectangle", "to_world": mi.ScalarTransform4f(m.tolist()),
                     "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [ALBEDO[q.material]] * 3}}}
    return d


def reference_irradiance(points: np.ndarray, normals: np.ndarray, spp: int, seed: int = 0,
                         bounces: int = BOUNCES) -> np.ndarray:
    """Path-traced irradiance (n,) (grey) at points (n, 3) for normals (n, 3): the sun by a shadow
    ray, everything else by cosine-weighted rays through Mitsuba's path integrator with
    max_depth = bounces + 1 (a ray that escapes is depth 1, the k-th bounce depth k + 1)."""
    import drjit as dr
    import mitsuba as mi

    mi.set_variant("llvm_ad_rgb")
    scene = mi.load_dict(mitsuba_dict(bounces + 1))
    n = len(points)
    p = np.asarray(points, np.float64) + 1e-4 * normals
    cos_sun = np.maximum(normals @ SUN_DIR, 0)
    ray = mi.Ray3f(mi.Point3f(*p.T.astype(np.float32)), mi.Vector3f(*np.tile(SUN_DIR, (n, 1)).T.astype(np.float32)))
    vis = ~np.asarray(scene.ray_test(ray), bool)
    e = SUN_E * cos_sun * vis
    integrator = scene.integrator()
    total = np.zeros(n)
    batch = max(1, (1 << 22) // max(n, 1))  # spp per wavefront
    done = 0
    while done < spp:
        k = min(batch, spp - done)
        sampler = mi.load_dict({"type": "independent"})
        sampler.seed(seed * 7919 + done, n * k)
        o = np.repeat(p, k, 0)
        t, b = _frames(np.repeat(normals, k, 0))
        local = np.asarray(mi.warp.square_to_cosine_hemisphere(mi.Point2f(*_uniform(seed, done, n * k).T)))
        local = local.reshape(3, -1).T
        nn = np.repeat(normals, k, 0)
        d = local[:, :1] * t + local[:, 1:2] * b + local[:, 2:3] * nn
        ray = mi.Ray3f(mi.Point3f(*o.T.astype(np.float32)), mi.Vector3f(*d.T.astype(np.float32)))
        spec, _, _ = integrator.sample(scene, sampler, ray)
        dr.eval(spec)
        rad = np.asarray(spec.x, np.float64)  # grey scene: one channel
        total += rad.reshape(n, k).sum(1)
        done += k
    return e + math.pi * total / spp  # cosine-weighted: E = pi x mean radiance


def _uniform(seed: int, offset: int, n: int) -> np.ndarray:
    return np.random.default_rng([seed, offset, 11]).random((n, 2)).astype(np.float32)


def _frames(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.where(np.abs(n[:, :1]) > 0.9, [[0.0, 1.0, 0.0]], [[1.0, 0.0, 0.0]])
    t = np.cross(a, n)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(n, t)


# ---------------------------------------------------------------- where to compare
@dataclass
class Region:
    """A set of comparison points on one interior surface: points (n, 3), the baker mesh index
    and normal, and `block` (n,) ids that group the points into the regions reported."""

    surface: str
    mesh: int
    normal: np.ndarray
    points: np.ndarray
    kind: str  # "block" (4 x 4 grid of the surface) | "corner" (0.3 m squares) | "edge" (5 cm strips)
    block: np.ndarray


GRID = 16  # points per side of a surface; 4 x 4 of them per block
CORNER = 0.3  # m, the side of a corner square
EDGE = 0.05  # m, the width of an edge strip (points at EDGE / 2 from the edge)


def interior_surfaces() -> list[tuple[str, str, np.ndarray, np.ndarray, np.ndarray]]:
    """(name, baker mesh name, origin, u edge, v edge) of the room's inside: floor, ceiling, the
    four walls' inner faces (the window wall whole; its hole's points are dropped)."""
    h, y = HALF, HEIGHT
    return [
        ("floor", "ground", np.array([-h, 0, -h]), np.array([2 * h, 0, 0]), np.array([0, 0, 2 * h])),
        ("ceiling", "ceiling", np.array([-h, y, -h]), np.array([2 * h, 0, 0]), np.array([0, 0, 2 * h])),
        ("wall_px", "wall_px", np.array([h, 0, -h]), np.array([0, 0, 2 * h]), np.array([0, y, 0])),
        ("wall_nx", "wall_nx", np.array([-h, 0, -h]), np.array([0, 0, 2 * h]), np.array([0, y, 0])),
        ("wall_pz", "wall_pz", np.array([-h, 0, h]), np.array([2 * h, 0, 0]), np.array([0, y, 0])),
        ("wall_nz", None, np.array([-h, 0, -h]), np.array([2 * h, 0, 0]), np.array([0, y, 0])),
    ]


def _window_mesh(p: np.ndarray) -> np.ndarray:
    """Points on the window wall -> which of its quads they lie on (-1 in the hole)."""
    x0, x1, y0, y1 = WINDOW
    x, y = p[:, 0], p[:, 1]
    out = np.full(len(p), -1)
    out[x < x0] = 0
    out[x > x1] = 1
    mid = (x >= x0) & (x <= x1)
    out[mid & (y < y0)] = 2
    out[mid & (y > y1)] = 3
    return out


def regions() -> list[Region]:
    names = [q.name for q in quads()]
    normals = {q.name: q.normal for q in quads()}
    out = []
    for surf, mesh_name, o, eu, ev in interior_surfaces():
        lu, lv = np.linalg.norm(eu), np.linalg.norm(ev)
        sets = []
        g = (np.arange(GRID) + 0.5) / GRID
        s, t = (a.ravel() for a in np.meshgrid(g, g))
        sets.append(("block", s, t, (np.floor(s * 4) + 4 * np.floor(t * 4)).astype(int)))
        c = (np.arange(4) + 0.5) / 4
        cs, ct = (a.ravel() for a in np.meshgrid(c, c))
        for k, (a, b) in enumerate(((0, 0), (1, 0), (0, 1), (1, 1))):
            ss = np.abs(a - cs * CORNER / lu)
            tt = np.abs(b - ct * CORNER / lv)
            sets.append(("corner", ss, tt, np.full(len(ss), k)))
        m = (np.arange(32) + 0.5) / 32
        for k, (a, b) in enumerate(((None, 0), (None, 1), (0, None), (1, None))):
            if a is None:
                ss, tt = m, np.full_like(m, abs(b - EDGE / 2 / lv))
            else:
                ss, tt = np.full_like(m, abs(a - EDGE / 2 / lu)), m
            sets.append(("edge", ss, tt, np.full(len(ss), k)))
        for kind, ss, tt, blk in sets:
            p = o + ss[:, None] * eu + tt[:, None] * ev
            if mesh_name is None:  # the window wall: one Region per quad it is made of
                which = _window_mesh(p)
                for j, qn in enumerate(("win_left", "win_right", "win_below", "win_above")):
                    sel = which == j
                    if sel.any():
                        out.append(Region(surf, names.index(qn), normals[qn], p[sel], kind, blk[sel]))
            else:
                out.append(Region(surf, names.index(mesh_name), normals[mesh_name], p, kind, blk))
    return out


def baked_irradiance(scene: Scene, folder: Path, regs: list[Region]) -> list[np.ndarray]:
    """The baked lightmap's irradiance (grey) at every region's points, read bilinearly."""
    from baker.query import irradiance_at

    b = read_bake(folder)
    return [irradiance_at(scene, b, r.mesh, r.points, r.normal).mean(1) for r in regs]


def compare(baked: list[np.ndarray], ref: list[np.ndarray], regs: list[Region]) -> dict:
    """Relative errors: the mean over all block points, every block / corner / edge region's
    mean (grouped per surface), the worst of each kind."""
    groups: dict[tuple[str, str, int], list[tuple[np.ndarray, np.ndarray]]] = {}
    for bk, rf, r in zip(baked, ref, regs, strict=True):
        for blk in np.unique(r.block):
            sel = r.block == blk
            groups.setdefault((r.surface, r.kind, int(blk)), []).append((bk[sel], rf[sel]))
    rows = []
    for (surf, kind, blk), parts in groups.items():
        bk = np.concatenate([a for a, _ in parts])
        rf = np.concatenate([b for _, b in parts])
        rows.append((surf, kind, blk, float(bk.mean()), float(rf.mean())))
    allb = np.concatenate([b for b, r in zip(baked, regs, strict=True) if r.kind == "block"])
    allr = np.concatenate([f for f, r in zip(ref, regs, strict=True) if r.kind == "block"])
    out = {"mean_baked": float(allb.mean()), "mean_ref": float(allr.mean()),
           "mean_error": float(allb.mean() / allr.mean() - 1), "rows": rows}
    for kind in ("block", "corner", "edge"):
        errs = [(bk / rf - 1, s, blk) for s, k, blk, bk, rf in rows if k == kind]
        worst = max(errs, key=lambda e: abs(e[0]))
        out[f"worst_{kind}"] = worst
    return out


def summary(c: dict) -> str:
    lines = [f"mean irradiance: baked {c['mean_baked']:.4f}, reference {c['mean_ref']:.4f} ({c['mean_error']:+.1%})"]
    for kind in ("block", "corner", "edge"):
        e, s, blk = c[f"worst_{kind}"]
        lines.append(f"worst {kind}: {e:+.1%} ({s} #{blk})")
    return "\n".join(lines)


# ---------------------------------------------------------------- the cached reference
REFERENCE_SPP = 16384  # cosine rays per point: ~0.5% noise on a block of 16 points
REFERENCE_FILE = Path(__file__).parent / "data" / "leakroom_reference.npz"


def reference_key(points: np.ndarray, spp: int) -> str:
    """Everything the reference depends on: the description, the points, the estimator."""
    desc = [(q.name, q.corners.round(9).tolist(), q.material) for q in quads()]
    h = hashlib.sha256(repr((desc, ALBEDO, SUN_DIR.round(12).tolist(), SUN_E, SKY_L, BOUNCES, spp, 1)).encode())
    h.update(np.ascontiguousarray(points, np.float64).round(9).tobytes())
    return h.hexdigest()


def cached_reference(regs: list[Region], spp: int = REFERENCE_SPP) -> tuple[list[np.ndarray], bool]:
    """The path-traced irradiance at every region's points, from REFERENCE_FILE when its key
    matches, else rendered with Mitsuba (~40 s on 2 cores) and stored -> (per region, rendered)."""
    points = np.concatenate([r.points for r in regs])
    normals = np.concatenate([np.tile(r.normal, (len(r.points), 1)) for r in regs])
    key = reference_key(points, spp)
    rendered = False
    try:
        with np.load(REFERENCE_FILE) as z:
            e = z["irradiance"] if str(z["key"]) == key else None
    except (OSError, KeyError):
        e = None
    if e is None:
        e = reference_irradiance(points, normals, spp, seed=5)
        REFERENCE_FILE.parent.mkdir(exist_ok=True)
        np.savez(REFERENCE_FILE, key=key, irradiance=e.astype(np.float64))
        rendered = True
    return np.split(e, np.cumsum([len(r.points) for r in regs])[:-1]), rendered


def diff_image(baked: list[np.ndarray], ref: list[np.ndarray], regs: list[Region], path: Path) -> Path:
    """baked / reference - 1 on each surface's 16 x 16 block points (one tile per surface, left
    to right floor, ceiling, walls; red brighter, blue darker, full colour at +-10%), 8x enlarged."""
    from PIL import Image

    names = [s[0] for s in interior_surfaces()]
    tiles = []
    for name in names:
        tile = np.full((GRID, GRID), np.nan)
        for bk, rf, r in zip(baked, ref, regs, strict=True):
            if r.surface != name or r.kind != "block":
                continue
            _, _, o, eu, ev = next(s for s in interior_surfaces() if s[0] == name)
            rel = r.points - o
            s = np.clip((rel @ eu / (eu @ eu) * GRID).astype(int), 0, GRID - 1)
            t = np.clip((rel @ ev / (ev @ ev) * GRID).astype(int), 0, GRID - 1)
            tile[GRID - 1 - t, s] = bk / rf - 1
        tiles.append(np.pad(tile, ((0, 0), (0, 1)), constant_values=np.nan))
    err = np.concatenate(tiles, 1)
    x = np.clip(np.nan_to_num(err) / 0.1, -1, 1)
    rgb = np.stack([1 - np.maximum(-x, 0), 1 - np.abs(x), 1 - np.maximum(x, 0)], -1)
    rgb[np.isnan(err)] = 0
    img = Image.fromarray((rgb * 255).astype(np.uint8)).resize((err.shape[1] * 8, err.shape[0] * 8), Image.NEAREST)
    path.parent.mkdir(parents=True, exist_ok=True)
    img.save(path)
    return path
