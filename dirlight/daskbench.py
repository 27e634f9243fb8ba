"""`dirlight daskbench SCENE...`: the local two-process bake against the same bake on a local Dask
cluster of 1 and 2 workers, interleaved: wall seconds, the overhead ratio, whether the bakes are
identical bit for bit, the task profile per pass (time per task, bytes moved), and from it a paper
estimate of the bake at 8-64 workers (docs/dask.md)."""

from __future__ import annotations

import json
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from baker.bake import CHUNK_TEXELS, bake, resolve_config
from baker.bakefolder import read_bake
from baker.scene import load_scene

BANDWIDTH = 1.25e9  # bytes/s a worker receives at, for the estimate: 10 Gb/s Ethernet
LATENCY = 0.005  # s a task's round trip through the scheduler costs on a busy cluster, for the estimate


def same_bake(a: Path, b: Path) -> bool:
    """Every array the two bakes hold identical (and the same files beside the manifest)."""
    x, y = read_bake(a), read_bake(b)
    if sorted(p.name for p in a.iterdir()) != sorted(p.name for p in b.iterdir()):
        return False
    eq = np.array_equal(x.sh, y.sh) and np.array_equal(x.valid, y.valid) and set(x.maps) == set(y.maps)
    eq = eq and all(np.array_equal(x.maps[k], y.maps[k], equal_nan=True) for k in x.maps)
    eq = eq and np.array_equal(x.probes.sh, y.probes.sh)
    return eq and all((a / f.name).read_bytes() == (b / f.name).read_bytes()
                      for f in a.iterdir() if f.suffix in (".exr", ".npz", ".png"))


def _one(scene, cfg, out: Path, dask: str | None) -> tuple[float, dict]:
    t = time.perf_counter()
    bake(scene, cfg, out=out, force=True, log=lambda m: None, dask=dask)
    wall = time.perf_counter() - t
    return wall, json.loads((out / "manifest.json").read_text())["stats"]


def estimate(stats: dict, workers: int) -> dict:
    """The bake's seconds at `workers` single-thread workers, from one run's stats on a local
    cluster: per pass, the tasks' summed seconds spread over min(workers, chunks) workers (a task
    is at least one seed chunk), plus the broadcast of the bounce map to every worker at BANDWIDTH
    through one link, plus a scheduler round trip per task wave; everything that is not a pass (the
    atlas, the filter and dilation between passes, the seams, the fit, the probes, writing) stays
    serial on the client (Amdahl)."""
    d = stats["dask"]
    chunks = -(-stats["texels"] // CHUNK_TEXELS)
    passes = [p for p in d["passes"] if p["kind"] in ("direct", "gather")]
    serial = stats["seconds"] - sum(p["seconds"] for p in passes)
    t = 0.0
    for p in passes:
        chunk_s = p["task_seconds_sum"] / chunks
        waves = -(-chunks // workers)
        bcast = (p["bytes_to_workers"] / max(d["workers"], 1)) * workers / BANDWIDTH
        t += waves * (chunk_s + LATENCY) + bcast
    return {"workers": workers, "seconds": round(serial + t, 1), "serial_seconds": round(serial, 1),
            "speedup_vs_measured": round(stats["seconds"] / (serial + t), 2)}


def run(scenes: list[Path], quality: str = "default", repeat: int = 1, workers: tuple[int, ...] = (1, 2),
        log=print) -> list[dict]:
    rows = []
    for path in scenes:
        scene = load_scene(path)
        cfg = resolve_config(scene, quality)
        tmp = Path(tempfile.mkdtemp(prefix="daskbench-"))
        try:
            modes = ["local"] + [f"local:{n}" for n in workers]
            walls: dict[str, list[float]] = {m: [] for m in modes}
            stats: dict[str, dict] = {}
            for r in range(repeat):
                for m in (modes if r % 2 == 0 else modes[::-1]):  # A B C, C B A, ...: drift cancels
                    wall, st = _one(scene, cfg, tmp / m.replace(":", "_"), None if m == "local" else m)
                    walls[m].append(wall)
                    stats[m] = st
                    log(f"{scene.name} {m}: {wall:.1f} s")
            identical = {m: same_bake(tmp / "local", tmp / m.replace(":", "_")) for m in modes[1:]}
            med = {m: float(np.median(v)) for m, v in walls.items()}
            top = f"local:{max(workers)}"
            row = {"scene": scene.name, "quality": quality, "texels": stats["local"]["texels"],
                   "triangles": stats["local"]["triangles"], "repeat": repeat, "wall_seconds": med,
                   "trace_seconds": {m: stats[m]["trace_seconds"] for m in modes},
                   "overhead": {m: round(med[m] / med["local"], 3) for m in modes[1:]},
                   "identical": identical, "profile": stats[top]["dask"],
                   "estimate": [estimate(stats[top], n) for n in (8, 16, 32, 64)]}
            if len(workers) > 1:
                row["speedup_1_to_2"] = round(med[f"local:{min(workers)}"] / med[top], 2)
            rows.append(row)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return rows


def markdown(rows: list[dict]) -> str:
    out = ["| scene | texels | local 2 proc. s | dask 1 worker s | dask 2 workers s | dask 2 / local | "
           "1 -> 2 workers | identical |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        w = r["wall_seconds"]
        out.append(f"| {r['scene']} ({r['quality']}) | {r['texels']} | {w['local']:.1f} | {w.get('local:1', float('nan')):.1f} | "
                   f"{w.get('local:2', float('nan')):.1f} | {r['overhead'].get('local:2', float('nan')):.3f} | "
                   f"{r.get('speedup_1_to_2', float('nan')):.2f}x | "
                   f"{'yes' if all(r['identical'].values()) else 'NO'} |")
    out += ["", "Task profile of the 2-worker bake, per pass:", "",
            "| scene | pass | tasks | wall s | median task s | max task s | MiB to workers | MiB from workers |",
            "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for p in r["profile"]["passes"]:
            out.append(f"| {r['scene']} | {p['kind']} | {p['tasks']} | {p['seconds']:.2f} | {p['task_seconds_median']:.3f} | "
                       f"{p['task_seconds_max']:.3f} | {p['bytes_to_workers'] / 2**20:.2f} | "
                       f"{p['bytes_from_workers'] / 2**20:.2f} |")
    out += ["", f"Estimate at more workers (serial client work + per pass: chunk waves, a {LATENCY * 1e3:.0f} ms round "
            f"trip each, the bounce map broadcast at {BANDWIDTH / 1e9:.2f} GB/s):", "",
            "| scene | serial s | 8 workers s | 16 s | 32 s | 64 s |", "|---|---|---|---|---|---|"]
    for r in rows:
        e = r["estimate"]
        out.append(f"| {r['scene']} | {e[0]['serial_seconds']:.1f} | " + " | ".join(f"{x['seconds']:.1f}" for x in e) + " |")
    return "\n".join(out)
