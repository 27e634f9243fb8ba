"""Fit N spheres to a closed mesh's volume, and measure how well they match it.

The talk approximates characters by spheres and capsules; how many a mesh needs is a size knob
(docs/design.md §4.5, "spheres per character"), so the error against N is a table (`fit_report`).

Method: sample points inside the mesh (uniform in its bounding box, kept where trimesh's
`contains` says inside: embree parity rays), cluster them with k-means++ / Lloyd, start each
sphere as the largest inscribed one among its cluster's points, then refine centres and radii by
gradient descent (Adam) on a smooth symmetric-difference volume: the union's occupancy
U(q) = 1 - prod_i (1 - sigmoid((r_i - |q - c_i|) / tau)) against the inside label of points in the
padded bounding box, tau annealed from 2 % to 0.3 % of the mesh's size;
the labelled points are uniform in the box plus a denser shell around the surface.

A mesh that is not one closed surface but a union of closed parts that touch or overlap (a prop
built of boxes: trimesh merges the touching corners into edges of four faces) is fitted through
`ShellUnion`: a point is inside when the first hit of most of SHELL_RAYS rays is a back face, the
volume is a Monte Carlo estimate; its surface samples include the parts' faces inside other parts.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from baker.errors import DirlightError
from dirlight import args as args_

TRAIN_POINTS = 30000  # labelled points the radii/centres are refined on
TRAIN_UNIFORM = 10000  # of which uniform in the padded box; the rest in a shell around the surface
UNIFORM_WEIGHT = 0.7  # share of the uniform points in the loss (the rest: the shell's)
SHELL = 0.015  # the shell's Gaussian spread, fraction of the mesh's size
CUTOFF_TAUS = 8.0  # pairs further than r + this x tau from a sphere are left out of a step
INSIDE_POINTS = 12000  # interior points clustered by k-means
EVAL_POINTS = 200000  # Monte Carlo points for the volume IoU (1 / sqrt: ~0.3 % noise)
SURFACE_POINTS = 50000  # surface samples: the inscribed start radii and the mean surface distance
KMEANS_ITERS = 30
ADAM_STEPS = 300
ADAM_LR = 0.01  # per step, as a fraction of the mesh's size
TAU = (0.02, 0.003)  # sigmoid width at the first and last step, fraction of the mesh's size
PAD = 0.1  # the sampled box is the mesh's bounding box grown by this fraction of its size
SHELL_RAYS = np.array([[0.57, 0.61, 0.55], [-0.71, 0.23, 0.66], [0.18, -0.83, -0.53]])  # ShellUnion's inside test
SHELL_VOLUME_POINTS = 40000  # ShellUnion's Monte Carlo volume


class ShellUnion:
    """The parts of `spherefit` a union of closed shells needs (bounds, contains, volume, sample),
    with embree rays in place of trimesh's watertight-only queries (see the module docstring)."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray) -> None:
        import trimesh

        from baker.tracer import Tracer

        self.surface = trimesh.Trimesh(vertices, faces, process=False)
        self.bounds = np.stack([vertices.min(0), vertices.max(0)])
        self.tracer = Tracer(vertices[faces])
        rng = np.random.default_rng(0)
        q = rng.uniform(self.bounds[0], self.bounds[1], size=(SHELL_VOLUME_POINTS, 3))
        self.volume = float(np.prod(self.bounds[1] - self.bounds[0]) * self.contains(q).mean())
        if self.volume <= 0:
            raise DirlightError("the mesh encloses no volume: fitting spheres to it needs closed parts")

    def contains(self, points: np.ndarray) -> np.ndarray:
        votes = np.zeros(len(points), int)
        for d in SHELL_RAYS / np.linalg.norm(SHELL_RAYS, axis=1, keepdims=True):
            h = self.tracer.intersect(points, np.broadcast_to(d, points.shape))
            back = (h["geomID"] >= 0) & (np.asarray(h["Ng"], np.float64) @ d > 0)
            votes += back
        return votes * 2 > len(SHELL_RAYS)

    def sample(self, n: int, seed: int | None = None) -> np.ndarray:
        return self.surface.sample(n, seed=seed)


def _mesh(vertices: np.ndarray, faces: np.ndarray):
    import trimesh

    v = np.asarray(vertices, np.float64)
    f = np.asarray(faces, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"vertices must be (v, 3) and faces (f, 3), got {v.shape} and {f.shape}")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError("faces index past the vertices")
    m = trimesh.Trimesh(v, f, process=True)
    if not m.is_watertight:
        _, uses = np.unique(m.edges_sorted, axis=0, return_counts=True)
        if np.any(uses % 2):  # an edge of one face: a hole, not parts that touch
            raise DirlightError("the mesh is not closed (watertight): fitting spheres to it needs a volume")
        return ShellUnion(m.vertices, m.faces)  # closed parts that touch (edges of 4 faces) or overlap
    if m.volume < 0:
        m.invert()
    return m


def _box(mesh) -> tuple[np.ndarray, np.ndarray, float]:
    lo, hi = mesh.bounds
    size = float(np.max(hi - lo))
    return lo - PAD * size, hi + PAD * size, size


def _inside(mesh, points: np.ndarray) -> np.ndarray:
    return np.asarray(mesh.contains(points), bool)


def _sample_inside(mesh, n: int, rng: np.random.Generator) -> np.ndarray:
    lo, hi = mesh.bounds
    fill = max(mesh.volume / float(np.prod(hi - lo)), 1e-3)
    out, have = [], 0
    for _ in range(64):  # the mesh fills `fill` of its box: a few rounds at most
        q = rng.uniform(lo, hi, size=(int(1.3 * (n - have) / fill) + 16, 3))
        q = q[_inside(mesh, q)]
        out.append(q)
        have += len(q)
        if have >= n:
            break
    pts = np.concatenate(out)[:n]
    if len(pts) < n:
        raise DirlightError("could not sample the mesh's inside (is it closed and non-degenerate?)")
    return pts


def kmeans(points: np.ndarray, k: int, rng: np.random.Generator, iters: int = KMEANS_ITERS) -> np.ndarray:
    """(n, 3) points -> (k, 3) centres: k-means++ seeding (Arthur & Vassilvitskii 2007), then Lloyd."""
    c = [points[rng.integers(len(points))]]
    d2 = np.sum((points - c[0]) ** 2, 1)
    for _ in range(1, k):
        c.append(points[rng.choice(len(points), p=d2 / d2.sum()) if d2.sum() > 0 else rng.integers(len(points))])
        d2 = np.minimum(d2, np.sum((points - c[-1]) ** 2, 1))
    c = np.array(c)
    for _ in range(iters):
        label = cKDTree(c).query(points)[1]
        new = np.array([points[label == i].mean(0) if np.any(label == i) else c[i] for i in range(k)])
        if np.allclose(new, c):
            break
        c = new
    return c


def _refine(spheres: np.ndarray, q: np.ndarray, label: np.ndarray, weight: np.ndarray, size: float) -> np.ndarray:
    """Adam on sum(weight (U - label)^2) over the labelled points q: a smooth symmetric difference.

    Only point-sphere pairs closer than r + CUTOFF_TAUS x tau enter (further, the sigmoid is below
    e^-8): a k-d tree of the points finds them every step, so late steps (small tau) are cheap."""
    x = spheres.copy()
    m, v = np.zeros_like(x), np.zeros_like(x)
    b1, b2, eps = 0.9, 0.999, 1e-12
    tree = cKDTree(q)
    n, count = len(x), len(q)
    for step in range(1, ADAM_STEPS + 1):
        f = (step - 1) / max(ADAM_STEPS - 1, 1)
        tau = size * TAU[0] * (TAU[1] / TAU[0]) ** f
        near = tree.query_ball_point(x[:, :3], x[:, 3] + CUTOFF_TAUS * tau, return_sorted=False)
        sph = np.repeat(np.arange(n), [len(a) for a in near])
        pt = np.concatenate([np.asarray(a, np.int64) for a in near])
        diff = q[pt] - x[sph, :3]
        d = np.sqrt(np.sum(diff * diff, 1)) + 1e-12
        z = (x[sph, 3] - d) / tau
        # U = 1 - prod(1 - sigmoid(z)); log(1 - sigmoid(z)) = -softplus(z), stable for any z
        outside = np.exp(-np.bincount(pt, np.logaddexp(0.0, z), minlength=count))
        w = 2.0 * weight * (1.0 - outside - label)  # dLoss/dU
        g_z = w[pt] * outside[pt] / (1.0 + np.exp(-z)) / tau  # dLoss/dz / tau = dLoss/dr
        g = np.zeros_like(x)
        g[:, 3] = np.bincount(sph, g_z, minlength=n)
        for k in range(3):  # dz/dc = (q - c) / (d tau)
            g[:, k] = np.bincount(sph, g_z * diff[:, k] / d, minlength=n)
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        lr = ADAM_LR * size * (1.0 - 0.9 * f)
        x -= lr * (m / (1 - b1**step)) / (np.sqrt(v / (1 - b2**step)) + eps)
        x[:, 3] = np.maximum(x[:, 3], 1e-4 * size)
    return x


def _training_points(mesh, rng: np.random.Generator, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights (summing to 1) for the refinement: uniform in the padded box (the
    volume, weight UNIFORM_WEIGHT in all), and more in a shell around the surface (where the
    spheres' boundaries are decided: thin parts need them)."""
    lo, hi, _ = _box(mesh)
    shell = mesh.sample(TRAIN_POINTS - TRAIN_UNIFORM, seed=int(rng.integers(1 << 31)))
    shell = shell + rng.normal(scale=SHELL * size, size=shell.shape)
    q = np.concatenate([rng.uniform(lo, hi, size=(TRAIN_UNIFORM, 3)), shell])
    weight = np.concatenate([np.full(TRAIN_UNIFORM, UNIFORM_WEIGHT / TRAIN_UNIFORM),
                             np.full(len(shell), (1.0 - UNIFORM_WEIGHT) / len(shell))])
    return q, weight


def fit_spheres(vertices: np.ndarray, faces: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """Fit n spheres to the volume of a closed mesh: vertices (v, 3), faces (f, 3) -> (n, 4)
    centre xyz + radius, in the mesh's units. Deterministic for a seed."""
    if not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n must be a positive integer, got {n!r}")
    mesh = _mesh(vertices, faces)
    rng = np.random.default_rng(seed)
    lo, hi, size = _box(mesh)
    inside = _sample_inside(mesh, INSIDE_POINTS, rng)
    centres = kmeans(inside, n, rng)
    # start: in each cluster, the point deepest inside (largest inscribed sphere among its points)
    surface = mesh.sample(SURFACE_POINTS, seed=int(rng.integers(1 << 31)))
    depth = cKDTree(surface).query(inside)[0]
    label = cKDTree(centres).query(inside)[1]
    start = np.zeros((n, 4))
    for i in range(n):
        members = np.flatnonzero(label == i)
        if len(members) == 0:
            start[i] = [*centres[i], 1e-3 * size]
            continue
        deepest = members[np.argmax(depth[members])]
        start[i] = [*inside[deepest], depth[deepest]]
    q, weight = _training_points(mesh, rng, size)
    return _refine(start, q, _inside(mesh, q).astype(np.float64), weight, size)


def _sphere_surface_points(spheres: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """Points spread by area over the union's boundary (sphere surface not inside another sphere)."""
    area = spheres[:, 3] ** 2
    k = np.maximum(np.round(count * area / area.sum()).astype(int), 8)
    pts = []
    for i, (c, r) in enumerate(zip(spheres[:, :3], spheres[:, 3], strict=True)):
        d = rng.normal(size=(k[i], 3))
        p = c + r * d / np.linalg.norm(d, axis=1, keepdims=True)
        others = np.delete(spheres, i, 0)
        if len(others):
            p = p[np.all(np.linalg.norm(p[:, None] - others[None, :, :3], axis=-1) >= others[None, :, 3], 1)]
        pts.append(p)
    return np.concatenate(pts)


def fit_error(vertices: np.ndarray, faces: np.ndarray, spheres: np.ndarray, seed: int = 0) -> dict:
    """How well (n, 4) spheres match a closed mesh's volume and surface.

    iou: volume of intersection / union (Monte Carlo, EVAL_POINTS in the joint bounding box);
    sym_diff: volume of the symmetric difference / the mesh's volume;
    mean_surface_distance: mean of the two directed mean distances between the mesh's surface and
    the union's boundary (m, the mesh's units; exact for mesh points outside the union, else to
    SURFACE_POINTS samples of its boundary); volume: the mesh's volume."""
    mesh = _mesh(vertices, faces)
    s = np.asarray(spheres, np.float64).reshape(-1, 4)
    rng = np.random.default_rng(seed)
    lo = np.minimum(mesh.bounds[0], (s[:, :3] - s[:, 3:]).min(0))
    hi = np.maximum(mesh.bounds[1], (s[:, :3] + s[:, 3:]).max(0))
    q = rng.uniform(lo, hi, size=(EVAL_POINTS, 3))
    in_mesh = _inside(mesh, q)
    in_spheres = np.zeros(len(q), bool)
    for c, r in zip(s[:, :3], s[:, 3], strict=True):
        in_spheres |= np.sum((q - c) ** 2, 1) <= r * r
    box = float(np.prod(hi - lo))
    inter, union = np.sum(in_mesh & in_spheres), np.sum(in_mesh | in_spheres)
    sym = np.sum(in_mesh ^ in_spheres) * box / len(q)
    surf = mesh.sample(SURFACE_POINTS, seed=int(rng.integers(1 << 31)))
    boundary = _sphere_surface_points(s, SURFACE_POINTS, rng)
    sd = np.min(np.linalg.norm(surf[:, None] - s[None, :, :3], axis=-1) - s[None, :, 3], 1)
    to_union = np.where(sd > 0, sd, cKDTree(boundary).query(surf)[0]) if len(boundary) else np.abs(sd)
    to_mesh = cKDTree(surf).query(boundary)[0] if len(boundary) else np.zeros(1)
    return {
        "iou": float(inter / max(union, 1)),
        "sym_diff": float(sym / mesh.volume),
        "mean_surface_distance": float(0.5 * (to_union.mean() + to_mesh.mean())),
        "volume": float(mesh.volume),
    }


def load_mesh(path: str | Path, mesh_name: str | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """A glTF/GLB (or any trimesh format) -> (vertices (v, 3), faces (f, 3), name) in world space:
    the named mesh (node or geometry name), or every mesh of the file merged."""
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise DirlightError(f"mesh file not found: {path}")
    try:
        scene = trimesh.load(str(path), force="scene")
    except Exception as e:  # trimesh raises many kinds on malformed files
        raise DirlightError(f"{path}: cannot read the mesh ({type(e).__name__}: {e})") from None
    parts, names = [], []
    for node in scene.graph.nodes_geometry:
        transform, geom_name = scene.graph[node]
        geom = scene.geometry[geom_name]
        if not isinstance(geom, trimesh.Trimesh) or len(geom.faces) == 0:
            continue
        names.append(str(node) if str(node) == geom_name else f"{node} ({geom_name})")
        if mesh_name is None or mesh_name in (str(node), geom_name):
            parts.append(geom.copy().apply_transform(transform))
    if not names:
        raise DirlightError(f"{path}: no triangle mesh in the file")
    if not parts:
        raise DirlightError(f"{path}: no mesh named '{mesh_name}' (meshes: {', '.join(names)})")
    m = trimesh.util.concatenate(parts) if len(parts) > 1 else parts[0]
    return np.asarray(m.vertices), np.asarray(m.faces), mesh_name or path.stem


def fit_report(mesh_path: str | Path, counts=(1, 2, 4, 8, 16, 32), mesh_name: str | None = None,
               seed: int = 0) -> str:
    """Markdown table: fit error against the number of spheres, with the fit time."""
    counts = [int(c) for c in counts]
    if not counts or min(counts) < 1 or max(counts) > 256:
        raise DirlightError(f"sphere counts must be between 1 and 256, got {counts}")
    v, f, name = load_mesh(mesh_path, mesh_name)
    rows = []
    for n in counts:
        t0 = time.perf_counter()
        spheres = fit_spheres(v, f, n, seed=seed)
        seconds = time.perf_counter() - t0
        rows.append((n, fit_error(v, f, spheres, seed=seed), seconds))
    volume = rows[0][1]["volume"]
    size = float(np.max(v.max(0) - v.min(0)))
    lines = [f"{name}: {len(f)} triangles, volume {volume:.4g}, size {size:.3g} (units of the file)", "",
             "| spheres | volume IoU | sym. difference / volume | mean surface distance | fit s |",
             "|---:|---:|---:|---:|---:|"]
    for n, e, seconds in rows:
        lines.append(f"| {n} | {e['iou']:.3f} | {e['sym_diff']:.3f} | {e['mean_surface_distance']:.4f} "
                     f"({e['mean_surface_distance'] / size:.2%}) | {seconds:.2f} |")
    return "\n".join(lines)


def sphere_set_toml(spheres: np.ndarray, vertices: np.ndarray) -> str:
    """(n, 4) fitted spheres of a mesh -> an [[occluder]] kind = "spheres" entry, the spheres as
    offsets from the mesh's footprint centre (x, z of the vertices' mean, y of their lowest point)."""
    base = np.array([vertices[:, 0].mean(), vertices[:, 1].min(), vertices[:, 2].mean()])
    rows = ",\n    ".join("[" + ", ".join(f"{v:.4f}" for v in (*(s[:3] - base), s[3])) + "]" for s in spheres)
    return ('[[occluder]]\nkind = "spheres"\npath = [[0.0, 0.0, 0.0]]  # where it stands (or a path + speed)\n'
            f"spheres = [\n    {rows},\n]")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study fitspheres", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("mesh", type=Path, help="MESH.glb (or any format trimesh reads)")
    p.add_argument("--mesh", dest="mesh_name", help="the mesh (node or geometry) to fit (default: all, merged)")
    p.add_argument("--counts", default="1,2,4,8,16,32", help="sphere counts (comma-separated)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--toml", type=int, metavar="N",
                   help="instead: print an [[occluder]] kind = \"spheres\" entry of N spheres fitted to the mesh "
                        "(feet at y = 0, centred on its vertical axis), to paste into a scene.toml")
    return p


def command(args) -> int:
    try:
        counts = [int(v) for v in args.counts.split(",")]
    except ValueError:
        raise DirlightError(f"--counts must be comma-separated integers, got {args.counts!r}") from None
    if args.toml is not None:
        if args.toml < 1:
            raise DirlightError(f"--toml needs a positive sphere count, got {args.toml}")
        verts, faces, _ = load_mesh(args.mesh, args.mesh_name)
        print(sphere_set_toml(fit_spheres(verts, faces, args.toml, seed=args.seed), verts))
        return 0
    print(fit_report(args.mesh, counts, mesh_name=args.mesh_name, seed=args.seed))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
