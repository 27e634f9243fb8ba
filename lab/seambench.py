"""`dirlight study seambench`: seam-stitching time and memory against the number of seam texels.

A synthetic worst case: an n x n grid of unit quads in one plane (continuous shading everywhere),
each quad its own chart of `cell` x `cell` texels with 2 texels of padding, so every interior
edge is a seam. The map side grows with n; at n = 85 it is a 512 x 512 map full of seams.
"""

from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

from baker import seams
from baker.color import luminance
from baker.errors import DirlightError
from baker.geometry import Triangles
from dirlight import args as args_


def grid_of_charts(n: int, cell: int = 4, pad: int = 2) -> tuple[Triangles, tuple[int, int]]:
    """n x n quads (2 triangles each, +z normals), each its own chart -> (triangles, (W, H))."""
    side = n * (cell + pad) + pad
    i, j = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    i, j = i.ravel(), j.ravel()
    p00 = np.stack([i, j, np.zeros_like(i)], 1).astype(np.float32)
    corners = [p00, p00 + [1, 0, 0], p00 + [1, 1, 0], p00 + [0, 1, 0]]
    u0 = (pad + i * (cell + pad)).astype(np.float64)
    v0 = (pad + j * (cell + pad)).astype(np.float64)
    uvc = [np.stack([u0, v0], 1), np.stack([u0 + cell, v0], 1), np.stack([u0 + cell, v0 + cell], 1),
           np.stack([u0, v0 + cell], 1)]
    pos = np.concatenate([np.stack([corners[0], corners[1], corners[2]], 1), np.stack([corners[0], corners[2], corners[3]], 1)])
    uv = np.concatenate([np.stack([uvc[0], uvc[1], uvc[2]], 1), np.stack([uvc[0], uvc[2], uvc[3]], 1)]) / side
    t = len(pos)
    nrm = np.zeros((t, 3, 3), np.float32)
    nrm[..., 2] = 1
    tris = Triangles(positions=pos, normals=nrm, uv0=np.zeros((t, 3, 2), np.float32), uv1=uv.astype(np.float32),
                     material=np.zeros(t, np.int32), face_normal=nrm[:, 0].copy(), area=np.full(t, 0.5, np.float32),
                     closed=np.zeros(t, bool))
    return tris, (side, side)


def measure(n: int, lam: float = seams.DEFAULT_LAMBDA, density: float = seams.DEFAULT_DENSITY,
            channels: int = 27 + 3 * 7) -> dict:
    """Stitch one n x n grid: the time to find the seams and build the system, to solve one RGB
    lightmap (3 channels) and all `channels` of a bake (the SH + 7 maps), and the peak traced
    memory of the whole-bake solve (numpy arrays; the kernels allocate nothing per texel)."""
    tris, size = grid_of_charts(n)
    t0 = time.perf_counter()
    system, stats = seams.prepare(tris, size, lam, density)
    t1 = time.perf_counter()
    rng = np.random.default_rng(0)
    rgb = rng.random((len(system.texels), 3))
    x = system.solve(rgb)
    t2 = time.perf_counter()
    iterations = system.iterations
    x0 = rng.random((len(system.texels), channels))
    tracemalloc.start()
    t3 = time.perf_counter()
    system.solve(x0)
    t4 = time.perf_counter()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    r0, r1 = system.seam_residual(rgb).mean(), system.seam_residual(x).mean()
    return {"n": n, "map": f"{size[0]}x{size[1]}", "texels": size[0] * size[1], "seam_edges": stats["seam_edges"],
            "points": system.points, "seam_texels": len(system.texels), "build_s": t1 - t0, "rgb_s": t2 - t1,
            "solve_s": t4 - t3, "channels": channels, "iterations": iterations, "peak_mb": peak / 2**20,
            "residual_ratio": float(r0 / max(r1, 1e-30))}


def markdown(rows: list[dict]) -> str:
    ch = rows[0]["channels"] if rows else 48
    head = ("| quads | map | seam edges | stitch points | seam texels | find + build s | solve RGB s "
            f"| **one RGB lightmap s** | CG iterations | solve {ch} channels s | peak MB ({ch} ch.) | µs per seam texel "
            "(RGB) | seam error drop |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n")
    return head + "\n".join(
        f"| {r['n']}x{r['n']} | {r['map']} | {r['seam_edges']} | {r['points']} | {r['seam_texels']} | "
        f"{r['build_s']:.3f} | {r['rgb_s']:.3f} | **{r['build_s'] + r['rgb_s']:.3f}** | {r['iterations']} | "
        f"{r['solve_s']:.3f} | {r['peak_mb']:.0f} | {(r['build_s'] + r['rgb_s']) / r['seam_texels'] * 1e6:.2f} | "
        f"{r['residual_ratio']:.0f}x |" for r in rows)


def write_chart(rows: list[dict], path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.array([r["seam_texels"] for r in rows], float)
    rgb = np.array([r["build_s"] + r["rgb_s"] for r in rows])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, rgb, "o-", label="one RGB lightmap (find + build + solve)")
    ax.plot(x, [r["solve_s"] for r in rows], "s-", label=f"solve, all {rows[0]['channels']} channels of a bake")
    slope = float(rgb @ x / (x @ x))  # least-squares line through the origin
    ax.plot(x, slope * x, "k:", label=f"linear: {slope * 1e6:.2f} µs per seam texel")
    goal = [r["seam_texels"] for r in rows if r["map"] == "512x512"]
    if goal:
        ax.plot(goal, [0.5], "rv", ms=9, label="goal: under 0.5 s at 512²")
    ax.set_xlabel("seam texels (unknowns)")
    ax.set_ylabel("seconds")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("seam stitching time (grids of one-quad charts)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


EVAL_DENSITY = 16.0  # stitch points per texel at which the density study judges a stitch


def density_study(tris: Triangles, size: tuple[int, int], sh_l00: np.ndarray,
                  densities=(0.5, 1.0, 2.0, 4.0, 8.0), lam: float = seams.DEFAULT_LAMBDA) -> list[dict]:
    """Stitch a map (H, W) at each point density; judge every result at EVAL_DENSITY points per
    texel (so gaps between sparse points count) -> rows of mean / p95 seam error and solve time."""
    found = seams.find_seams(tris, size)
    ea, eb = seams.stitch_points(found, EVAL_DENSITY)
    judge = seams.build_system(ea, eb, size, lam)
    flat = sh_l00.reshape(-1)
    before = judge.seam_residual(flat[judge.texels])[:, 0]
    rows = []
    for d in densities:
        pa, pb = seams.stitch_points(found, d)
        t = time.perf_counter()
        system = seams.build_system(pa, pb, size, lam)
        out = seams.stitch_maps({"m": sh_l00}, system)["m"].reshape(-1)
        seconds = time.perf_counter() - t
        after = judge.seam_residual(out[judge.texels])[:, 0]
        rows.append({"density": d, "points": system.points, "seconds": seconds, "mean_before": float(before.mean()),
                     "mean_after": float(after.mean()), "p95_after": float(np.percentile(after, 95))})
    return rows


def lambda_study(tris: Triangles, size: tuple[int, int], img: np.ndarray, lams=(0.01, 0.03, 0.1, 0.3, 1.0, 3.0),
                 density: float = seams.DEFAULT_DENSITY) -> list[dict]:
    """Stitch a map (H, W) at each lambda -> rows of the seam error drop and the seam texels' change."""
    found = seams.find_seams(tris, size)
    pa, pb = seams.stitch_points(found, density)
    rows = []
    flat = img.reshape(-1)
    for lam in lams:
        system = seams.build_system(pa, pb, size, lam)
        x0 = flat[system.texels]
        x = system.solve(x0)
        r0, r1 = system.seam_residual(x0)[:, 0], system.seam_residual(x)[:, 0]
        rows.append({"lambda": lam, "drop": float(r0.mean() / max(r1.mean(), 1e-30)),
                     "change": float(np.abs(x - x0).mean() / max(np.abs(x0).mean(), 1e-30))})
    return rows


FILTER_REACH = 3  # texels: the direction filter (sigma 1.5) carries a seam's change this far


def away_study(tris: Triangles, stitched, raw, lam: float = seams.DEFAULT_LAMBDA,
               density: float = seams.DEFAULT_DENSITY) -> list[dict]:
    """How much stitching moved each map, on the seam texels and on every other baked texel:
    two bakes of one scene, the same seed, with and without stitching (baker.bakefolder.Bake)
    -> rows of the mean and max |change| in luminance over the map's mean luminance: on the seam
    texels, on all other texels, and on those more than FILTER_REACH texels from a seam texel."""
    found = seams.find_seams(tris, stitched.size)
    system = seams.build_system(*seams.stitch_points(found, density), stitched.size, lam)
    on = np.zeros(stitched.size[0] * stitched.size[1], bool)
    on[system.texels] = True
    valid = stitched.valid.reshape(-1) if stitched.valid is not None else np.ones_like(on)
    from scipy.ndimage import binary_dilation

    w, h = stitched.size
    reach = binary_dilation(on.reshape(h, w), np.ones((2 * FILTER_REACH + 1,) * 2, bool)).reshape(-1)
    pairs = {"sh L00": (stitched.sh[..., 0, :], raw.sh[..., 0, :])}
    pairs.update({name: (stitched.maps[name], raw.maps[name]) for name in ("irradiance", "ambient", "directional")})
    rows = []
    for name, (a, b) in pairs.items():
        ya, yb = luminance(a.reshape(-1, 3)), luminance(b.reshape(-1, 3))
        change = np.abs(ya - yb) / max(float(np.abs(yb[valid]).mean()), 1e-30)
        away, near = change[valid & ~on], change[valid & on]
        rows.append({"map": name, "seam_texels": int(near.size), "other_texels": int(away.size),
                     "seam_mean": float(near.mean()) if near.size else 0.0,
                     "away_mean": float(away.mean()), "away_p99": float(np.percentile(away, 99)),
                     "away_max": float(away.max()), "far_max": float(change[valid & ~reach].max())})
    return rows


def scene_study(scene, log=print) -> tuple[list, list, list]:
    """`seambench --scene`: the scene baked without and with stitching (temporary folders) ->
    (away_study rows, density_study rows, lambda_study rows) on the unstitched bake's L00."""
    import tempfile
    from pathlib import Path

    from baker.bake import bake, resolve_config
    from baker.bakefolder import read_bake
    from baker.geometry import flatten

    with tempfile.TemporaryDirectory(prefix="dirlight-seams-") as tmp:
        raw = read_bake(bake(scene, resolve_config(scene, stitch=False), out=Path(tmp) / "raw.bake", log=log))
        stitched = read_bake(bake(scene, resolve_config(scene), out=Path(tmp) / "stitched.bake", log=log))
        tris = flatten(scene, raw.atlas)
        lum = luminance(raw.sh[..., 0, :])
        dens = density_study(tris, raw.size, lum)
        lams = lambda_study(tris, raw.size, lum)
        away = away_study(tris, stitched, raw, stitched.manifest["settings"].get("stitch_lambda", 0.1))
    return away, dens, lams


def scene_markdown(away: list, dens: list, lams: list) -> str:
    """The three tables of scene_study."""
    out = [f"\n| map | seam texels: mean change | other texels: mean / p99 / max change | more than "
           f"{FILTER_REACH} texels from a seam: max |\n|---|---|---|---|"]
    out += [f"| {r['map']} | {r['seam_mean']:.2%} | {r['away_mean']:.4%} / {r['away_p99']:.4%} / "
            f"{r['away_max']:.2%} | {r['far_max']:.2%} |" for r in away]
    out.append(f"\n| points per texel | stitch points | mean seam error (judged at {EVAL_DENSITY:g}/texel) | drop "
               "| p95 after | stitch s |\n|---|---|---|---|---|---|")
    out += [f"| {r['density']:g} | {r['points']} | {r['mean_before']:.3e} -> {r['mean_after']:.3e} | "
            f"{r['mean_before'] / max(r['mean_after'], 1e-30):.0f}x | {r['p95_after']:.2e} | {r['seconds']:.4f} |"
            for r in dens]
    out.append("\n| lambda | seam error drop | mean change of the seam texels |\n|---|---|---|")
    out += [f"| {r['lambda']:g} | {r['drop']:.0f}x | {r['change']:.2%} |" for r in lams]
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study seambench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", default="10,20,30,40,50,60,70,85,100,120", help="grid sizes n (n x n one-quad charts)")
    p.add_argument("--scene", type=Path, help="also study the stitch-point density on this scene's unstitched bake")
    p.add_argument("--chart", type=Path, help="write the timing chart (PNG)")

    return p


def command(args) -> int:
    try:
        sizes = [int(v) for v in args.sizes.split(",")]
    except ValueError:
        raise DirlightError(f"--sizes must be comma-separated integers, got {args.sizes!r}") from None
    if not sizes or min(sizes) < 1 or max(sizes) > 200:
        raise DirlightError("--sizes must be between 1 and 200")
    measure(4)  # warm up imports and the allocator
    rows = [measure(n) for n in sizes]
    print(markdown(rows))
    if args.chart:
        write_chart(rows, args.chart)
        print(f"wrote {args.chart}", file=sys.stderr)
    if args.scene:
        away, dens, lams = scene_study(args_.load(args.scene), log=args_.log)
        print(scene_markdown(away, dens, lams))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
