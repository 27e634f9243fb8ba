"""Frame timing: every pass of the renderer timed by name along a camera path, headless.

Clocks (docs/design.md §4.4): on Mesa's CPU rasterisers GL timer queries measure submission
only (a 12.5 ms full-screen pass read 0.05 ms), so there each pass is bracketed by ctx.finish()
and timed on time.perf_counter; on real GPUs each pass gets a GL_TIME_ELAPSED query. The frame
time is always CPU wall time from the first pass to a finish after the last.

Several shading modes are timed in one run, side by side: every frame of the path is rendered
once per mode, in an order that rotates each frame, so drift (thermal, other load) hits every
mode alike; the report gives each mode's frame median/p95 and its ratio to "flat".
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import moderngl
import numpy as np

from baker import atomic
from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Scene
from viewer.camera import View, start_view
from viewer.context import current_backend, headless_context, is_software
from viewer.options import FrameOptions
from viewer.renderer import Renderer

DEFAULT_SIZE = (1280, 720)  # pixels
WARMUP_FRAMES = 5  # rendered first and not recorded: shader compilation, first-touch allocation
PAN_DEG = 20.0  # one camera: the path pans this far either side of its direction
CLOCK_CPU = "cpu-finish"  # perf_counter around each pass with ctx.finish() before and after
CLOCK_GPU = "gl-timer-query"  # GL_TIME_ELAPSED per pass
BENCH_FPS = 30.0  # the dynamic occluders move as if the frames were this far apart
MODE_BUDGET = 1.5  # the goal: no shading mode's median frame above this multiple of "flat"
PROBE_BUDGET = 1.2  # the goal: ad+probes' median frame at most this multiple of ad's (docs/reflections.md)


def camera_path(scene: Scene, frames: int) -> list[View]:
    """A closed loop through the scene's cameras (position and target interpolated); with one
    camera a pan of +-PAN_DEG about it; with none an orbit of the overview view."""
    cams = scene.cameras
    if len(cams) >= 2:
        pos = np.array([c.position for c in cams] + [cams[0].position], np.float64)
        tgt = np.array([c.target for c in cams] + [cams[0].target], np.float64)
        fov = np.array([c.fov_y_deg for c in cams] + [cams[0].fov_y_deg])
        s = np.linspace(0, len(cams), frames, endpoint=False)
        i, f = np.floor(s).astype(int), (s - np.floor(s))[:, None]
        p, t = pos[i] * (1 - f) + pos[i + 1] * f, tgt[i] * (1 - f) + tgt[i + 1] * f
        fv = fov[i] * (1 - f[:, 0]) + fov[i + 1] * f[:, 0]
        return [View(pk, (tk - pk) / np.linalg.norm(tk - pk), float(fk)) for pk, tk, fk in zip(p, t, fv, strict=True)]
    base = start_view(scene)
    views = []
    for k in range(frames):
        phase = 2 * math.pi * k / frames
        if cams:  # pan: yaw about +Y
            a = math.radians(PAN_DEG) * math.sin(phase)
            pos, fwd = base.position, base.forward
        else:  # orbit the box centre
            a = phase
            lo, hi = scene.bounds()
            centre = (lo + hi) / 2
            pos = centre + _yaw(base.position - centre, a)
            fwd = base.forward
        views.append(View(np.array(pos, np.float64), _yaw(fwd, a), base.fov_y_deg))
    return views


def _yaw(v: np.ndarray, a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([c * v[0] - s * v[2], v[1], s * v[0] + c * v[2]])


class _CpuFinishTimer:
    """hook(name): finish the queue, time the pass, finish again (llvmpipe / softpipe)."""

    clock = CLOCK_CPU

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.times: dict[str, float] = {}

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        self.ctx.finish()
        t0 = time.perf_counter()
        yield
        self.ctx.finish()
        self.times[name] = (time.perf_counter() - t0) * 1000.0

    def collect(self) -> dict[str, float]:
        out, self.times = self.times, {}
        return out


class _GpuQueryTimer:
    """hook(name): one reusable GL_TIME_ELAPSED query per pass, read after the frame's finish."""

    clock = CLOCK_GPU

    def __init__(self, ctx: moderngl.Context) -> None:
        self.ctx = ctx
        self.queries: dict[str, moderngl.Query] = {}

    @contextlib.contextmanager
    def __call__(self, name: str) -> Iterator[None]:
        q = self.queries.get(name)
        if q is None:
            q = self.queries[name] = self.ctx.query(time=True)
        with q:
            yield

    def collect(self) -> dict[str, float]:
        return {name: q.elapsed / 1e6 for name, q in self.queries.items()}


def pass_timer(ctx: moderngl.Context):
    """The hook that times each pass by name: a finish of the queue around it on a software
    rasteriser (timer queries there see only submission), GL timer queries on a GPU."""
    return _CpuFinishTimer(ctx) if is_software(ctx) else _GpuQueryTimer(ctx)


def _stats(ms: list[float]) -> dict[str, float]:
    a = np.asarray(ms, np.float64)
    return {"median_ms": float(np.median(a)), "p95_ms": float(np.percentile(a, 95)), "mean_ms": float(a.mean())}


def bench(scene: Scene, bake: Bake, frames: int = 60, size: tuple[int, int] | None = DEFAULT_SIZE,
          ctx: moderngl.Context | None = None, warmup: int = WARMUP_FRAMES, variants: list | None = None,
          options: FrameOptions | None = None) -> dict:
    """Render `frames` headless frames along camera_path -> JSON-ready report (size None = DEFAULT_SIZE).

    options: the frame's (default: the scene's; the occluders walk at BENCH_FPS); variants
    (baker.variant.Variant): timed side by side (default: the options' own); each frame of the
    path is rendered once per variant, the order rotating by one variant per frame.
    Keys: scene, renderer, backend (viewer.context.current_backend: egl or osmesa),
    gl_version, clock, size, frames, warmup, mode (the first of modes),
    passes {name: stats}, frame {stats + fps_median}, samples {"frame": [ms...], name: [ms...]}
    (all three of the first mode), modes {mode: {passes, frame, samples, ratio}} with ratio = the
    mode's median frame / the baseline's (flat when timed, else the first mode), baseline;
    stats are median_ms, p95_ms, mean_ms.
    """
    if frames < 1:
        raise DirlightError(f"bench needs at least one frame, got {frames}")
    options = FrameOptions.for_scene(scene) if options is None else options
    variants = list(dict.fromkeys(variants or [options.variant]))
    for v in variants:  # every variant checked before anything is drawn
        replace(options, variant=v).check(scene, bake)
    modes = [str(v) for v in variants]
    size = DEFAULT_SIZE if size is None else tuple(size)
    ctx = headless_context() if ctx is None else ctx
    timer = pass_timer(ctx)
    renderer = Renderer(ctx, scene, bake, replace(options, variant=variants[0]))
    path = camera_path(scene, frames)
    samples: dict[str, dict[str, list[float]]] = {m: {"frame": []} for m in modes}
    try:
        for v in variants:  # compile every program and upload its maps before any timing
            renderer.update(variant=v)
        for k in range(-warmup, frames):
            frame = renderer.frame(path[k % frames], size, time=max(k, 0) / BENCH_FPS)
            for j in range(len(modes)):
                mode = modes[(j + k) % len(modes)]
                renderer.update(variant=variants[(j + k) % len(modes)])
                ctx.finish()
                t0 = time.perf_counter()
                renderer.render(frame, hook=timer)
                ctx.finish()
                frame_ms = (time.perf_counter() - t0) * 1000.0
                per_pass = timer.collect()
                if k < 0:
                    continue
                samples[mode]["frame"].append(frame_ms)
                for name, ms in per_pass.items():
                    samples[mode].setdefault(name, []).append(ms)
        names = [p.name for p in renderer.passes]
    finally:
        renderer.release()
    per_mode = {}
    for m in modes:
        frame_stats = _stats(samples[m]["frame"])
        frame_stats["fps_median"] = 1000.0 / frame_stats["median_ms"]
        per_mode[m] = {"passes": {n: _stats(samples[m][n]) for n in names}, "frame": frame_stats,
                       "samples": samples[m]}
    baseline = "flat" if "flat" in modes else modes[0]
    for m in modes:
        per_mode[m]["ratio"] = per_mode[m]["frame"]["median_ms"] / per_mode[baseline]["frame"]["median_ms"]
    first = per_mode[modes[0]]
    return {
        "scene": scene.name,
        "renderer": ctx.info["GL_RENDERER"],
        "backend": current_backend() or "window",
        "gl_version": ctx.info["GL_VERSION"],
        "clock": timer.clock,
        "size": list(size),
        "frames": frames,
        "warmup": warmup,
        "mode": modes[0],
        "passes": first["passes"],
        "frame": first["frame"],
        "samples": first["samples"],
        "modes": per_mode,
        "baseline": baseline,
    }


def _header(report: dict, title: str, extra: str) -> list[str]:
    """The two lines every bench table starts with: what was timed, and on what."""
    w, h = report["size"]
    return [f"{title}: {report['scene']}  {w}x{h}  {report['frames']} frames (+{report['warmup']} warm-up){extra}",
            f"renderer: {report['renderer']}  backend: {report.get('backend', 'egl')}  clock: {report['clock']}"]


def format_report(report: dict) -> str:
    """The report as a text table (one row per pass, then the frame)."""
    lines = [*_header(report, "dirlight bench", ""),
             f"{'pass':<14}{'median ms':>11}{'p95 ms':>10}{'mean ms':>10}{'share':>8}"]
    total = sum(s["median_ms"] for s in report["passes"].values()) or 1.0
    for name, s in report["passes"].items():
        lines.append(f"{name:<14}{s['median_ms']:>11.3f}{s['p95_ms']:>10.3f}{s['mean_ms']:>10.3f}"
                     f"{100 * s['median_ms'] / total:>7.1f}%")
    f = report["frame"]
    lines.append(f"{'frame':<14}{f['median_ms']:>11.3f}{f['p95_ms']:>10.3f}{f['mean_ms']:>10.3f}"
                 f"   {f['fps_median']:.1f} fps")
    lines[2:2] = [f"mode: {report['mode']}"]
    modes = report.get("modes", {})
    if len(modes) > 1:
        base = report["baseline"]
        lines += ["", f"modes side by side (interleaved), frame time; ratio to {base}:",
                  f"{'mode':<14}{'median ms':>11}{'p95 ms':>10}{'ratio':>8}"]
        for m, r in modes.items():
            lines.append(f"{m:<14}{r['frame']['median_ms']:>11.3f}{r['frame']['p95_ms']:>10.3f}{r['ratio']:>8.2f}")
        if base == "flat":
            worst = max(modes, key=lambda m: modes[m]["ratio"])
            verdict = "met" if modes[worst]["ratio"] <= MODE_BUDGET else "MISSED"
            lines.append(f"goal: no mode above {MODE_BUDGET}x flat: {verdict} (worst: {worst} "
                         f"{modes[worst]['ratio']:.2f}x)")
        for c in probe_costs(report):
            verdict = "met" if c["frame_ratio"] <= PROBE_BUDGET else "MISSED"
            lines.append(f"probes ({c['mode']} against {c['without']}): {c['pass']} pass {c['pass_ms']:.3f} ms against "
                         f"{c['without_ms']:.3f} ms: {c['probes_ms']:+.3f} ms; frame {c['frame_ratio']:.3f}x "
                         f"(goal <= {PROBE_BUDGET}x: {verdict})")
    return "\n".join(lines)


def probe_costs(report: dict) -> list[dict]:
    """The reflection probes' own cost per pair of modes timed side by side (ad and ad+probes,
    ad+sun and ad+probes+sun): they are drawn inside the lightmap (or G-buffer) pass
    (viewer/passes/reflections.py says why), so their pass is that pass's difference between the
    two modes. -> [{mode, without, pass, pass_ms, without_ms, probes_ms, frame_ratio}]."""
    from baker.variant import Variant

    modes = report.get("modes", {})
    out = []
    for m in modes:
        variant = Variant.parse(m)
        other = str(variant.with_probes(False))
        if not variant.probes or other not in modes:
            continue
        name = "gbuffer" if "gbuffer" in modes[m]["passes"] else "lightmap"
        with_ms, without_ms = modes[m]["passes"][name]["median_ms"], modes[other]["passes"][name]["median_ms"]
        out.append({"mode": m, "without": other, "pass": name, "pass_ms": with_ms, "without_ms": without_ms,
                    "probes_ms": with_ms - without_ms,
                    "frame_ratio": modes[m]["frame"]["median_ms"] / modes[other]["frame"]["median_ms"]})
    return out


def write_chart(report: dict, out_png: str | Path) -> Path:
    """PNG chart: per-pass times stacked over the frame index, frame time as a line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_png)
    names = list(report["passes"])
    x = np.arange(report["frames"])
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    try:
        ax.stackplot(x, *[report["samples"][n] for n in names], labels=names, alpha=0.85)
        ax.plot(x, report["samples"]["frame"], color="black", linewidth=1.2, label="frame")
        w, h = report["size"]
        ax.set_title(f"{report['scene']}  {w}x{h}  {report['renderer']}  ({report['clock']})", fontsize=9)
        ax.set_xlabel("frame")
        ax.set_ylabel("ms")
        ax.set_xlim(0, max(report["frames"] - 1, 1))
        ax.set_ylim(0, None)
        ax.legend(loc="upper right", fontsize=8)
        fig.tight_layout()
        atomic.write_file(out, lambda tmp: fig.savefig(tmp, format="png"))
    finally:
        plt.close(fig)
    return out


DISPLAY_ARMS = ("plain", "panel", "fxaa")  # bench_display's configurations
PANEL_LAYOUT = "panel_layout"  # the panel arm's CPU layout (Panel.build), timed as if a pass
PANEL_BUDGET = 0.05  # the goal: the panel costs under 5% of the frame


def bench_display(scene: Scene, bake: Bake, arms: list[str], frames: int = 60,
                  size: tuple[int, int] | None = DEFAULT_SIZE, ctx: moderngl.Context | None = None,
                  warmup: int = WARMUP_FRAMES, options: FrameOptions | None = None) -> dict:
    """walk's display additions timed against the plain frame, interleaved like `bench`'s modes:
    every frame of camera_path is rendered once per arm, the order rotating each frame.

    arms: "plain" (the frame as bench draws it), "panel" (+ viewer.panel.Panel built and drawn,
    its CPU layout inside the timed span, fed with the bench's own pass times as in walk) and
    "fxaa" (+ the FXAA pass). -> {scene, renderer, clock, size, frames, warmup, mode, arms:
    {arm: {frame: stats, passes: {name: stats}, ratio}}, baseline: "plain"}; ratio = the arm's
    median frame / plain's; the panel arm's passes also hold PANEL_LAYOUT, its CPU layout.
    The medians' ratio carries the frame's own spread; the arm's own work (its pass, and the
    panel's layout) against plain's median frame does not, and format_display_report gives both.
    """
    from viewer.panel import Panel, TimingHistory, WalkState

    bad = [a for a in arms if a not in DISPLAY_ARMS]
    if bad or not arms:
        raise DirlightError(f"unknown display arms {bad} ({', '.join(DISPLAY_ARMS)})")
    arms = list(dict.fromkeys(["plain", *arms]))
    size = DEFAULT_SIZE if size is None else tuple(size)
    ctx = headless_context() if ctx is None else ctx
    timer = pass_timer(ctx)
    renderer = Renderer(ctx, scene, bake, options)
    panel = Panel() if "panel" in arms else None
    state, history = WalkState(exposure=scene.exposure), TimingHistory()
    path = camera_path(scene, frames)
    samples: dict[str, dict[str, list[float]]] = {a: {"frame": []} for a in arms}
    try:
        for k in range(-warmup, frames):
            frame = renderer.frame(path[k % frames], size, time=max(k, 0) / BENCH_FPS)
            for j in range(len(arms)):
                arm = arms[(j + k) % len(arms)]
                renderer.update(aa="fxaa" if arm == "fxaa" else "none", panel=arm == "panel")
                ctx.finish()
                t0 = time.perf_counter()
                if arm == "panel":
                    panel.new_frame(size, 1.0 / BENCH_FPS)
                    panel.build(state, renderer, history)
                    renderer.set_panel(panel.end_frame())
                layout_ms = (time.perf_counter() - t0) * 1000.0
                renderer.render(frame, hook=timer)
                ctx.finish()
                frame_ms = (time.perf_counter() - t0) * 1000.0
                per_pass = timer.collect()
                if arm == "panel":
                    per_pass[PANEL_LAYOUT] = layout_ms
                history.push({n: v for n, v in per_pass.items() if n != PANEL_LAYOUT}, frame_ms)
                if k < 0:
                    continue
                samples[arm]["frame"].append(frame_ms)
                for name, ms in per_pass.items():
                    samples[arm].setdefault(name, []).append(ms)
    finally:
        renderer.release()
        if panel is not None:
            panel.destroy()
    out = {a: {"frame": _stats(s["frame"]), "passes": {n: _stats(v) for n, v in s.items() if n != "frame"}}
           for a, s in samples.items()}
    for a in arms:
        out[a]["ratio"] = out[a]["frame"]["median_ms"] / out["plain"]["frame"]["median_ms"]
    return {"scene": scene.name, "renderer": ctx.info["GL_RENDERER"], "backend": current_backend() or "window",
            "clock": timer.clock, "size": list(size), "frames": frames, "warmup": warmup, "mode": str(renderer.variant),
            "arms": out, "baseline": "plain"}


def format_display_report(report: dict) -> str:
    """bench_display's report as a table: each arm's frame median / p95, its own pass, the ratio."""
    lines = [*_header(report, "dirlight bench (display)", f", mode {report['mode']}, arms interleaved"),
             f"{'arm':<8}{'frame median ms':>17}{'p95 ms':>10}{'own pass ms':>13}{'ratio':>8}"]
    for arm, r in report["arms"].items():
        own = r["passes"].get(arm, {}).get("median_ms")
        own_text = f"{own:>13.3f}" if own is not None else f"{'-':>13}"
        lines.append(f"{arm:<8}{r['frame']['median_ms']:>17.3f}{r['frame']['p95_ms']:>10.3f}{own_text}{r['ratio']:>8.3f}")
    plain = report["arms"]["plain"]["frame"]["median_ms"]
    for arm, r in report["arms"].items():
        if arm == "plain":
            continue
        own = sum(r["passes"][n]["median_ms"] for n in (arm, PANEL_LAYOUT) if n in r["passes"])
        what = "layout + pass" if arm == "panel" else "pass"
        lines.append(f"{arm}: {what} {own:.3f} ms = {100 * own / plain:.1f}% of the plain frame; "
                     f"the frames' medians {100 * (r['ratio'] - 1):+.1f}%")
    if "panel" in report["arms"]:
        r = report["arms"]["panel"]
        own = (r["passes"]["panel"]["median_ms"] + r["passes"][PANEL_LAYOUT]["median_ms"]) / plain
        cost = max(own, r["ratio"] - 1.0)
        verdict = "met" if cost < PANEL_BUDGET else "MISSED"
        lines.append(f"goal: the panel under {100 * PANEL_BUDGET:.0f}% of the frame (the larger of the two): "
                     f"{verdict} ({100 * cost:.1f}%)")
    return "\n".join(lines)


def pass_medians(renderer: Renderer, timer, view: View, size, frames: int, warmup: int) -> dict[str, float]:
    """Median ms of every pass over `frames` frames at `view` (after `warmup` untimed ones), as
    the renderer is set now; timer: viewer.bench.pass_timer."""
    frame = renderer.frame(view, size)
    samples: dict[str, list[float]] = {}
    for k in range(-warmup, frames):
        renderer.render(frame, hook=timer)
        renderer.ctx.finish()
        per_pass = timer.collect()
        if k >= 0:
            for name, ms in per_pass.items():
                samples.setdefault(name, []).append(ms)
    return {name: float(np.median(v)) for name, v in samples.items()}
