"""Where a bake's time goes: one bake with every stage timed, beside its trace time.

    dirlight study stages SCENE [--quality draft] [--workers 2] [--json F] [bake flags...]

Wraps the functions baker.bake calls (by name, in its module: nothing in bake.py changes) with
timers that charge each second to the innermost stage running (directional_maps' own dilations
count as "dilate", not twice), bakes into a temporary folder, and prints one table: each stage's
seconds, share of the bake and calls, the trace (the worker passes), and what no stage claimed
("other": the loop's own numpy, the bake key, the manifest). The numbers are the bake's own
wall clock (time.perf_counter), on the bake's worker count, and the main process's CPU time
per stage (time.process_time: all its threads; the trace's rays are cast in the workers, so its
CPU column is the parent's waiting plus what its thread beside the passes computed meanwhile).
Stages run on that thread get rows of their own below "other", outside the sum. On a shared
machine the CPU column is the steadier measure of what a stage costs. Run it once before timing: a first run in a fresh checkout also
compiles the numba kernels (cached in __pycache__ after that).
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import threading
import time
from collections import defaultdict
from pathlib import Path

from dirlight import args as args_

# (module attribute path, stage name). Order: the table's rows.
STAGES = (
    ("bake.prepare", "setup: atlas + texels + push"),
    ("bake.filter_labels", "setup: chart labels"),
    ("integrate.bounce_albedo", "setup: bounce albedo"),
    ("bake.Workers.__init__", "workers: fork + BVH"),
    ("bake.Workers.run_pass", "trace (worker passes)"),
    ("bake.chart_filter", "chart filter (order 2, gather)"),
    ("denoise.denoise_gather", "OIDN denoise (gather)"),
    ("post.chart_filter", "chart filter (order 0, directions)"),
    ("bake.dilate", "dilate"),
    ("bake.to_map", "to_map"),
    ("bake._save_checkpoint", "checkpoint"),
    ("bake.constrain_normal_irradiance", "exact-normal constraint"),
    ("bake.sun_mask_map", "sun mask"),
    ("seams.prepare", "seams: find + build"),
    ("seams.stitch_named", "seams: solve"),
    ("directional.directional_texels", "directional fit"),
    ("bake.directional_maps", "directional maps (rest)"),
    ("probes.bake_probes", "probes"),
    ("props.bake_props", "prop volumes"),
    ("bake.write_bake", "write bake folder"),
)


BESIDE = " (on a thread, beside the trace)"  # a stage's row when the bake ran it off the main thread


class Timers:
    """Exclusive (self) time per stage: a stack of running stages; time goes to the top one.
    A stage called on another thread (baker.bake runs the bounce albedo and the checkpoints beside
    the passes) is timed on its own, under its name + BESIDE, and claims none of the main thread's
    time: its wall seconds overlap the stages the main thread ran meanwhile."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.cpu: dict[str, float] = defaultdict(float)  # this process's CPU seconds (all its threads)
        self.calls: dict[str, int] = defaultdict(int)
        self.stack: list[list] = []  # [name, wall and CPU start of its current self-time slice]

    def wrap(self, name: str, fn):
        def beside(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds[name + BESIDE] += time.perf_counter() - start
                self.calls[name + BESIDE] += 1

        def timed(*args, **kwargs):
            if threading.current_thread() is not threading.main_thread():
                return beside(*args, **kwargs)
            now, cpu = time.perf_counter(), time.process_time()
            if self.stack:
                top = self.stack[-1]
                self.seconds[top[0]] += now - top[1]
                self.cpu[top[0]] += cpu - top[2]
            self.stack.append([name, now, cpu])
            self.calls[name] += 1
            try:
                return fn(*args, **kwargs)
            finally:
                end, cend = time.perf_counter(), time.process_time()
                n, start, cstart = self.stack.pop()
                self.seconds[n] += end - start
                self.cpu[n] += cend - cstart
                if self.stack:
                    self.stack[-1][1] = end
                    self.stack[-1][2] = cend

        timed.__wrapped__ = fn
        return timed


def _patch(timers: Timers) -> list:
    """Install the timers; -> what to restore."""
    import importlib

    undo = []
    for path, name in STAGES:
        mod_name, *attrs = path.split(".")
        owner = importlib.import_module(f"baker.{mod_name}")
        for a in attrs[:-1]:
            owner = getattr(owner, a)
        old = getattr(owner, attrs[-1])
        setattr(owner, attrs[-1], timers.wrap(name, old))
        undo.append((owner, attrs[-1], old))
    return undo


def profile_bake(scene, cfg) -> dict:
    """Bake `scene` with `cfg` into a temporary folder, every stage timed -> the stage table as a
    dict: rows (stage, seconds, calls), total seconds, trace seconds and the bake's stats."""
    from baker import bake
    from baker.bakefolder import read_manifest

    timers = Timers()
    undo = _patch(timers)
    try:
        with tempfile.TemporaryDirectory(prefix="dirlight-stages-") as tmp:
            folder = Path(tmp) / "s.bake"
            t = time.perf_counter()
            bake.bake(scene, cfg, out=folder, force=True, log=lambda *a: None)
            total = time.perf_counter() - t
            stats = read_manifest(folder)["stats"]
    finally:
        for owner, attr, old in reversed(undo):
            setattr(owner, attr, old)
    rows = [(name, timers.seconds.get(name, 0.0), timers.calls.get(name, 0), timers.cpu.get(name, 0.0))
            for _, name in STAGES]
    other = total - sum(r[1] for r in rows)
    rows.append(("other (unclaimed)", other, 0, None))
    rows += [(name + BESIDE, timers.seconds[name + BESIDE], timers.calls[name + BESIDE], None)
             for _, name in STAGES if timers.calls.get(name + BESIDE)]  # overlapped: not in the total's sum
    trace = timers.seconds.get("trace (worker passes)", 0.0)
    return {"scene": scene.name, "quality": cfg.quality, "workers": cfg.workers, "texels": stats["texels"],
            "triangles": stats["triangles"], "total_seconds": total, "trace_seconds": trace,
            "ratio": total / trace if trace > 0 else None,
            "rows": [{"stage": n, "seconds": s, "calls": c, "cpu_seconds": u} for n, s, c, u in rows],
            "load_average": os.getloadavg()[0],
            "manifest_seconds": stats["seconds"], "manifest_trace_seconds": stats["trace_seconds"],
            "rays_per_second": stats["rays_per_second"]}


def markdown(res: dict) -> str:
    total = res["total_seconds"]
    lines = [f"{res['scene']} ({res['quality']}, {res['workers']} workers, {res['triangles']} triangles, "
             f"{res['texels']} texels): bake {total:.1f} s, trace {res['trace_seconds']:.1f} s, "
             f"bake / trace {res['ratio']:.2f}x (load average {res['load_average']:.1f} at the end)",
             "", "| stage | seconds | share | calls | main-process CPU s |", "|---|---|---|---|---|"]
    for r in res["rows"]:
        if r["seconds"] >= 0.0005 or r["calls"]:
            cpu = "" if r["cpu_seconds"] is None else f"{r['cpu_seconds']:.2f}"
            lines.append(f"| {r['stage']} | {r['seconds']:.2f} | {r['seconds'] / total:.1%} | {r['calls']} | {cpu} |")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="dirlight study stages", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("scene", type=Path)
    args_.add_bake_args(ap, where=False)
    ap.add_argument("--json", type=Path, help="also write the table's numbers as JSON")
    return ap


def command(args) -> int:
    scene = args_.load(args.scene)
    res = profile_bake(scene, args_.bake_config(scene, args))
    print(markdown(res))
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
