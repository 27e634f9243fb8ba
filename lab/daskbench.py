"""`dirlight study daskbench SCENE...`: the local two-process bake against the same bake on a local Dask
cluster of 1 and 2 workers, each the `dirlight bake` command a user runs, interleaved: its wall
seconds from start to exit and the bake's own (bake(), from its manifest), the overhead ratios,
whether the bakes are identical bit for bit, the task profile per pass (time per task, bytes
moved), and from it a paper estimate of the bake at 8-64 workers (docs/design.md §1.3)."""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from baker.bake import CHUNK_TEXELS
from baker.bakefolder import read_bake
from baker.scene import load_scene
from dirlight import args as args_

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


def _one(path: Path, quality: str, out: Path, dask: str | None) -> tuple[float, dict]:
    """One `dirlight bake --force` command in a process of its own -> its wall seconds, from its
    start to its exit (the interpreter's start, the imports and a local cluster's processes
    included, none of them carried from one measured bake to the next), and its manifest's stats
    (their "seconds": the bake() call's own)."""
    cmd = [sys.executable, "-m", "dirlight", "bake", str(path), "--quality", quality, "--out", str(out), "--force"]
    t = time.perf_counter()
    r = subprocess.run(cmd + (["--dask", dask] if dask else []), capture_output=True, text=True)
    wall = time.perf_counter() - t
    if r.returncode != 0:
        raise RuntimeError(f"the bake failed ({r.returncode}): {r.stderr[-2000:]}")
    return wall, json.loads((out / "manifest.json").read_text())["stats"]


def estimate(stats: dict, workers: int) -> dict:
    """The bake's seconds at `workers` single-thread workers, from one run's stats on a local
    cluster: per pass, its summed task seconds spread in waves over the workers, one unit of work
    per wave each (a ray pass's unit is a seed chunk, the smallest task there can be; the probes'
    and the prop volumes' is their own task), a scheduler round trip per wave, and the bounce map's
    broadcast to every worker at BANDWIDTH through one link; everything outside the passes (the
    atlas, the filter and dilation between passes, the seams, the fit, the reflection probes,
    writing) stays serial on the client (Amdahl)."""
    d = stats["dask"]
    chunks = -(-stats["texels"] // CHUNK_TEXELS)
    serial = stats["seconds"] - sum(p["seconds"] for p in d["passes"])
    t = 0.0
    for p in d["passes"]:
        units = chunks if p["kind"] in ("direct", "gather") else max(p["tasks"], 1)
        waves = -(-units // workers)
        bcast = (p["bytes_to_workers"] / max(d["workers"], 1)) * workers / BANDWIDTH
        t += waves * (p["task_seconds_sum"] / units + LATENCY) + bcast
    return {"workers": workers, "seconds": round(serial + t, 1), "serial_seconds": round(serial, 1),
            "speedup_vs_measured": round(stats["seconds"] / (serial + t), 2)}


def run(scenes: list[Path], quality: str = "default", repeat: int = 1, workers: tuple[int, ...] = (1, 2),
        log=print) -> list[dict]:
    rows = []
    for path in scenes:
        scene = load_scene(path)
        tmp = Path(tempfile.mkdtemp(prefix="daskbench-"))
        try:
            modes = ["local"] + [f"local:{n}" for n in workers]
            walls: dict[str, list[float]] = {m: [] for m in modes}
            bakes: dict[str, list[float]] = {m: [] for m in modes}
            stats: dict[str, dict] = {}
            for r in range(repeat):
                for m in (modes if r % 2 == 0 else modes[::-1]):  # A B C, C B A, ...: drift cancels
                    wall, st = _one(path, quality, tmp / m.replace(":", "_"), None if m == "local" else m)
                    walls[m].append(wall)
                    bakes[m].append(st["seconds"])
                    stats[m] = st
                    log(f"{scene.name} {m}: {wall:.1f} s (bake() {st['seconds']:.1f} s)")
            identical = {m: same_bake(tmp / "local", tmp / m.replace(":", "_")) for m in modes[1:]}
            med = {m: float(np.median(v)) for m, v in walls.items()}
            med_bake = {m: float(np.median(v)) for m, v in bakes.items()}
            pairs = {m: [round(d / loc, 3) for loc, d in zip(walls["local"], walls[m], strict=True)] for m in modes[1:]}
            top = f"local:{max(workers)}"
            row = {"scene": scene.name, "quality": quality, "texels": stats["local"]["texels"],
                   "triangles": stats["local"]["triangles"], "repeat": repeat, "wall_seconds": med,
                   "bake_seconds": med_bake, "pair_overheads": pairs,
                   "bake_overhead": {m: round(med_bake[m] / med_bake["local"], 3) for m in modes[1:]},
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
    nan = float("nan")
    out = ["The `dirlight bake` command, start to exit (medians; bake() alone, from the manifests, in brackets):", "",
           "| scene | texels | local 2 proc. s | dask 1 worker s | dask 2 workers s | dask 2 / local | "
           "dask 2 / local, each pair | 1 -> 2 workers | identical |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        w, b = r["wall_seconds"], r["bake_seconds"]
        pairs = ", ".join(f"{x:.3f}" for x in r["pair_overheads"].get("local:2", []))
        out.append(f"| {r['scene']} ({r['quality']}) | {r['texels']} | {w['local']:.1f} ({b['local']:.1f}) | "
                   f"{w.get('local:1', nan):.1f} ({b.get('local:1', nan):.1f}) | "
                   f"{w.get('local:2', nan):.1f} ({b.get('local:2', nan):.1f}) | "
                   f"**{r['overhead'].get('local:2', nan):.3f}** ({r['bake_overhead'].get('local:2', nan):.3f}) | "
                   f"{pairs} | {r.get('speedup_1_to_2', nan):.2f}x | "
                   f"{'yes' if all(r['identical'].values()) else 'NO'} |")
    out += ["", "Task profile of the 2-worker bake, per pass:", "",
            "| scene | pass | tasks | wall s | median task s | max task s | MiB to workers | MiB from workers |",
            "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        for p in r["profile"]["passes"]:
            out.append(f"| {r['scene']} | {p['kind']} | {p['tasks']} | {p['seconds']:.2f} | {p['task_seconds_median']:.3f} | "
                       f"{p['task_seconds_max']:.3f} | {p['bytes_to_workers'] / 2**20:.2f} | "
                       f"{p['bytes_from_workers'] / 2**20:.2f} |")
    out += ["", f"Estimate at more workers (the serial client work + per pass: waves of seed chunks, or of the probes' "
            f"and prop volumes' tasks, a {LATENCY * 1e3:.0f} ms round trip each, the bounce map broadcast at "
            f"{BANDWIDTH / 1e9:.2f} GB/s):", "",
            "| scene | serial s | 8 workers s | 16 s | 32 s | 64 s |", "|---|---|---|---|---|---|"]
    for r in rows:
        e = r["estimate"]
        out.append(f"| {r['scene']} | {e[0]['serial_seconds']:.1f} | " + " | ".join(f"{x['seconds']:.1f}" for x in e) + " |")
    return "\n".join(out)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study daskbench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scenes", type=Path, nargs="+")
    p.add_argument("--quality", default="default", choices=["draft", "default", "high"])
    p.add_argument("--repeat", type=int, default=1, help="runs of each, interleaved; medians are reported")
    p.add_argument("--json", type=Path, help="also write the rows as JSON")

    return p


def command(args) -> int:
    import json

    rows = run(args.scenes, args.quality, max(1, args.repeat), log=args_.log)
    print(markdown(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1, sort_keys=True))
    return 0 if all(all(r["identical"].values()) for r in rows) else 1


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
