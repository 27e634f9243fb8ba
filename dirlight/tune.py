"""`dirlight tune SCENE --flip F | --mae M [--mae4 M]`: the cheapest bake settings and shading mode
whose measured error meets a budget on every camera of the scene (docs/tune.md).

What it searches (the knobs that cost bake time, bytes or frame time):
- texel density (`DENSITY` x the scene's [bake] texel_density), gather samples (`SAMPLES`) and
  bounces (`BOUNCES`); the scene's own values are added to their ladders;
- per-mesh texel scales ([[mesh]] name, texel_scale = 2^k, k in `MESH_EXPONENTS`), spent where the
  error is: the mesh whose pixels carry the largest share of the error (per-pixel FLIP, or |dY| for
  MAE budgets, attributed through embree primary rays) is refined; the meshes with less than
  COARSEN_SHARE of the mean error per pixel, and those no camera sees, are coarsened together;
- the representation: every base of `BASES` (flat, dominant, ad, sh and, with a sun layer, their
  +sun twins) is measured on every bake: one bake holds them all, so a mode costs renders, not bakes;
- the reflection probes (docs/reflections.md), where the scene names [[reflection_probe]] entries: their
  resolution (`PROBE_RESOLUTIONS`, the scene's own added; the knob `probes`) and whether to use
  them at all (mode ad+probes, and its +sun twin, among the modes, their bytes in its cost). A
  choice without them drops the scene's [[reflection_probe]] tables from the patch: a scene whose
  budget the pair meets alone bakes and stores no probes.

The search (`Tuner.run`) is greedy coordinate descent from the cheap end, not the product of the
knobs: from the cheapest point it bakes each one-notch step up (density, samples, bounces, refine
the worst mesh) and moves to the step with the largest error drop per unit of cost, until some
(bake, mode) meets the budget; then it prunes: one-notch steps down (and coarsening a mesh) from
the cheapest passing pair, taken while they still pass and cost less. Error of a pair = the worst
camera's metric over the budget (`excess`, 1 = on budget; the largest over several budgets).
Cost of a pair = the mean (weighted: `weights`, equal by default) of its bake seconds, lightmap
bytes and frame ms, each over the same figure for the scene as shipped (its [bake] settings and
default mode), all measured in this run; the bake seconds the search ranks by are a least-squares
fit a + b rays + c texels over every bake measured (`Tuner.bake_model`), as one bake's own seconds
scatter by up to 2x on this shared 2-core machine; the report gives both.

References (`Reference`): Mitsuba pieces of `piece_spp` samples, seeds 0, 1, 2, ... (cached by
viewer.reference); the even seeds make one half, the odd the other; pieces are added to both
halves until the halves differ by less than a third of every budget (FLIP and MAE per pixel, MAE4
on 4 x 4 blocks) or `max_pieces` per half is reached: then the budget is below what the reference
resolves, and the tune says so. The reference is the mean of both halves.

Bakes go into `<scene folder>/<name>.tune/`, one folder per bake key, and are reused: an
interrupted tune resumes from its finished bakes (and an unfinished bake from its checkpoint).
"""

from __future__ import annotations

import json
import math
import re
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from baker import atomic
from baker.errors import DirlightError
from baker.scene import Scene, mesh_key
from baker.variant import Base, Variant, default_variant

DENSITY = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0)  # x the scene's [bake] texel_density
SAMPLES = (32, 64, 128, 256, 512)  # gather rays per texel per pass
BOUNCES = (1, 2, 3, 4, 6, 8, 12)
MESH_EXPONENTS = (-2, -1, 0, 1, 2)  # [[mesh]] texel_scale = 2^k
BASES = (Base.FLAT, Base.DOMINANT, Base.AD, Base.SH)  # cheapest first (viewer.shading.storage_bytes); + their +sun twins
KNOBS = ("density", "samples", "bounces")  # + "probes" where the scene names reflection probes
PROBE_RESOLUTIONS = (16, 32, 64, 128)  # texels a side of every reflection probe (baker/reflections.py)
COARSEN_SHARE = 0.75  # the prune coarsens, together, the meshes with less than this x the mean error per pixel
METRICS = {"flip": "FLIP", "rel_mae": "rel. MAE", "rel_mae_block4": "rel. MAE 4x4"}
PIECE_SPP = 1024  # samples per reference piece: the spp the other commands' references use (cached)
MAX_PIECES = 8  # per half: 8192 spp per half, 16384 in the reference
NOISE_SHARE = 1.0 / 3.0  # the halves must differ by less than this share of the budget
BENCH_FRAMES = 12  # frames per mode for frame_ms (1280 x 720, interleaved)
BENCH_SIZE = (1280, 720)
SSAA = 8  # the re-measure of the chosen configuration: as compare and accuracy
SSAA_OCCLUDERS = 4  # the --occluders phase's, as shadowstudy and propstudy
# the search's supersampling: as the re-measure's. At 4 the courtyard's renders were 5x faster but read
# FLIP 0.0018 higher at its default (0.0316 against 0.0298), and 0.0014 lower at another pair: a
# budget near a scene's floor became unreachable, and a pair that passed at 4 failed at 8
SEARCH_SSAA = 8
SWEEP_NOTCHES = 2  # the report's per-knob sweeps: this many notches either way through the choice
JUDGE_TRIES = 6  # passing pairs re-rendered at the re-measure's ssaa, cheapest first, before the fresh bake
MODEL_MIN = 4  # bakes measured before bake time is ranked by the fitted model, not each bake's own seconds
COST_KEYS = ("bake_seconds", "bytes", "frame_ms")  # the cost: their ratios to the scene as shipped, weighted


@dataclass(frozen=True)
class Budget:
    metric: str  # a METRICS key
    value: float

    def label(self) -> str:
        return f"{METRICS[self.metric]} {self.value:g}"


@dataclass(frozen=True)
class Point:
    """One bake configuration: ladder values and per-mesh exponents (sorted (name, k), k != 0)."""

    density: float  # multiplier of the scene's texel_density
    samples: int
    bounces: int
    mesh: tuple = ()
    probes: int = 0  # texels a side of every reflection probe; 0 where the scene names none

    def scales(self) -> dict[str, float]:
        return {name: 2.0 ** k for name, k in self.mesh}

    def exponent(self, name: str) -> int:
        return dict(self.mesh).get(name, 0)

    def with_mesh(self, name: str, k: int) -> Point:
        d = dict(self.mesh)
        d[name] = k
        return replace(self, mesh=tuple(sorted((n, e) for n, e in d.items() if e != 0)))

    def label(self) -> str:
        m = ", ".join(f"{n} x{2.0 ** k:g}" for n, k in self.mesh)
        return (f"density x{self.density:g}, {self.samples} samples, {self.bounces} bounces"
                + (f", probes {self.probes}²" if self.probes else "") + (f", {m}" if m else ""))


@dataclass
class Ladders:
    density: tuple
    samples: tuple
    bounces: tuple
    probes: tuple = (0,)  # reflection probe resolutions; (0,): the scene names none

    @staticmethod
    def of(scene: Scene) -> Ladders:
        b = scene.bake
        named = scene_probe_resolution(scene)
        return Ladders(tuple(sorted(set(DENSITY) | {1.0})), tuple(sorted(set(SAMPLES) | {b.samples})),
                       tuple(sorted(set(BOUNCES) | {b.bounces})),
                       tuple(sorted(set(PROBE_RESOLUTIONS) | {named})) if named else (0,))

    def knobs(self) -> tuple[str, ...]:
        return KNOBS + (("probes",) if len(self.probes) > 1 else ())

    def step(self, p: Point, knob: str, d: int) -> Point | None:
        """p with `knob` one notch up (d = 1) or down (d = -1); None past the ladder's end."""
        ladder = getattr(self, knob)
        i = ladder.index(getattr(p, knob)) + d
        return replace(p, **{knob: ladder[i]}) if 0 <= i < len(ladder) else None

    def cheapest(self) -> Point:
        return Point(self.density[0], self.samples[0], self.bounces[0], probes=self.probes[0])


def scene_probe_resolution(scene: Scene) -> int:
    """The resolution of the scene's [[reflection_probe]] entries (the largest where they differ), 0
    where it names none: the probes knob's value at the scene as shipped."""
    return max((int(e.resolution) for e in getattr(scene, "reflection_probes", []) or []), default=0)


def probe_bytes(scene: Scene, resolution: int) -> int:
    """Stored bytes of the scene's reflection probes at `resolution` (baker.reflections.bytes_at)."""
    from baker.reflections import bytes_at

    n = len(getattr(scene, "reflection_probes", []) or [])
    return n * bytes_at(resolution) if n and resolution else 0


def excess(errors: dict, budgets: list[Budget]) -> float:
    """The worst budget's error over its value (<= 1: the budget is met)."""
    return max(errors[b.metric] / b.value for b in budgets)


# ---------------------------------------------------------------- references
@dataclass
class Reference:
    """One camera's reference: the mean of both halves, and what the halves say about its noise."""

    camera: str
    image: np.ndarray  # (h, w, 3) float32
    spp: int  # in the mean of both halves
    noise: dict  # metric -> the halves' difference
    resolved: dict  # budget metric -> noise < NOISE_SHARE x budget
    seconds: float  # render time of its pieces (cached pieces: as rendered then)


def image_metrics(ours: np.ndarray, ref: np.ndarray, exposure: float) -> dict:
    """flip, rel_mae (per pixel), rel_mae_block4 and the FLIP map of ours against ref: viewer.compare's."""
    from viewer.compare import image_metrics as compare_metrics

    res = compare_metrics(ours, ref, exposure)
    return {"flip": float(res["flip_mean"]), "rel_mae": float(res["rel_mae"]),
            "rel_mae_block4": float(res["rel_mae_block4"]), "flip_map": res["flip_map"]}


def render_reference(scene: Scene, camera, budgets: list[Budget], piece_spp: int = PIECE_SPP,
                     max_pieces: int = MAX_PIECES, log=print) -> Reference:
    """Add reference pieces (seed 2k to one half, 2k + 1 to the other) until the halves differ by
    less than NOISE_SHARE of every budget, or max_pieces per half."""
    from viewer.reference import render_reference_timed

    halves: list[list[np.ndarray]] = [[], []]
    seconds = 0.0
    while True:
        k = len(halves[0])
        for h in (0, 1):
            r = render_reference_timed(scene, camera, spp=piece_spp, seed=2 * k + h)
            halves[h].append(r.image.astype(np.float64))
            seconds += r.seconds
        a, b = (np.mean(h, axis=0).astype(np.float32) for h in halves)
        noise = {k2: v for k2, v in image_metrics(a, b, scene.exposure).items() if k2 != "flip_map"}
        resolved = {bd.metric: noise[bd.metric] < NOISE_SHARE * bd.value for bd in budgets}
        log(f"tune: reference {camera.name}: {2 * (k + 1) * piece_spp} spp, halves differ by "
            + ", ".join(f"{METRICS[m]} {noise[m]:.4f}" for m in dict.fromkeys(bd.metric for bd in budgets)))
        if all(resolved.values()) or k + 1 >= max_pieces:
            image = ((a.astype(np.float64) + b) / 2).astype(np.float32)
            return Reference(camera.name, image, 2 * (k + 1) * piece_spp, noise, resolved, seconds)


# ---------------------------------------------------------------- mesh attribution
def mesh_ids(scene: Scene, camera, size: tuple[int, int]) -> np.ndarray:
    """(h, w) int32: the index in scene.meshes seen through each pixel centre (-1: none), by embree
    primary rays through the reference's pinhole."""
    from baker.tracer import Tracer
    from viewer.camera import View, pixel_rays

    view = View.from_camera(camera)
    tris = np.concatenate([np.asarray(m.positions, np.float32)[m.indices] for m in scene.meshes])
    owner = np.repeat(np.arange(len(scene.meshes)), [len(m.indices) for m in scene.meshes])
    d = pixel_rays(view, size).reshape(-1, 3)
    o = np.broadcast_to(np.asarray(view.position, np.float64), d.shape)
    hit = Tracer(tris).intersect(o, d)
    prim = np.asarray(hit["primID"])
    ids = np.where(np.asarray(hit["geomID"]) >= 0, owner[np.clip(prim, 0, len(owner) - 1)], -1)
    return ids.reshape(size[1], size[0]).astype(np.int32)




# ---------------------------------------------------------------- the tuner
@dataclass
class Evaluation:
    point: Point
    key: str  # bake key
    folder: str
    bake_seconds: float
    texels: int
    errors: dict  # mode -> camera -> {flip, rel_mae, rel_mae_block4}
    worst: dict = field(default_factory=dict)  # mode -> metric -> worst camera's value
    rays: int = 0  # the bake's rays (its manifest's stats): with texels, what the bake-time model reads

    def to_json(self) -> dict:
        return {"point": point_json(self.point), "key": self.key, "folder": self.folder, "rays": self.rays,
                "bake_seconds": self.bake_seconds, "texels": self.texels, "errors": self.errors, "worst": self.worst}


def point_json(p: Point) -> dict:
    return {"density": p.density, "samples": p.samples, "bounces": p.bounces, "mesh": [list(m) for m in p.mesh],
            "probes": p.probes}


def point_from(d: dict) -> Point:
    return Point(float(d["density"]), int(d["samples"]), int(d["bounces"]), tuple((str(n), int(k)) for n, k in d["mesh"]),
                 int(d.get("probes", 0)))


class Tuner:
    def __init__(self, scene: Scene, budgets: list[Budget], folder: Path | None = None, modes: list | None = None,
                 max_minutes: float | None = None, max_bakes: int | None = None, piece_spp: int = PIECE_SPP,
                 max_pieces: int = MAX_PIECES, ssaa: int = SSAA, search_ssaa: int = SEARCH_SSAA,
                 bench_frames: int = BENCH_FRAMES,
                 bench_size: tuple[int, int] = BENCH_SIZE, workers: int | None = None, ladders: Ladders | None = None,
                 weights: tuple[float, float, float] = (1.0, 1.0, 1.0), occluders: bool = False,
                 sweep: bool = True, log=print) -> None:
        if not scene.cameras:
            raise DirlightError(f"{scene.path}: tune measures every [[camera]] of the scene, and it has none")
        if not budgets:
            raise DirlightError("tune needs a budget: --flip F or --mae M (and optionally --mae4 M)")
        self.scene, self.budgets, self.log = scene, budgets, log
        self.folder = Path(folder) if folder else scene.path.parent / f"{scene.name}.tune"
        self.ladders = ladders or Ladders.of(scene)
        if len(weights) != 3 or min(weights) < 0 or sum(weights) <= 0:
            raise DirlightError(f"cost weights must be three numbers >= 0, not all 0, got {weights}")
        self.weights = tuple(float(w) for w in weights)  # of bake seconds, bytes, frame ms in the cost
        self.sweep = sweep  # measure each knob through the choice for the report (Tuner.sweeps)
        self.occluders = occluders  # also tune the dynamic occluders' knobs (dirlight/tuneoccluders.py)
        # the variants by name: the name keys every table and cache, the Variant draws
        self.variants = {str(v): v for v in (modes or self._default_modes())}
        self.modes = list(self.variants)
        self.max_seconds = None if max_minutes is None else 60.0 * max_minutes
        self.max_bakes, self.piece_spp, self.max_pieces = max_bakes, piece_spp, max_pieces
        self.search_ssaa = min(search_ssaa, ssaa)
        self.ssaa, self.bench_frames, self.bench_size, self.workers = ssaa, bench_frames, bench_size, workers
        self.evals: dict[Point, Evaluation] = {}
        self.bakes_made = 0
        self.bakes_reused = 0
        self.trace: list[dict] = []  # the search, step by step
        self.stopped: str | None = None  # why the search stopped early
        self.t0 = time.perf_counter()
        self._cache = self._read_cache()
        self.refs: dict[str, Reference] = {}
        self._ids: dict[str, np.ndarray] = {}
        self.frame_ms: dict[str, float] = {}

    # ------------------------------------------------------------ setup
    def _default_modes(self) -> list[Variant]:
        sun = self.scene.sun is not None and float(np.max(self.scene.sun.irradiance)) > 0
        plain = [Variant(b) for b in BASES] + ([Variant(Base.AD, probes=True)] if scene_probe_resolution(self.scene) else [])
        return plain + ([v.with_sun(True) for v in plain] if sun else [])

    def default_point(self) -> Point:
        return Point(1.0, self.scene.bake.samples, self.scene.bake.bounces,
                     tuple(sorted((n, round(math.log2(s))) for n, s in self.scene.bake.texel_scale)),
                     scene_probe_resolution(self.scene))

    def _cache_path(self) -> Path:
        return self.folder / "evaluations.json"

    def _read_cache(self) -> dict:
        try:
            return json.loads(self._cache_path().read_text())
        except (OSError, ValueError):
            return {}

    def _write_cache(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        atomic.write_text(self._cache_path(), json.dumps(self._cache, indent=1, sort_keys=True))

    def _ref_digest(self) -> str:
        return ";".join(f"{r.camera}:{r.spp}" for r in self.refs.values()) + f";ssaa{self.search_ssaa}"

    def references(self) -> dict[str, Reference]:
        for cam in self.scene.cameras:
            if cam.name not in self.refs:
                self.refs[cam.name] = render_reference(self.scene, cam, self.budgets, self.piece_spp,
                                                       self.max_pieces, self.log)
        return self.refs

    # ------------------------------------------------------------ one configuration
    def config(self, p: Point):
        from baker.bake import resolve_config

        b = self.scene.bake
        return resolve_config(self.scene, samples=p.samples, bounces=p.bounces,
                              texel_density=b.texel_density * p.density, workers=self.workers,
                              texel_scale=p.scales(),  # the scene's own probe resolution: the plain bake key
                              reflection_resolution=None if p.probes == scene_probe_resolution(self.scene) else p.probes)

    def out_of_time(self) -> bool:
        if self.max_seconds is not None and time.perf_counter() - self.t0 > self.max_seconds:
            self.stopped = f"--max-minutes {self.max_seconds / 60:g} reached"
            return True
        if self.max_bakes is not None and self.bakes_made >= self.max_bakes:
            self.stopped = f"--max-bakes {self.max_bakes} reached"
            return True
        return False

    def bake_point(self, p: Point, force: bool = False, folder: Path | None = None):
        from baker.bake import bake
        from baker.bakefolder import read_bake, read_manifest

        cfg = self.config(p)
        key = cfg.key(self.scene.content_hash)
        out = folder or self.folder / "bakes" / key[:16]
        old = read_manifest(out)
        current = not force and old is not None and old.get("bake_key") == key
        bake(self.scene, cfg, out=out, force=force, log=lambda m: None)
        if current:
            self.bakes_reused += 1
        else:
            self.bakes_made += 1
        return key, out, read_bake(out)

    def evaluate(self, p: Point) -> Evaluation:
        if p in self.evals:
            return self.evals[p]
        refs = self.references()
        cfg_key = self.config(p).key(self.scene.content_hash)
        cached = self._cache.get(cfg_key)
        if cached and cached.get("refs") == self._ref_digest() and cached.get("modes") == self.modes \
                and (self.folder / "bakes" / cfg_key[:16] / "manifest.json").is_file():
            e = Evaluation(p, cfg_key, cached["folder"], cached["bake_seconds"], cached["texels"], cached["errors"],
                           cached["worst"], int(cached.get("rays", 0)))
            self.bakes_reused += 1
        else:
            key, folder, b = self.bake_point(p)
            errors = {m: {c: {k: v for k, v in image_metrics(img, refs[c].image, self.scene.exposure).items()
                              if k != "flip_map"} for c, img in imgs.items()}
                      for m, imgs in self.render_modes(b, self.modes).items()}
            worst = {m: {k: max(errors[m][c][k] for c in errors[m]) for k in METRICS} for m in self.modes}
            st = b.manifest["stats"]
            e = Evaluation(p, key, str(folder), float(st["seconds"]), int(st["texels"]), errors, worst, int(st["rays"]))
            self._cache[key] = {**e.to_json(), "refs": self._ref_digest(), "modes": self.modes}
            self._write_cache()
        self.evals[p] = e
        best = min(self.modes, key=lambda m: excess(e.worst[m], self.budgets))
        self.log(f"tune: {p.label()}: bake {e.bake_seconds:.1f} s, {e.texels} texels; best {best}: "
                 + ", ".join(f"{METRICS[k]} {e.worst[best][k]:.4f}" for k in METRICS))
        return e

    def render(self, bake, mode: str, ssaa: int | None = None) -> dict[str, np.ndarray]:
        return self.render_modes(bake, [mode], ssaa)[mode]

    def render_modes(self, bake, modes: list[str], ssaa: int | None = None) -> dict[str, dict[str, np.ndarray]]:
        """mode -> camera -> (h, w, 3) linear radiance, as viewer.shot.render_linear draws the static
        scene (ssaa x ssaa box-filtered; None: the search's), with one Renderer for every mode and camera."""
        from viewer.camera import View
        from viewer.context import headless_context
        from viewer.renderer import Renderer
        from viewer.shot import render_view, shot_options

        ssaa = ssaa or self.search_ssaa
        renderer = Renderer(headless_context(), self.scene, bake, shot_options(self.scene, variant=self.variants[modes[0]]))
        out: dict[str, dict[str, np.ndarray]] = {m: {} for m in modes}
        try:
            for m in modes:
                renderer.update(variant=self.variants[m])
                for cam in self.scene.cameras:
                    out[m][cam.name] = render_view(renderer, View.from_camera(cam), tuple(self.scene.render_size), ssaa)
        finally:
            renderer.release()
        return out

    # ------------------------------------------------------------ cost
    def measure_frames(self, bake) -> dict[str, float]:
        """Median frame ms per mode at bench_size, all modes interleaved in one run (viewer.bench)."""
        from viewer.bench import bench

        cache = self._cache.get("frame_ms")
        if cache and cache.get("modes") == self.modes and cache.get("size") == list(self.bench_size):
            self.frame_ms = cache["ms"]
            return self.frame_ms
        rep = bench(self.scene, bake, frames=self.bench_frames, size=self.bench_size, variants=list(self.variants.values()))
        self.frame_ms = {m: float(rep["modes"][m]["frame"]["median_ms"]) for m in self.modes}
        self._cache["frame_ms"] = {"modes": self.modes, "size": list(self.bench_size), "ms": self.frame_ms,
                                   "renderer": rep["renderer"]}
        self._write_cache()
        return self.frame_ms

    def bytes_of(self, e: Evaluation, mode: str) -> int:
        from viewer.shading import storage_bytes

        v = self.variants[mode]
        probes = probe_bytes(self.scene, e.point.probes) if v.probes else 0
        return int(e.texels * storage_bytes(v, self.scene.sun.mask if v.sun else None)) + probes

    def cost_of(self, e: Evaluation, mode: str) -> dict:
        return {"bake_seconds": e.bake_seconds, "bytes": self.bytes_of(e, mode), "frame_ms": self.frame_ms[mode]}

    def bake_model(self) -> np.ndarray | None:
        """Bake seconds ~ a + b rays + c texels, (a, b, c) >= 0 fitted by least squares to every bake
        measured (None before MODEL_MIN of them): what the search ranks bake time by, as the
        seconds of one bake on this shared 2-core machine scatter by 2x (docs/tune.md)."""
        from scipy.optimize import nnls

        pts = [e for e in self.evals.values() if e.rays > 0]
        if len(pts) < MODEL_MIN:
            return None
        x = np.array([[1.0, e.rays / 1e6, e.texels / 1e4] for e in pts])
        y = np.array([e.bake_seconds for e in pts])
        return nnls(x, y)[0]

    def model_seconds(self, e: Evaluation, coef: np.ndarray | None) -> float:
        if coef is None or e.rays <= 0:
            return e.bake_seconds
        return float(coef @ [1.0, e.rays / 1e6, e.texels / 1e4])

    def scalar_cost(self, e: Evaluation, mode: str) -> float:
        """The weighted mean of the pair's costs over the scene as shipped's; bake seconds from the
        fitted model (bake_model) for both."""
        coef = self.bake_model()
        c, d = self.cost_of(e, mode), dict(self.default_cost)
        c["bake_seconds"] = self.model_seconds(e, coef)
        d["bake_seconds"] = self.model_seconds(self.evals[self.default_point()], coef)
        return float(np.average([c[k] / max(d[k], 1e-9) for k in COST_KEYS], weights=self.weights))

    def best_mode(self, e: Evaluation) -> str:
        """The cheapest mode that meets the budgets, else the one with the least error."""
        ok = [m for m in self.modes if excess(e.worst[m], self.budgets) <= 1.0]
        if ok:
            return min(ok, key=lambda m: self.scalar_cost(e, m))
        return min(self.modes, key=lambda m: excess(e.worst[m], self.budgets))

    def point_excess(self, p: Point) -> float:
        e = self.evals[p]
        return excess(e.worst[self.best_mode(e)], self.budgets)

    def point_cost(self, p: Point) -> float:
        e = self.evals[p]
        return self.scalar_cost(e, self.best_mode(e))

    def passing(self, points=None) -> list[tuple[Point, str]]:
        """The (point, mode) pairs measured within budget, among `points` (default: all measured)."""
        pts = self.evals if points is None else [p for p in points if p in self.evals]
        return [(p, m) for p in pts for m in self.modes if excess(self.evals[p].worst[m], self.budgets) <= 1.0]

    # ------------------------------------------------------------ mesh steps
    def mesh_errors(self, p: Point) -> dict[str, tuple[float, int]]:
        """Per [[mesh]] name: (error summed over its pixels of every camera, its pixel count), for
        the point's best mode: per-pixel FLIP for a FLIP budget, else |dY| / sum Y_ref."""
        from baker.bakefolder import read_bake
        from viewer.metrics import luminance

        e = self.evals[p]
        mode = self.best_mode(e)
        b = read_bake(e.folder)
        keys = [mesh_key(m.name) for m in self.scene.meshes]
        out: dict[str, list] = {k: [0.0, 0] for k in keys}
        flip = any(bd.metric == "flip" for bd in self.budgets)
        for cam, img in self.render(b, mode).items():
            ref = self.refs[cam].image
            if flip:
                err = image_metrics(img, ref, self.scene.exposure)["flip_map"]
            else:
                yr = luminance(ref)
                err = np.abs(luminance(img) - yr) / max(float(yr.sum()), 1e-30)
            if cam not in self._ids:
                self._ids[cam] = mesh_ids(self.scene, self.scene.camera(cam), tuple(self.scene.render_size))
            ids = self._ids[cam]
            for i, k in enumerate(keys):
                sel = ids == i
                out[k][0] += float(err[sel].sum())
                out[k][1] += int(sel.sum())
        return {k: (v[0], v[1]) for k, v in out.items()}

    def refine_step(self, p: Point) -> Point | None:
        """p with the mesh that carries the largest error one scale up (None: none can go up)."""
        errs = self.mesh_errors(p)
        for name, _ in sorted(errs.items(), key=lambda kv: -kv[1][0]):
            if errs[name][1] and p.exponent(name) < MESH_EXPONENTS[-1]:
                return p.with_mesh(name, p.exponent(name) + 1)
        return None

    def coarsen_step(self, p: Point) -> Point | None:
        """p with every mesh whose error per pixel is under COARSEN_SHARE of the mean, or that no
        camera sees, one scale down, in one step (None: none can go down)."""
        errs = self.mesh_errors(p)
        mean = sum(e for e, _ in errs.values()) / max(sum(n for _, n in errs.values()), 1)
        q = p
        for name, (e, n) in errs.items():
            if (n == 0 or e / n < COARSEN_SHARE * mean) and q.exponent(name) > MESH_EXPONENTS[0]:
                q = q.with_mesh(name, q.exponent(name) - 1)
        return None if q == p else q

    # ------------------------------------------------------------ search
    def run(self) -> dict:
        """The search (module docstring) -> the result dict (see `result`)."""
        self.references()
        d = self.evaluate(self.default_point())
        self.measure_frames(_read(d.folder))
        self.default_mode = str(default_variant(self.scene))
        if self.default_mode not in self.modes:
            self.default_mode = self.modes[-1]
        self.default_cost = self.cost_of(d, self.default_mode)
        cur = self.ladders.cheapest()
        self.evaluate(cur)
        climbed = {cur}  # the ascent's own points: the scene as shipped does not stop it
        self.trace.append({"phase": "start", "point": point_json(cur), "excess": self.point_excess(cur)})
        while not self.passing(climbed) and not self.out_of_time():
            steps = [s for s in (self.ladders.step(cur, k, 1) for k in self.ladders.knobs()) if s is not None]
            r = self.refine_step(cur)
            if r is not None:
                steps.append(r)
            here_x, here_c = self.point_excess(cur), self.point_cost(cur)
            rated = []
            for s in steps:
                if self.out_of_time():
                    break
                self.evaluate(s)
                climbed.add(s)
                gain = here_x - self.point_excess(s)
                dcost = self.point_cost(s) - here_c
                rated.append((gain / dcost if dcost > 1e-9 else (math.inf if gain > 0 else -math.inf), gain, s))
            better = [r for r in rated if r[1] > 0]
            if self.passing(climbed):
                break
            if not better:
                self.stopped = self.stopped or "no one-notch step lowers the error"
                break
            cur = max(better, key=lambda r: (r[0], r[1]))[2]
            self.trace.append({"phase": "ascend", "point": point_json(cur), "excess": self.point_excess(cur)})
        if self.passing():
            self.prune()
        if self.sweep:
            self.sweeps()
        return self.result()

    def sweeps(self) -> None:
        """Each knob SWEEP_NOTCHES notches either way through the search's choice, the others as
        chosen: the report's per-knob charts (a cheaper passing pair found here is taken too)."""
        p, _ = self.chosen()
        for knob in self.ladders.knobs():
            for d in (-1, 1):
                q = p
                for _ in range(SWEEP_NOTCHES):
                    q = self.ladders.step(q, knob, d)
                    if q is None or self.out_of_time():
                        break
                    self.evaluate(q)

    def chosen(self) -> tuple[Point, str]:
        ok = self.passing()
        if ok:
            return min(ok, key=lambda pm: self.scalar_cost(self.evals[pm[0]], pm[1]))
        p = min(self.evals, key=self.point_excess)
        return p, self.best_mode(self.evals[p])

    def prune(self) -> None:
        """One-notch steps down from the cheapest passing pair while one passes and costs less."""
        while not self.out_of_time():
            p, mode = self.chosen()
            here = self.scalar_cost(self.evals[p], mode)
            steps = [s for s in (self.ladders.step(p, k, -1) for k in self.ladders.knobs()) if s is not None]
            c = self.coarsen_step(p)
            if c is not None:
                steps.append(c)
            improved = False
            for s in steps:
                if s in self.evals or self.out_of_time():
                    continue
                self.evaluate(s)
                q, m2 = self.chosen()
                if (q, m2) != (p, mode) and self.scalar_cost(self.evals[q], m2) < here:
                    self.trace.append({"phase": "prune", "point": point_json(q), "mode": m2,
                                       "excess": excess(self.evals[q].worst[m2], self.budgets)})
                    improved = True
                    break
            if not improved:
                return

    # ------------------------------------------------------------ the answer
    def measure(self, bake, mode: str) -> dict:
        """Worst-camera metrics of `mode` on `bake` at the re-measure's ssaa, and per camera."""
        errors = {c: {k: v for k, v in image_metrics(img, self.refs[c].image, self.scene.exposure).items()
                      if k != "flip_map"} for c, img in self.render(bake, mode, self.ssaa).items()}
        worst = {k: max(errors[c][k] for c in errors) for k in METRICS}
        return {**worst, "per_camera": errors, "met": excess(worst, self.budgets) <= 1.0}

    def remeasure(self, p: Point, mode: str) -> dict:
        """The chosen configuration from a fresh bake (forced, its own folder), measured again."""
        key, folder, b = self.bake_point(p, force=True, folder=self.folder / "fresh.bake")
        self.fresh = b
        st = b.manifest["stats"]
        return {**self.measure(b, mode), "bake_seconds": float(st["seconds"]), "texels": int(st["texels"])}

    def judge(self) -> tuple[Point, str]:
        """The cheapest passing pair that still passes at the re-measure's ssaa (renders of its
        bake: the search's 4x4 supersampling reads up to 0.003 FLIP off either way), trying at most
        JUDGE_TRIES pairs by cost; else the search's choice."""
        ok = sorted(self.passing(), key=lambda pm: self.scalar_cost(self.evals[pm[0]], pm[1]))
        if self.ssaa == self.search_ssaa:
            return ok[0] if ok else self.chosen()
        for p, mode in ok[:JUDGE_TRIES]:
            m = self.measure(_read(self.evals[p].folder), mode)
            self.trace.append({"phase": f"judge at ssaa {self.ssaa}", "point": point_json(p), "mode": mode,
                               "excess": excess(m, self.budgets)})
            if m["met"]:
                return p, mode
            self.log(f"tune: {p.label()}, {mode}: passes at ssaa {self.search_ssaa} but not at {self.ssaa} "
                     f"({', '.join(f'{METRICS[b.metric]} {m[b.metric]:.4f}' for b in self.budgets)})")
        return self.chosen()

    def result(self) -> dict:
        p, mode = self.judge()
        e = self.evals[p]
        met = excess(e.worst[mode], self.budgets) <= 1.0
        measured = self.remeasure(p, mode)
        d = self.evals[self.default_point()]
        v = self.variants[mode]
        chosen = {"texel_density": round(self.scene.bake.texel_density * p.density, 6), "samples": p.samples,
                  "bounces": p.bounces, "mode": mode, "render_mode": str(v.base), "sun_layer": v.sun,
                  "texel_scale": {n: 2.0 ** k for n, k in p.mesh}}
        if scene_probe_resolution(self.scene):  # the probes: kept at the chosen resolution, or dropped
            chosen["reflection_probes"] = p.probes if v.probes else 0
        occ = None
        if self.occluders and self.scene.occluders:
            from dirlight.tuneoccluders import tune_occluders

            occ = tune_occluders(self.scene, self.fresh, v, self.budgets, self.piece_spp, SSAA_OCCLUDERS, self.log)
            if occ["characters"] and "chosen" in occ["characters"]:
                chosen["shadow_scale"] = occ["characters"]["chosen"]["scale"]
                chosen["character_spheres"] = {i: occ["characters"]["chosen"]["spheres"]
                                               for i in occ["characters"]["characters"]}
            if occ["props"] and "chosen" in occ["props"]:
                chosen["prop_resolution"] = occ["props"]["chosen"]["prop_resolution"]
        unresolved = {bd.label(): [c for c, r in self.refs.items() if not r.resolved[bd.metric]] for bd in self.budgets}
        return {
            "command": "tune", "scene": self.scene.name, "budgets": {bd.metric: bd.value for bd in self.budgets},
            "met": met and measured["met"], "chosen": chosen, "point": point_json(p),
            "measured": {k: measured[k] for k in (*METRICS, "per_camera", "met")},
            "cost": {**self.cost_of(e, mode), "bake_seconds_fresh": measured["bake_seconds"]},
            "default": {"texel_density": self.scene.bake.texel_density, "samples": self.scene.bake.samples,
                        "bounces": self.scene.bake.bounces, "mode": self.default_mode},
            "default_point": point_json(self.default_point()), "default_cost": self.default_cost,
            "default_measured": {k: v for k, v in self.measure(_read(d.folder), self.default_mode).items()
                                 if k != "per_camera"},
            "weights": dict(zip(COST_KEYS, self.weights, strict=True)),
            "bake_model": _model_json(self.bake_model()),
            "bakes": {"made": self.bakes_made, "reused": self.bakes_reused, "evaluated": len(self.evals)},
            "seconds": round(time.perf_counter() - self.t0, 1), "stopped": self.stopped,
            "references": {c: {"spp": r.spp, "noise": r.noise, "resolved": r.resolved, "seconds": round(r.seconds, 1)}
                           for c, r in self.refs.items()},
            "unresolved": {k: v for k, v in unresolved.items() if v},
            "frame_ms": self.frame_ms, "bench_size": list(self.bench_size),
            "evaluations": [self._row(q) for q in self.evals], "trace": self.trace,
            "occluders": occ, "patch": patch_toml(chosen, self.scene.sun is not None),
        }

    def _row(self, q: Point) -> dict:
        e = self.evals[q]
        return {"point": point_json(q), "label": q.label(), "bake_seconds": e.bake_seconds, "texels": e.texels,
                "rays": e.rays, "bake_seconds_model": self.model_seconds(e, self.bake_model()),
                "modes": {m: {**e.worst[m], "excess": excess(e.worst[m], self.budgets), **self.cost_of(e, m),
                              "cost": self.scalar_cost(e, m)} for m in self.modes}}


def _model_json(coef) -> dict | None:
    if coef is None:
        return None
    return {"seconds": float(coef[0]), "per_million_rays": float(coef[1]), "per_10k_texels": float(coef[2])}


def _read(folder):
    from baker.bakefolder import read_bake

    return read_bake(folder)


# ---------------------------------------------------------------- scene.toml patch
def patch_settings(chosen: dict, has_sun: bool) -> dict[str, dict[str, str]]:
    """The chosen settings as {table: {key: TOML value}}."""
    # [render] mode "ad" draws ad+probes where the scene names probes (baker.variant.default_variant)
    out = {"bake": {"texel_density": f"{chosen['texel_density']:g}", "samples": str(chosen["samples"]),
                    "bounces": str(chosen["bounces"])},
           "render": {"mode": json.dumps(chosen["render_mode"])}}
    if has_sun:
        out["sun"] = {"layer": "true" if chosen["sun_layer"] else "false"}
    if "prop_resolution" in chosen:
        out["bake"]["prop_resolution"] = str(chosen["prop_resolution"])
    if "shadow_scale" in chosen:
        out["shadows"] = {"scale": str(chosen["shadow_scale"])}
    for i, k in chosen.get("character_spheres", {}).items():
        out[f"occluder#{int(i)}"] = {"spheres": str(k)}  # the i-th [[occluder]] table (from 0)
    if chosen.get("reflection_probes"):  # every [[reflection_probe]] table (0: they are dropped)
        out[PROBE_TABLES] = {"resolution": str(int(chosen["reflection_probes"]))}
    return out


def patch_toml(chosen: dict, has_sun: bool) -> str:
    """The chosen settings as scene.toml text: the keys to set, and every [[mesh]] table (they
    replace the scene's)."""
    lines = []
    for table, keys in patch_settings(chosen, has_sun).items():
        head = f"# [[occluder]] number {int(table.split('#')[1]) + 1}:" if "#" in table else \
            "# every [[reflection_probe]]:" if table == PROBE_TABLES else f"[{table}]"
        lines += [head, *(f"{k} = {v}" for k, v in keys.items()), ""]
    if chosen.get("reflection_probes") == 0:
        lines += ["# the [[reflection_probe]] tables are removed: the chosen mode draws without them", ""]
    for name, s in sorted(chosen["texel_scale"].items()):
        lines += ["[[mesh]]", f"name = {json.dumps(name)}", f"texel_scale = {s:g}", ""]
    return "\n".join(lines)


PROBE_TABLES = "reflection_probe*"  # patch_settings' name for the keys set in every [[reflection_probe]]
_HEADER = re.compile(r"^\s*(\[\[?)\s*([A-Za-z0-9_.-]+)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_-]+)\s*=")


def apply_patch(text: str, chosen: dict, has_sun: bool) -> str:
    """scene.toml text with the patch applied: keys replaced in place (comments elsewhere kept),
    missing keys and tables added, the [[mesh]] tables replaced by the chosen ones, the
    [[reflection_probe]] tables given the chosen resolution or, where the choice draws without
    them (chosen["reflection_probes"] == 0), removed."""
    want = patch_settings(chosen, has_sun)
    done: set[tuple[str, str]] = set()
    out: list[str] = []
    section, skipping = None, False

    def flush(sec):
        if sec in want:
            missing = [f"{k} = {v}" for k, v in want[sec].items() if (sec, k) not in done]
            done.update((sec, k) for k in want[sec])
            while out and not out[-1].strip():
                out.pop()
            out.extend(missing + [""])

    n_occ = -1
    for line in text.splitlines():
        h = _HEADER.match(line)
        if h:
            flush(section)
            section = h.group(2) if h.group(1) == "[" else None
            if h.group(1) == "[[" and h.group(2) == "occluder":
                n_occ += 1
                section = f"occluder#{n_occ}"
            if h.group(1) == "[[" and h.group(2) == "reflection_probe":
                section = PROBE_TABLES  # each such table gets the keys: forget the last one's
                done = {(sec, k) for sec, k in done if sec != PROBE_TABLES}
            drop_probes = chosen.get("reflection_probes") == 0 and section == PROBE_TABLES
            skipping = h.group(1) == "[[" and (h.group(2) == "mesh" or drop_probes)
            if skipping:
                continue
        elif skipping:
            continue
        else:
            k = _KEY.match(line)
            if k and section in want and k.group(1) in want[section]:
                out.append(f"{k.group(1)} = {want[section][k.group(1)]}")
                done.add((section, k.group(1)))
                continue
        out.append(line)
    flush(section)
    for sec, keys in want.items():
        if "#" in sec and any((sec, k) not in done for k in keys):
            raise DirlightError(f"the patch names [[occluder]] number {int(sec.split('#')[1]) + 1}, which the file lacks")
        if sec != PROBE_TABLES and any((sec, k) not in done for k in keys):
            out += ["", f"[{sec}]", *(f"{k} = {v}" for k, v in keys.items())]
    tail = patch_toml({**chosen, "texel_scale": chosen["texel_scale"]}, has_sun).split("[[mesh]]", 1)
    if len(tail) == 2:
        out += ["", "[[mesh]]" + tail[1].rstrip("\n")]
    return "\n".join(out).rstrip("\n") + "\n"


def write_patch(scene: Scene, chosen: dict) -> Path:
    """Apply the patch to the scene's scene.toml, after a backup beside it; the patched file must
    load (baker.scene.load_scene) before it replaces the original. Returns the backup's path."""
    import shutil

    from baker.scene import load_scene

    path = Path(scene.path)
    text = apply_patch(path.read_text(encoding="utf-8"), chosen, scene.sun is not None)
    new = path.with_name(f".{path.name}.tune-new")
    new.write_text(text, encoding="utf-8")
    try:
        load_scene(new)
    except DirlightError as e:
        new.unlink()
        raise DirlightError(f"the patched {path.name} does not load ({e}); {path} is unchanged") from None
    backup = path.with_name(f"{path.name}.{time.strftime('%Y%m%d-%H%M%S')}.bak")
    shutil.copy2(path, backup)
    new.replace(path)
    return backup
