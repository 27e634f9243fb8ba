"""The bad-input suite (docs/commands.md): one table of cases, each one `dirlight ...` command in a
process of its own (a fork of an interpreter that has built the command line's parser and runs the
command as `python3 -m dirlight` does: ZYGOTE; the full-disk wrapper's in fresh interpreters),
each pinned to the same contract:

- exit code exactly 2;
- stderr ends with exactly one line starting `dirlight: error:`, holds no other error line and no
  `Traceback` (argparse's own errors: see `_error_line`);
- nothing existing is touched: the scene's bake folder (a tiny scene baked once per module, copied
  per case) is byte-identical, file by file, with the same mtimes, and no `.partial`, temporary or
  `.old` folder is left beside it; the pre-existing files in the outputs folder the commands are
  pointed at (`{out}`: x.png, x.exr, r.json, c.png, d.png) are unchanged and nothing new is there.

The cases: scene.toml types and ranges per key (every table), damaged glTF, the flags of every
command, outputs that cannot be written, and a full disk (writes patched to raise ENOSPC through
a wrapper script; a real tiny tmpfs where this machine lets the test mount one).

Placeholders in a case's arguments: {scene} the scene.toml, {dir} its folder, {bake} its bake
folder, {out} the outputs folder, {ro} a folder that cannot be written, {tmp} the case's own
scratch folder (nothing pre-exists there).
"""

from __future__ import annotations

import copy
import errno
import hashlib
import json
import math
import os
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from conformance.handwriter import ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER, FLOAT, UNSIGNED_INT, Gltf, pack

REPO = Path(__file__).resolve().parent.parent
TIMEOUT_S = 240  # per command; the cases that bake or render take a few seconds
INF = math.inf
DEL = object()  # a key to remove from the base scene

# ---------------------------------------------------------------- the base scene
BASE = {
    "geometry": "scene.glb",
    "sun": {"direction": [0.3, 1.0, 0.2], "irradiance": [2.0, 2.0, 2.0], "angular_diameter_deg": 1.0, "layer": True,
            "mask": "distance"},
    "sky": {"radiance": [0.5, 0.5, 0.5]},
    "bake": {"texel_density": 2, "samples": 16, "bounces": 0, "light_samples": 4, "sun_samples": 16,
             "stitch_lambda": 0.1, "probe_spacing": 2.0, "lightmap_uv": "auto"},
    "render": {"size": [64, 48], "exposure": 1.0},
    "camera": [{"name": "a", "position": [0, 3, 6], "target": [0, 0, 0], "fov_y_deg": 50}],
    "shadows": {"cone_deg": 10, "influence": 1.0, "method": "exact", "light": "dominant", "sun_cone_deg": 2},
    "occluder": [{"kind": "sphere", "center": [0, 0.5, 0], "radius": 0.3}],
}
PRE_EXISTING = {"x.png": b"old png", "x.exr": b"old exr", "r.json": b'{"old": true}\n', "c.png": b"old chart",
                "d.png": b"old d.png"}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(map(_toml_value, v)) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dump_toml(doc: dict) -> str:
    """A scene document as TOML: dicts are [tables], lists of dicts [[arrays of tables]], the rest
    `key = value` before them (so `sun = 1` stays a top-level number)."""
    def is_tables(v):
        return isinstance(v, list) and v and all(isinstance(x, dict) for x in v)

    lines = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict) and not is_tables(v)]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines += [f"[{k}]", *(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())]
        elif is_tables(v):
            for t in v:
                lines += [f"[[{k}]]", *(f"{kk} = {_toml_value(vv)}" for kk, vv in t.items())]
    return "\n".join(lines) + "\n"


def _quad(half: float = 2.0) -> Gltf:
    """The base geometry (the hand writer's, tests/conformance/handwriter.py): a 4 x 4 m quad at
    y = 0 facing +y, POSITION + NORMAL + UNSIGNED_INT indices, one grey material."""
    g = Gltf()
    s = half
    pos = g.accessor([(-s, 0, s), (s, 0, s), (s, 0, -s), (-s, 0, -s)], "VEC3", minmax=True, target=ARRAY_BUFFER)
    nrm = g.accessor([(0, 1, 0)] * 4, "VEC3", target=ARRAY_BUFFER)
    idx = g.accessor([0, 1, 2, 0, 2, 3], "SCALAR", UNSIGNED_INT, target=ELEMENT_ARRAY_BUFFER)
    g.material(pbrMetallicRoughness={"baseColorFactor": [0.6, 0.6, 0.6, 1.0], "metallicFactor": 0.0})
    prim = {"attributes": {"POSITION": pos, "NORMAL": nrm}, "indices": idx, "material": 0}
    g.scene([g.node(mesh=g.mesh([prim]))])
    return g


def _case_env(env: dict | None = None) -> dict:
    run_env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}  # demo: no display
    run_env.update(env or {})
    return run_env


def _python_m_dirlight(args: list[str], env: dict | None = None, wrapper: Path | None = None) -> subprocess.CompletedProcess:
    """`python3 -m dirlight ARGS` (or `python3 WRAPPER ARGS`) in a fresh interpreter."""
    cmd = [sys.executable, str(wrapper)] if wrapper else [sys.executable, "-m", "dirlight"]
    return subprocess.run([*cmd, *args], cwd=REPO, capture_output=True, text=True, timeout=TIMEOUT_S,
                          env=_case_env(env))


# ---------------------------------------------------------------- the zygote
# A fresh interpreter costs each case about 0.3 CPU seconds before the command parses a flag
# (Python's start and the imports of the command line's parser): most of the suite's time, 300
# times over. So the cases run in forks of one interpreter that has built the parser once and done
# nothing else (one thread, no GL, no embree): 0.06 s a case. Each fork takes the case's
# environment, folder and argv, points its stdout and stderr at files of its own, and runs
# `dirlight` as `python3 -m dirlight` does (runpy, `__main__`), then leaves through the
# interpreter's own exit (SystemExit, or a traceback and 1). The full-disk wrapper's cases run in
# fresh interpreters (_dirlight), and test_the_zygote_answers_as_python_m_dirlight checks the
# zygote's answers against fresh interpreters'.
ZYGOTE = r"""
import gc, json, os, runpy, sys
import dirlight.cli
dirlight.cli.build_parser()  # imports what `python3 -m dirlight` imports before it parses a flag
gc.freeze()  # the forks' collections leave the zygote's objects (and their pages) alone
requests, replies = os.fdopen(int(sys.argv[1]), "rb"), int(sys.argv[2])
for line in requests:
    job = json.loads(line)
    pid = os.fork()
    if pid:
        os.write(replies, b"%d\n" % pid)
        os.write(replies, b"%d\n" % os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]))
        continue
    requests.close()
    os.close(replies)
    os.chdir(job["cwd"])
    os.environ.clear()
    os.environ.update(job["env"])
    for fd, path, flags in ((0, os.devnull, os.O_RDONLY), (1, job["out"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC),
                            (2, job["err"], os.O_WRONLY | os.O_CREAT | os.O_TRUNC)):
        f = os.open(path, flags, 0o644)
        os.dup2(f, fd)
        os.close(f)
    sys.argv = ["-m", *job["args"]]
    sys.path[0] = job["cwd"]
    runpy.run_module("dirlight", run_name="__main__", alter_sys=True)
    break  # the command returned without sys.exit: the interpreter exits 0
"""


class Zygote:
    def __init__(self) -> None:
        req_r, self._req = os.pipe()
        self._rep, rep_w = os.pipe()
        env = _case_env()
        self.proc = subprocess.Popen([sys.executable, "-c", ZYGOTE, str(req_r), str(rep_w)], cwd=REPO, env=env,
                                     pass_fds=(req_r, rep_w), stdin=subprocess.DEVNULL)
        os.close(req_r)
        os.close(rep_w)
        self._buf = b""

    def _line(self, deadline: float | None) -> bytes | None:
        import select
        import time

        while b"\n" not in self._buf:
            left = None if deadline is None else deadline - time.monotonic()
            if left is not None and (left <= 0 or not select.select([self._rep], [], [], left)[0]):
                return None
            chunk = os.read(self._rep, 64)
            if not chunk:
                raise RuntimeError(f"the zygote exited ({self.proc.wait()})")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line

    def run(self, args: list[str], env: dict | None = None) -> subprocess.CompletedProcess:
        import time

        with tempfile.TemporaryDirectory() as tmp:
            out, err = Path(tmp) / "stdout", Path(tmp) / "stderr"
            job = {"args": list(args), "env": _case_env(env), "cwd": str(REPO), "out": str(out), "err": str(err)}
            os.write(self._req, json.dumps(job).encode() + b"\n")
            pid = int(self._line(None))
            code = self._line(time.monotonic() + TIMEOUT_S)
            if code is None:
                os.kill(pid, 9)
                self._line(None)
                raise subprocess.TimeoutExpired(args, TIMEOUT_S)
            return subprocess.CompletedProcess(args, int(code), out.read_text(errors="replace"),
                                               err.read_text(errors="replace"))

    def close(self) -> None:
        os.close(self._req)
        self.proc.wait(timeout=60)
        os.close(self._rep)


_ZYGOTE: Zygote | None = None


@pytest.fixture(scope="module")
def zygote():
    global _ZYGOTE
    _ZYGOTE = Zygote()
    yield _ZYGOTE
    _ZYGOTE.close()
    _ZYGOTE = None


def _dirlight(args: list[str], env: dict | None = None, wrapper: Path | None = None) -> subprocess.CompletedProcess:
    """One case's command: in a fork of the module's zygote (ZYGOTE), or, for the full-disk
    wrapper, in a fresh interpreter, since the wrapper patches the writes before dirlight's
    modules are imported (a module that bound one at import would keep the real one in a fork)."""
    if wrapper is not None:
        return _python_m_dirlight(args, env, wrapper)
    assert _ZYGOTE is not None, "the zygote fixture starts the zygote"
    return _ZYGOTE.run(args, env)


# ---------------------------------------------------------------- the full-disk wrapper
# Runs dirlight.cli.main(argv) with one kind of write raising OSError(ENOSPC) for paths under
# $DLT_UNDER, as a full disk would; "half" writes first leave what fit of the file (64 bytes).
WRAPPER = r'''
import builtins, errno, io, os, sys

sys.path.insert(0, os.environ["DLT_REPO"])
PATCH, UNDER = os.environ["DLT_PATCH"], os.path.realpath(os.environ["DLT_UNDER"])
_open = builtins.open


def hit(path, partial_too=False):
    try:
        p = os.path.realpath(os.fspath(path))
    except TypeError:  # a file object or descriptor
        return False
    return (p == UNDER or p.startswith(UNDER + os.sep)) and (partial_too or ".partial" not in p)


def full(path):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), os.fspath(path))


def half(path):
    with _open(path, "wb") as f:
        f.write(b"\0" * 64)


def patch_exr(partial_too=False, leave_half=True):
    import OpenEXR

    class File(OpenEXR.File):
        def write(self, path, *a, **k):
            if hit(path, partial_too):
                if leave_half:
                    half(path)
                full(path)
            return super().write(path, *a, **k)

    OpenEXR.File = File


if PATCH == "exr":  # OpenEXR.File.write
    patch_exr()
elif PATCH == "png":  # PIL's Image.save
    from PIL import Image

    real_save = Image.Image.save

    def save(self, fp, format=None, **params):
        if hit(fp):
            half(fp)
            full(fp)
        return real_save(self, fp, format, **params)

    Image.Image.save = save
elif PATCH == "npz":  # numpy.savez_compressed
    import numpy as np

    real_savez = np.savez_compressed

    def savez_compressed(file, *a, **k):
        if hit(file):
            p = os.fspath(file)
            p = p if p.endswith(".npz") else p + ".npz"
            half(p)
            full(p)
        return real_savez(file, *a, **k)

    np.savez_compressed = savez_compressed
elif PATCH == "text":  # pathlib.Path.write_text
    import pathlib

    real_write_text = pathlib.Path.write_text

    def write_text(self, *a, **k):
        if hit(self):
            half(self)
            full(self)
        return real_write_text(self, *a, **k)

    pathlib.Path.write_text = write_text
elif PATCH == "swap":  # os.rename / os.replace of a folder onto $DLT_UNDER (the new bake into place)
    for name in ("rename", "replace"):
        def swap(src, dst, *a, _real=getattr(os, name), **k):
            if os.path.isdir(src) and os.path.realpath(os.fspath(dst)) == UNDER:
                full(dst)
            return _real(src, dst, *a, **k)
        setattr(os, name, swap)
elif PATCH == "disk":  # every file or folder created under $DLT_UNDER, the bake's checkpoint too
    patch_exr(partial_too=True, leave_half=False)

    def opener(real):
        def o(file, mode="r", *a, **k):
            if any(c in mode for c in "wax+") and hit(file, True):
                full(file)
            return real(file, mode, *a, **k)
        return o

    builtins.open = io.open = opener(_open)
    real_os_open, real_mkdir = os.open, os.mkdir

    def os_open(path, flags, *a, **k):
        if flags & (os.O_WRONLY | os.O_RDWR | os.O_CREAT) and hit(path, True):
            full(path)
        return real_os_open(path, flags, *a, **k)

    def mkdir(path, *a, **k):
        if hit(path, True):
            full(path)
        return real_mkdir(path, *a, **k)

    os.open, os.mkdir = os_open, mkdir
else:
    raise SystemExit(f"unknown DLT_PATCH {PATCH!r}")

from dirlight.cli import main  # noqa: E402

raise SystemExit(main(sys.argv[1:]))
'''


# ---------------------------------------------------------------- the case table
@dataclass
class Env:
    """One case's world: a copy of the baked scene, an outputs folder with pre-existing files."""

    tmp: Path
    folder: Path
    out: Path
    ro: Path | None = None
    cleanups: list = field(default_factory=list)

    @property
    def scene(self) -> Path:
        return self.folder / "scene.toml"

    @property
    def bake(self) -> Path:
        return self.folder / f"{self.folder.name}.bake"

    def fields(self) -> dict[str, str]:
        return {"scene": str(self.scene), "dir": str(self.folder), "bake": str(self.bake), "out": str(self.out),
                "ro": str(self.ro), "tmp": str(self.tmp / "scratch")}


@dataclass(frozen=True)
class Case:
    id: str
    args: tuple[str, ...]
    says: str = ""  # a word the error line must hold (case-insensitive): that it failed for this case's reason
    usage: bool = False  # an argparse error: its usage block is allowed before the error line
    setup: Callable[[Env], None] | None = None
    patch: str | None = None  # run through WRAPPER with DLT_PATCH = patch
    under: str = "{dir}"  # DLT_UNDER: where the patched writes fail
    loadable: bool = False  # the old bake is read back (baker.bakefolder.read_bake) afterwards


BAKE = ("bake", "{scene}", "--workers", "1")


def _write_toml(env: Env, doc: dict) -> None:
    env.scene.write_text(dump_toml(doc))


def _edit(fn: Callable[[dict], None]) -> Callable[[Env], None]:
    def setup(env: Env) -> None:
        doc = copy.deepcopy(BASE)
        fn(doc)
        _write_toml(env, doc)
    return setup


def _set(doc: dict, key: str, value) -> None:
    *parents, last = key.split(".")
    t = doc
    for p in parents:
        t = t[int(p)] if isinstance(t, list) else t[p]
    if value is DEL:
        del t[last]
    else:
        t[last] = value


def toml(id: str, key: str, value, says: str | None = None) -> Case:
    """scene.toml with `key` (dotted: "sun.direction", "camera.0.name") set to value (DEL: removed)."""
    return Case(f"toml-{id}", BAKE, says if says is not None else key.split(".")[-1],
                setup=_edit(lambda d: _set(d, key, value)))


def toml_doc(id: str, fn: Callable[[dict], None], says: str) -> Case:
    return Case(f"toml-{id}", BAKE, says, setup=_edit(fn))


def occluder(id: str, entry, says: str) -> Case:
    return toml_doc(f"occluder-{id}", lambda d: d.__setitem__("occluder", [entry]), says)


def _no_sun(doc: dict) -> None:
    del doc["sun"]
    del doc["shadows"]["sun_cone_deg"]


SPHERE = {"kind": "sphere", "center": [0, 0.5, 0], "radius": 0.3}
PROP = {"kind": "prop", "mesh": "scene.glb", "path": [[0, 0, 0]]}

TOML_CASES = [
    # [sun]
    toml("sun-direction-string", "sun.direction", "up"),
    toml("sun-direction-zero", "sun.direction", [0, 0, 0]),
    toml("sun-direction-inf", "sun.direction", [INF, 1, 0]),
    toml("sun-direction-two", "sun.direction", [0, 1]),
    toml("sun-direction-missing", "sun.direction", DEL),
    toml("sun-irradiance-number", "sun.irradiance", 5),
    toml("sun-irradiance-negative", "sun.irradiance", [-1, 1, 1]),
    toml("sun-irradiance-missing", "sun.irradiance", DEL),
    toml("sun-angular-diameter-string", "sun.angular_diameter_deg", "1"),
    toml("sun-angular-diameter-negative", "sun.angular_diameter_deg", -1),
    toml("sun-angular-diameter-inf", "sun.angular_diameter_deg", INF),
    toml("sun-angular-diameter-bool", "sun.angular_diameter_deg", True),
    toml("sun-layer-number", "sun.layer", 1),
    toml("sun-mask-unknown", "sun.mask", "sdf"),
    toml("sun-mask-number", "sun.mask", 2),
    toml("sun-unknown-key", "sun.color", [1, 1, 1], "color"),
    # [sky]
    toml("sky-radiance-string", "sky.radiance", "bright"),
    toml("sky-radiance-two", "sky.radiance", [0.5, 0.5]),
    toml("sky-radiance-negative", "sky.radiance", [-0.5, 0.5, 0.5]),
    toml("sky-radiance-inf", "sky.radiance", [INF, 1, 1]),
    toml("sky-radiance-bool", "sky.radiance", True),
    toml_doc("sky-zenith-without-horizon", lambda d: d.__setitem__("sky", {"zenith": [1, 1, 1]}), "horizon"),
    toml_doc("sky-radiance-and-zenith", lambda d: d["sky"].update(zenith=[1, 1, 1], horizon=[1, 1, 1]), "radiance"),
    toml_doc("sky-horizon-table", lambda d: d.__setitem__("sky", {"zenith": [1, 1, 1], "horizon": {"r": 1}}),
             "horizon"),
    toml_doc("sky-zenith-negative", lambda d: d.__setitem__("sky", {"zenith": [1, 1, -1], "horizon": [1, 1, 1]}),
             "zenith"),
    toml("sky-unknown-key", "sky.ground", [0.1, 0.1, 0.1], "ground"),
    # [bake]
    toml("bake-texel-density-string", "bake.texel_density", "2"),
    toml("bake-texel-density-zero", "bake.texel_density", 0),
    toml("bake-texel-density-negative", "bake.texel_density", -1.0),
    toml("bake-texel-density-inf", "bake.texel_density", INF),
    toml("bake-texel-density-bool", "bake.texel_density", True),
    toml("bake-samples-float", "bake.samples", 16.5),
    toml("bake-samples-zero", "bake.samples", 0),
    toml("bake-samples-string", "bake.samples", "16"),
    toml("bake-samples-huge", "bake.samples", 100_000_000),
    toml("bake-bounces-negative", "bake.bounces", -1),
    toml("bake-bounces-huge", "bake.bounces", 65),
    toml("bake-bounces-bool", "bake.bounces", False),
    toml("bake-light-samples-zero", "bake.light_samples", 0),
    toml("bake-sun-samples-huge", "bake.sun_samples", 5000),
    toml("bake-stitch-lambda-zero", "bake.stitch_lambda", 0),
    toml("bake-stitch-lambda-inf", "bake.stitch_lambda", INF),
    toml("bake-probe-spacing-tiny", "bake.probe_spacing", 0.01),
    toml("bake-probe-spacing-string", "bake.probe_spacing", "1"),
    toml("bake-lightmap-uv-unknown", "bake.lightmap_uv", "uv1"),
    toml("bake-lightmap-uv-number", "bake.lightmap_uv", 1),
    toml("bake-denoise-unknown", "bake.denoise", "optix"),
    toml("bake-denoise-number", "bake.denoise", 1),
    # [render]
    toml("render-size-one", "render.size", [64]),
    toml("render-size-string-element", "render.size", [64, "48"]),
    toml("render-size-tiny", "render.size", [4, 4]),
    toml("render-size-huge", "render.size", [10000, 48]),
    toml("render-size-string", "render.size", "64x48"),
    toml("render-size-floats", "render.size", [64.0, 48.0]),
    toml("render-exposure-zero", "render.exposure", 0),
    toml("render-exposure-inf", "render.exposure", INF),
    toml("render-exposure-string", "render.exposure", "1"),
    toml("render-unknown-key", "render.gamma", 2.2, "gamma"),
    # [[camera]]
    toml("camera-name-empty", "camera.0.name", "", "name"),
    toml("camera-name-number", "camera.0.name", 3, "name"),
    toml("camera-name-missing", "camera.0.name", DEL, "name"),
    toml("camera-position-missing", "camera.0.position", DEL),
    toml("camera-position-string", "camera.0.position", "here"),
    toml("camera-target-two", "camera.0.target", [0, 0]),
    toml("camera-target-at-position", "camera.0.target", [0, 3, 6], "target"),
    toml_doc("camera-straight-down", lambda d: d["camera"][0].update(position=[0, 5, 0]), "straight"),
    toml("camera-fov-zero", "camera.0.fov_y_deg", 0),
    toml("camera-fov-180", "camera.0.fov_y_deg", 180),
    toml("camera-fov-inf", "camera.0.fov_y_deg", INF),
    toml("camera-fov-string", "camera.0.fov_y_deg", "60"),
    toml("camera-unknown-key", "camera.0.fov", 60, "fov"),
    toml_doc("camera-duplicate-names", lambda d: d["camera"].append(dict(d["camera"][0])), "unique"),
    toml("camera-number", "camera", 3, "camera"),
    toml("camera-table", "camera", {"name": "a", "position": [0, 3, 6], "target": [0, 0, 0]}, "camera"),
    # [shadows]
    toml("shadows-cone-negative", "shadows.cone_deg", -1),
    toml("shadows-cone-91", "shadows.cone_deg", 91),
    toml("shadows-cone-string", "shadows.cone_deg", "10"),
    toml("shadows-cone-inf", "shadows.cone_deg", INF),
    toml("shadows-influence-zero", "shadows.influence", 0),
    toml("shadows-influence-inf", "shadows.influence", INF),
    toml("shadows-influence-bool", "shadows.influence", True),
    toml("shadows-method-unknown", "shadows.method", "fast"),
    toml("shadows-method-number", "shadows.method", 1),
    toml("shadows-light-unknown", "shadows.light", "moon"),
    toml_doc("shadows-light-sun-without-sun", lambda d: (_no_sun(d), d["shadows"].update(light="sun")), "sun"),
    toml("shadows-sun-cone-46", "shadows.sun_cone_deg", 46),
    toml("shadows-sun-cone-negative", "shadows.sun_cone_deg", -1),
    toml("shadows-unknown-key", "shadows.softness", 1, "softness"),
    toml("shadows-not-a-table", "shadows", 1, "shadows"),
    # [[occluder]]
    occluder("kind-unknown", {**SPHERE, "kind": "cube"}, "kind"),
    occluder("kind-missing", {k: v for k, v in SPHERE.items() if k != "kind"}, "kind"),
    occluder("kind-number", {**SPHERE, "kind": 3}, "kind"),
    occluder("radius-zero", {**SPHERE, "radius": 0}, "radius"),
    occluder("radius-inf", {**SPHERE, "radius": INF}, "radius"),
    occluder("radius-string", {**SPHERE, "radius": "0.3"}, "radius"),
    occluder("radius-missing", {k: v for k, v in SPHERE.items() if k != "radius"}, "radius"),
    occluder("center-and-path", {**SPHERE, "path": [[0, 0.5, 0]]}, "path"),
    occluder("path-empty", {"kind": "character", "path": [], "speed": 1}, "path"),
    occluder("path-string", {"kind": "character", "path": "around", "speed": 1}, "path"),
    occluder("path-point-two", {"kind": "character", "path": [[0, 0]], "speed": 1}, "path"),
    occluder("path-without-speed", {"kind": "character", "path": [[0, 0, 0], [1, 0, 0]]}, "speed"),
    occluder("speed-negative", {"kind": "character", "path": [[0, 0, 0], [1, 0, 0]], "speed": -1}, "speed"),
    occluder("speed-inf", {"kind": "character", "path": [[0, 0, 0], [1, 0, 0]], "speed": INF}, "speed"),
    occluder("speed-string", {"kind": "character", "path": [[0, 0, 0], [1, 0, 0]], "speed": "1"}, "speed"),
    occluder("cone-100", {**SPHERE, "cone_deg": 100}, "cone_deg"),
    occluder("influence-zero", {**SPHERE, "influence": 0}, "influence"),
    occluder("capsule-a-missing", {"kind": "capsule", "b": [0, 1, 0], "radius": 0.2}, "'a'"),
    occluder("character-height", {"kind": "character", "path": [[0, 0, 0]], "height": 5}, "height"),
    occluder("character-spheres", {"kind": "character", "path": [[0, 0, 0]], "spheres": 7}, "spheres"),
    occluder("spheres-three-numbers", {"kind": "spheres", "path": [[0, 0, 0]], "spheres": [[0, 1, 0]]}, "spheres"),
    occluder("spheres-radius-zero", {"kind": "spheres", "path": [[0, 0, 0]], "spheres": [[0, 1, 0, 0]]}, "radius"),
    occluder("prop-mesh-missing", {**PROP, "mesh": "nope.glb"}, "nope.glb"),
    occluder("prop-mesh-number", {**PROP, "mesh": 3}, "mesh"),
    occluder("prop-scale-zero", {**PROP, "scale": 0}, "scale"),
    occluder("prop-scale-two", {**PROP, "scale": [1, 1]}, "scale"),
    occluder("prop-scale-negative", {**PROP, "scale": [1, -1, 1]}, "scale"),
    occluder("prop-rotation-string", {**PROP, "rotation_deg": "x"}, "rotation_deg"),
    occluder("unknown-key", {**SPHERE, "colour": "red"}, "colour"),
    toml("occluder-table", "occluder", dict(SPHERE), "occluder"),
    # the document itself
    toml("geometry-number", "geometry", 3, "geometry"),
    toml("geometry-missing", "geometry", DEL, "geometry"),
    toml("geometry-empty", "geometry", "", ""),  # the scene's own folder
]


def _raw(id: str, data: bytes, says: str) -> Case:
    return Case(f"toml-{id}", BAKE, says, setup=lambda env: env.scene.write_bytes(data))


TOML_CASES += [
    _raw("not-utf8", b'geometry = "scene.glb"\n# \xff\xfe\n', "TOML"),
    _raw("empty-file", b"", "geometry"),
    _raw("binary", struct.pack("<III", 0x46546C67, 2, 12), "TOML"),
]


# ---------------------------------------------------------------- glTF damage
def _glb_bytes(g: Gltf) -> bytes:
    with tempfile.TemporaryDirectory() as d:
        return g.write_glb(Path(d) / "x.glb").read_bytes()


def _glb_with_json(js: bytes, rest: bytes = b"") -> bytes:
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + rest
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def _position(g: Gltf) -> dict:
    return g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["attributes"]["POSITION"]]


def _glb(id: str, damage: Callable[[Gltf], bytes | None], says: str = "") -> Case:
    """scene.glb replaced by the base quad damaged by `damage` (which edits the Gltf, or returns
    the file's bytes itself)."""
    def setup(env: Env) -> None:
        g = _quad()
        data = damage(g)
        (env.folder / "scene.glb").write_bytes(_glb_bytes(g) if data is None else data)
    return Case(f"gltf-{id}", BAKE, says, setup=setup)


def _gltf(id: str, damage: Callable[[Gltf, Path], None], says: str = "", geometry: str = "scene.gltf") -> Case:
    """The base quad as scene.gltf + scene.bin, damaged by damage(gltf, folder) after writing."""
    def setup(env: Env) -> None:
        _quad().write_gltf(env.folder / "scene.gltf")
        damage(_quad(), env.folder)
        _write_toml(env, {**BASE, "geometry": geometry})
    return Case(f"gltf-{id}", BAKE, says, setup=setup)


def _edit_gltf_json(fn: Callable[[dict], None]) -> Callable[[Gltf, Path], None]:
    def damage(g: Gltf, folder: Path) -> None:
        doc = json.loads((folder / "scene.gltf").read_text())
        fn(doc)
        (folder / "scene.gltf").write_text(json.dumps(doc))
    return damage


def _set_position_float(g: Gltf, element: int, value: float) -> None:
    view = g.doc["bufferViews"][_position(g)["bufferView"]]
    at = view["byteOffset"] + 4 * element
    g.bin[at : at + 4] = pack([value], FLOAT)


def _set_index(g: Gltf, element: int, value: int) -> None:
    acc = g.doc["accessors"][g.doc["meshes"][0]["primitives"][0]["indices"]]
    at = g.doc["bufferViews"][acc["bufferView"]]["byteOffset"] + 4 * element
    g.bin[at : at + 4] = pack([value], UNSIGNED_INT)


def _doc(fn: Callable[[dict], None]) -> Callable[[Gltf], None]:
    return lambda g: fn(g.doc)


GLTF_CASES = [
    _glb("glb-truncated-header", lambda g: _glb_bytes(g)[:10]),
    _glb("glb-cut-in-json", lambda g: _glb_bytes(g)[:20 + struct.unpack_from("<I", _glb_bytes(g), 12)[0] // 2]),
    _glb("glb-empty", lambda g: b""),
    _glb("glb-bad-magic", lambda g: b"GLTF" + _glb_bytes(g)[4:]),
    _glb("glb-version-1", lambda g: _glb_bytes(g)[:4] + struct.pack("<I", 1) + _glb_bytes(g)[8:]),
    _glb("glb-length-past-end", lambda g: _glb_bytes(g)[:8] + struct.pack("<I", len(_glb_bytes(g)) + 100)
         + _glb_bytes(g)[12:]),
    _glb("glb-json-not-an-object", lambda g: _glb_with_json(b"[1, 2, 3]")),
    _glb("glb-json-malformed", lambda g: _glb_with_json(b'{"asset": {"version": ')),
    _gltf("gltf-json-a-string", lambda g, f: (f / "scene.gltf").write_text('"a glTF"')),
    _gltf("gltf-not-utf8", lambda g, f: (f / "scene.gltf").write_bytes(b'{"asset": "\xff\xfe"}')),
    _glb("accessor-past-its-view", _doc(lambda d: d["accessors"][0].update(byteOffset=24)), ""),
    _glb("view-past-its-buffer", _doc(lambda d: d["bufferViews"][0].update(byteLength=4096)), ""),
    _gltf("buffer-uri-missing", _edit_gltf_json(lambda d: d["buffers"][0].update(uri="absent.bin")), "absent.bin"),
    _gltf("buffer-data-uri-not-base64", _edit_gltf_json(
        lambda d: d["buffers"][0].update(uri="data:application/octet-stream;base64,@@not base64@@")), ""),
    _glb("index-past-vertex-count", lambda g: _set_index(g, 2, 7), ""),
    _glb("index-uint32-max", lambda g: _set_index(g, 2, 0xFFFFFFFF), ""),
    _glb("extension-required-unknown", lambda g: g.extension("EXT_made_up_by_a_test", required=True),
         "EXT_made_up_by_a_test"),
    _glb("extensions-required-not-a-list", _doc(lambda d: d.update(extensionsRequired="KHR_draco_mesh_compression")),
         ""),
    _glb("nan-position", lambda g: _set_position_float(g, 4, math.nan), "nan"),
    _glb("inf-position", lambda g: _set_position_float(g, 4, math.inf), ""),
    _glb("component-type-unknown", _doc(lambda d: d["accessors"][0].update(componentType=5130)), ""),
    _glb("accessor-type-unknown", _doc(lambda d: d["accessors"][0].update(type="VEC7")), ""),
    _glb("attribute-accessor-absent",
         _doc(lambda d: d["meshes"][0]["primitives"][0]["attributes"].update(POSITION=99)), ""),
    _glb("node-mesh-absent", _doc(lambda d: d["nodes"][0].update(mesh=7)), ""),
    _glb("node-cycle", _doc(lambda d: d["nodes"][0].update(children=[0])), ""),
    _glb("node-matrix-string", _doc(lambda d: d["nodes"][0].update(matrix="identity")), "matrix"),
    _glb("scene-index-absent", _doc(lambda d: d.update(scene=5)), ""),
    _glb("primitive-mode-unknown", _doc(lambda d: d["meshes"][0]["primitives"][0].update(mode=9)), "mode"),
    _glb("asset-version-1", _doc(lambda d: d["asset"].update(version="1.0")), "version"),
    _gltf("geometry-a-folder", lambda g, f: (f / "sub").mkdir(), "", geometry="sub"),
    _gltf("geometry-not-gltf", lambda g, f: (f / "scene.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"),
          "", geometry="scene.obj"),
]


# ---------------------------------------------------------------- the flags of every command
def _sceneless(env: Env) -> None:
    (env.tmp / "scratch" / "empty").mkdir(parents=True)


def _damaged_glb(env: Env) -> None:
    (env.tmp / "scratch").mkdir(exist_ok=True)
    (env.tmp / "scratch" / "bad.glb").write_bytes(b"glTF\x02\x00\x00\x00\x10")


def _exr_is_a_folder(env: Env) -> None:
    (env.out / "d.exr").mkdir()


def F(id: str, *args: str, says: str = "", usage: bool = False, setup=None) -> Case:
    return Case(f"flag-{id}", tuple(args), says, usage, setup)


SHOT = ("shot", "{scene}", "--camera", "a", "--out", "{out}/x.png")
CMP = ("compare", "{scene}", "--camera", "a", "--spp", "4", "--ssaa", "1", "--outdir", "{tmp}/cmp")
BENCH = ("bench", "{scene}", "--frames", "2", "--size", "64x48")
ACC = ("accuracy", "{scene}", "--spp", "4", "--ssaa", "1", "--outdir", "{tmp}/acc")
SHADOW = ("study", "shadowstudy", "{scene}", "--spp", "4", "--ssaa", "1", "--poses", "1", "--cones", "10")
PROPS = ("study", "propstudy", "{scene}", "--spp", "4", "--ssaa", "1")
SUN = ("study", "sunstudy", "{scene}", "--spp", "4", "--ssaa", "1", "--densities", "2")

FLAG_CASES = [
    F("no-command", says="command", usage=True),
    F("unknown-command", "frobnicate", says="invalid choice", usage=True),
    F("bake-without-scene", "bake", says="scene", usage=True),
    # bake
    F("bake-samples-float", *BAKE, "--samples", "1.5", says="--samples", usage=True),
    F("bake-samples-huge", *BAKE, "--samples", "100000000", says="bake samples"),
    F("bake-bounces-huge", *BAKE, "--bounces", "1000", says="bounces"),
    F("bake-texel-density-text", *BAKE, "--texel-density", "dense", says="--texel-density", usage=True),
    F("bake-texel-density-negative", *BAKE, "--texel-density", "-2", says="texel density"),
    F("bake-texel-density-inf", *BAKE, "--texel-density", "inf", says="texel density"),
    F("bake-texel-density-nan", *BAKE, "--texel-density", "nan", says="texel density"),
    F("bake-workers-negative", *BAKE[:2], "--workers", "-1", says="workers"),
    F("bake-workers-text", *BAKE[:2], "--workers", "many", says="--workers", usage=True),
    F("bake-quality-unknown", *BAKE, "--quality", "ultra", says="--quality", usage=True),
    F("bake-fit-unknown", *BAKE, "--fit", "best", says="--fit", usage=True),
    F("bake-denoise-unknown", *BAKE, "--denoise", "optix", says="--denoise", usage=True),
    F("bake-filter-negative", *BAKE, "--filter", "-1", says="filter"),
    F("bake-direction-filter-huge", *BAKE, "--direction-filter", "100", says="filter"),
    F("bake-stitch-lambda-zero", *BAKE, "--stitch-lambda", "0", says="lambda"),
    F("bake-stitch-lambda-nan", *BAKE, "--stitch-lambda", "nan", says="lambda"),
    F("bake-prop-resolution-huge", *BAKE, "--prop-resolution", "1000", says="prop resolution"),
    F("bake-lightmap-uv-unknown", *BAKE, "--lightmap-uv", "uv2", says="--lightmap-uv", usage=True),
    F("bake-lightmap-uv-texcoord1-absent", *BAKE, "--lightmap-uv", "TEXCOORD_1", "--force", says="TEXCOORD_1"),
    F("bake-seed-text", *BAKE, "--seed", "x", says="--seed", usage=True),
    F("bake-out-over-a-file", *BAKE, "--out", "{out}/r.json", says="r.json"),
    F("bake-folder-without-scene-toml", "bake", "{tmp}/empty", says="scene file not found", setup=_sceneless),
    # a bare glTF is a scene (docs/walk.md); a damaged one is one error line
    F("bake-scene-is-a-damaged-glb", "bake", "{tmp}/bad.glb", says="bad.glb", setup=_damaged_glb),
    F("init-damaged-glb", "init", "{tmp}/bad.glb", says="bad.glb", setup=_damaged_glb),
    F("init-not-a-gltf", "init", "{scene}", says="takes a .glb or .gltf"),
    F("init-missing-glb", "init", "{tmp}/none.glb", says="not found"),
    F("init-out-not-toml", "init", "{dir}/scene.glb", "--out", "{out}/x.txt", says="must be a .toml"),
    F("init-over-the-scene", "init", "{dir}/scene.glb", "--out", "{scene}", says="--force"),
    # shot
    F("shot-size-zero", *SHOT, "--size", "0x0", says="--size", usage=True),
    F("shot-size-huge", *SHOT, "--size", "10000x10", says="--size", usage=True),
    F("shot-size-text", *SHOT, "--size", "big", says="--size", usage=True),
    F("shot-size-three-numbers", *SHOT, "--size", "64x48x2", says="--size", usage=True),
    F("shot-ssaa-zero", *SHOT, "--ssaa", "0", says="ssaa"),
    F("shot-ssaa-negative", *SHOT, "--ssaa", "-2", says="ssaa"),
    F("shot-ssaa-text", *SHOT, "--ssaa", "x", says="--ssaa", usage=True),
    F("shot-mode-unknown", *SHOT, "--mode", "glossy", says="--mode", usage=True),
    F("shot-mode-sun-without-sun", *SHOT, "--mode", "ad+sun", says="sun", setup=_edit(_no_sun)),
    F("shot-sun-mask-unknown", *SHOT, "--sun-mask", "sdf", says="--sun-mask", usage=True),
    F("shot-gl-unknown", *SHOT, "--gl", "vulkan", says="--gl", usage=True),
    F("shot-gpu-negative", *SHOT, "--gpu", "-1", says="--gpu"),
    F("shot-gpu-text", *SHOT, "--gpu", "first", says="--gpu", usage=True),
    F("shot-gpu-absent", *SHOT, "--gpu", "99", says="99"),
    F("shot-gpu-with-osmesa", *SHOT, "--gl", "osmesa", "--gpu", "0", says="osmesa"),
    F("shot-time-nan", *SHOT, "--time", "nan", says="time"),
    F("shot-time-text", *SHOT, "--time", "later", says="--time", usage=True),
    F("shot-out-not-png", *SHOT[:4], "--out", "{out}/x.jpg", says=".png"),
    # --camera defaults to the first (docs/walk.md): a scene with none says so, before any bake
    F("shot-camera-missing-and-none-in-the-scene", "shot", "{scene}", "--out", "{out}/x.png", says="no [[camera]]",
      setup=_edit(lambda doc: doc.pop("camera"))),
    F("shot-camera-empty", *SHOT[:3], "", *SHOT[4:], says="camera"),
    F("shot-scene-missing", "shot", "{tmp}/nope/scene.toml", *SHOT[2:], says="not found"),
    F("shot-folder-without-scene-toml", "shot", "{tmp}/empty", *SHOT[2:], says="not found", setup=_sceneless),
    # compare
    F("compare-spp-zero", *CMP, "--spp", "0", says="spp"),
    F("compare-ssaa-zero", *CMP, "--ssaa", "0", says="ssaa"),
    F("compare-spp-text", *CMP, "--spp", "many", says="--spp", usage=True),
    F("compare-mode-unknown", *CMP, "--mode", "glossy", says="--mode", usage=True),
    F("compare-outdir-a-file", *CMP, "--outdir", "{out}/r.json", says="r.json"),
    # bench
    F("bench-frames-zero", *BENCH, "--frames", "0", says="frame"),
    F("bench-frames-negative", *BENCH, "--frames", "-3", says="frame"),
    F("bench-frames-text", *BENCH, "--frames", "many", says="--frames", usage=True),
    F("bench-size-one-number", *BENCH, "--size", "64", says="--size", usage=True),
    F("bench-mode-unknown", *BENCH, "--mode", "glossy", says="--mode", usage=True),
    F("bench-modes-unknown", *BENCH, "--modes", "flat,glossy", says="--modes", usage=True),
    F("bench-modes-empty", *BENCH, "--modes", ",", says="--modes", usage=True),
    F("bench-modes-sun-without-sun", *BENCH, "--modes", "ad,ad+sun", says="sun", setup=_edit(_no_sun)),
    F("bench-shadow-scale-3", *BENCH, "--shadow-scale", "3", says="--shadow-scale", usage=True),
    F("occluderbench-camera-unknown", "study", "occluderbench", "{scene}", "--props", "--camera", "nope", says="nope"),
    F("bench-scene-missing", "bench", "{tmp}/nope.toml", says="not found"),
    F("bench-chart-a-folder", *BENCH, "--chart", "{out}", says="chart"),
    # walk, demo
    F("walk-size-tiny", "walk", "{scene}", "--size", "4x4", says="--size", usage=True),
    F("walk-frames-text", "walk", "{scene}", "--frames", "x", says="--frames", usage=True),
    F("walk-mode-unknown", "walk", "{scene}", "--mode", "glossy", says="--mode", usage=True),
    F("soak-frames-zero", "study", "soak", "{scene}", "--frames", "0", says="--frames"),
    F("soak-reloads-negative", "study", "soak", "{scene}", "--frames", "2", "--reloads", "-1", says="--reloads"),
    F("soak-size-tiny", "study", "soak", "{scene}", "--size", "2x2", says="--size", usage=True),
    F("demo-scene-missing", "demo", "{tmp}/nope.toml", "--outdir", "{tmp}/demo", says="not found"),
    # accuracy
    F("accuracy-modes-unknown", *ACC, "--modes", "flat,glossy", says="--modes", usage=True),
    F("accuracy-sun-mask-unknown", *ACC, "--sun-mask", "sdf", says="--sun-mask", usage=True),
    F("accuracy-spp-zero", *ACC, "--spp", "0", says="spp"),
    F("accuracy-ssaa-zero", *ACC, "--ssaa", "0", says="ssaa"),
    F("accuracy-json-a-folder", *ACC, "--json", "{out}", says="folder"),
    F("accuracy-second-scene-missing", *ACC[:2], "{tmp}/nope.toml", *ACC[2:], says="not found"),
    F("accuracy-without-scene", "accuracy", says="scenes", usage=True),
    # dirstudy
    F("dirstudy-sigmas-text", "study", "dirstudy", "{scene}", "--sigmas", "a,b", says="--sigmas"),
    F("dirstudy-sigmas-negative", "study", "dirstudy", "{scene}", "--spp", "4", "--ssaa", "1", "--sigmas", "-1",
      says="sigma"),
    F("dirstudy-spp-zero", "study", "dirstudy", "{scene}", "--spp", "0", "--ssaa", "1", "--sigmas", "1", says="spp"),
    # shadowstudy
    F("shadowstudy-cones-text", *SHADOW, "--cones", "a", says="--cones"),
    F("shadowstudy-cones-95", *SHADOW, "--cones", "95", says="--cones"),
    F("shadowstudy-poses-zero", *SHADOW, "--poses", "0", says="--poses"),
    F("shadowstudy-light-unknown", *SHADOW, "--light", "moon", says="--light", usage=True),
    F("shadowstudy-shadow-scale-3", *SHADOW, "--shadow-scale", "3", says="--shadow-scale", usage=True),
    F("shadowstudy-view-three-numbers", *SHADOW, "--view", "1,2,3", says="view"),
    F("shadowstudy-camera-unknown", *SHADOW, "--camera", "nope", says="nope"),
    F("shadowstudy-light-sun-without-sun", *SHADOW, "--light", "sun", says="sun", setup=_edit(_no_sun)),
    # propstudy
    F("propstudy-rays-8", *PROPS, "--rays", "8", says="--rays"),
    F("propstudy-cone-100", *PROPS, "--cone", "100", says="--cone"),
    F("propstudy-chart-with-missing", *PROPS, "--chart-with", "{tmp}/nope.json", says="nope.json"),
    F("propstudy-view-text", *PROPS, "--view", "a,b,c,d,e,f", says="view"),
    F("propstudy-camera-unknown", *PROPS, "--camera", "nope", says="nope"),
    F("propstudy-resolutions-empty", *PROPS, "--resolutions", "", says="--resolutions"),
    # sunstudy
    F("sunstudy-densities-zero", *SUN, "--densities", "0", says="--densities"),
    F("sunstudy-densities-text", *SUN, "--densities", "a", says="--densities"),
    F("sunstudy-spp-zero", *SUN, "--spp", "0", says="spp"),
    F("sunstudy-no-sun", *SUN, says="sun", setup=_edit(_no_sun)),
    # seambench, fitspheres, raybench, chart
    F("seambench-sizes-zero", "study", "seambench", "--sizes", "0", says="--sizes"),
    F("seambench-sizes-text", "study", "seambench", "--sizes", "a", says="--sizes"),
    F("seambench-scene-missing", "study", "seambench", "--sizes", "4", "--scene", "{tmp}/nope.toml", says="not found"),
    F("fitspheres-mesh-missing", "study", "fitspheres", "{tmp}/nope.glb", says="nope.glb"),
    F("fitspheres-mesh-damaged", "study", "fitspheres", "{tmp}/bad.glb", says="bad.glb", setup=_damaged_glb),
    F("fitspheres-counts-text", "study", "fitspheres", "{dir}/scene.glb", "--counts", "a", says="--counts"),
    F("fitspheres-counts-zero", "study", "fitspheres", "{dir}/scene.glb", "--counts", "0", says="count"),
    F("fitspheres-toml-zero", "study", "fitspheres", "{dir}/scene.glb", "--toml", "0", says="--toml"),
    F("fitspheres-mesh-name-unknown", "study", "fitspheres", "{dir}/scene.glb", "--mesh", "nope", says="nope"),
    F("raybench-samples-zero", "study", "raybench", "{scene}", "--samples", "0", "--workers", "1", says="samples"),
    F("raybench-scene-missing", "study", "raybench", "{tmp}/nope.toml", says="not found"),
    F("chart-camera-unknown", "chart", "{scene}", "--camera", "nope", "--out", "{tmp}/chart.png", says="nope"),
    F("chart-spp-text", "chart", "{scene}", "--spp", "x", says="--spp", usage=True),
]


# ---------------------------------------------------------------- outputs that cannot be written
def W(id: str, *args: str, says: str = "", setup=None) -> Case:
    return Case(f"unwritable-{id}", tuple(args), says, setup=setup)


UNWRITABLE_CASES = [
    W("shot-out-under-proc", *SHOT[:4], "--out", "/proc/nope/x.png", says="/proc/nope"),
    W("shot-out-in-proc", *SHOT[:4], "--out", "/proc/x.png", says="/proc"),
    W("shot-out-read-only-folder", *SHOT[:4], "--out", "{ro}/x.png", says="--out"),
    W("shot-out-parent-a-file", *SHOT[:4], "--out", "{out}/x.png/y.png", says="x.png"),
    W("shot-exr-a-folder", *SHOT[:4], "--out", "{out}/d.png", says="d.exr", setup=_exr_is_a_folder),
    W("compare-outdir-under-proc", *CMP, "--outdir", "/proc/nope", says="/proc/nope"),
    W("compare-outdir-read-only", *CMP, "--outdir", "{ro}", says=""),
    W("bench-chart-under-proc", *BENCH, "--chart", "/proc/nope/c.png", says="/proc/nope"),
    W("bench-chart-read-only", *BENCH, "--chart", "{ro}/c.png", says="--chart"),
    W("accuracy-json-under-proc", *ACC, "--json", "/proc/nope/r.json", says="/proc/nope"),
    W("accuracy-json-read-only", *ACC, "--json", "{ro}/r.json", says="--json"),
    W("accuracy-outdir-under-proc", *ACC[:-1], "/proc/nope", says="/proc/nope"),
    W("bake-out-under-proc", *BAKE, "--out", "/proc/nope/x.bake", says="/proc/nope"),
    W("walk-screenshot-under-proc", "walk", "{scene}", "--frames", "1", "--screenshot", "/proc/nope/w.png",
      says="/proc/nope"),
    W("demo-outdir-under-proc", "demo", "{scene}", "--outdir", "/proc/nope", says="/proc/nope"),
    W("shadowstudy-json-under-proc", *SHADOW, "--json", "/proc/nope/s.json", says="/proc/nope"),
    W("propstudy-json-under-proc", *PROPS, "--json", "/proc/nope/p.json", says="/proc/nope"),
    W("sunstudy-json-under-proc", *SUN, "--json", "/proc/nope/s.json", says="/proc/nope"),
    W("seambench-chart-under-proc", "study", "seambench", "--sizes", "4", "--chart", "/proc/nope/c.png", says="/proc/nope"),
]


# ---------------------------------------------------------------- a full disk
def _mount_tmpfs(env: Env, name: str, size_kib: int) -> Path:
    mnt = env.tmp / name
    mnt.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size_kib}k", "tmpfs", str(mnt)],
                           capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as e:
        pytest.skip(f"no tmpfs here ({e}); the patched-write cases stand in")
    if r.returncode:
        pytest.skip(f"cannot mount a tmpfs here ({r.stderr.strip()}); the patched-write cases stand in")
    env.cleanups.append(lambda: subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=30))
    return mnt


def _fill(folder: Path) -> None:
    """Write a filler file until the file system is full."""
    fd = os.open(folder / "filler", os.O_WRONLY | os.O_CREAT, 0o644)
    try:
        while True:
            os.write(fd, b"\0" * 4096)
    except OSError as e:
        assert e.errno == errno.ENOSPC, e
    finally:
        os.close(fd)


def _bake_on_full_tmpfs(env: Env) -> None:
    size = sum(p.stat().st_size for p in env.folder.rglob("*") if p.is_file())
    mnt = _mount_tmpfs(env, "fs", size // 1024 + 256)
    shutil.copytree(env.folder, mnt / env.folder.name)
    env.folder = mnt / env.folder.name
    _fill(mnt)


def _shot_on_full_tmpfs(env: Env) -> None:
    mnt = _mount_tmpfs(env, "outfs", 256)
    for name, data in PRE_EXISTING.items():
        (mnt / name).write_bytes(data)
    env.out = mnt
    _fill(mnt)


def D(id: str, *args: str, patch: str | None = None, under: str = "{dir}", says: str = "", setup=None,
      loadable: bool = False) -> Case:
    return Case(f"full-disk-{id}", tuple(args), says, setup=setup, patch=patch, under=under, loadable=loadable)


REBAKE = (*BAKE, "--force")
FULL_DISK_CASES = [
    D("bake-exr", *REBAKE, patch="exr", says="no space", loadable=True),
    D("bake-atlas-npz", *REBAKE, patch="npz", says="no space", loadable=True),
    D("bake-manifest", *REBAKE, patch="text", says="no space", loadable=True),
    D("bake-swap-into-place", *REBAKE, patch="swap", under="{bake}", says="no space", loadable=True),
    D("bake-every-write", *REBAKE, patch="disk", says="no space", loadable=True),
    D("shot-exr", *SHOT, patch="exr", under="{out}", says="no space"),
    D("shot-png", *SHOT, patch="png", under="{out}", says="no space"),
    D("bake-tmpfs", *REBAKE, says="no space", setup=_bake_on_full_tmpfs, loadable=True),
    D("shot-tmpfs", *SHOT, says="no space", setup=_shot_on_full_tmpfs),
]

CASES = TOML_CASES + GLTF_CASES + FLAG_CASES + UNWRITABLE_CASES + FULL_DISK_CASES


def _study_full_case_ids(cases: list[Case]) -> set[str]:
    """The cases of `dirlight study NAME` after the first of each study: the studies' full case
    (marked `full`, in `make test-all`); `make test` keeps each study's first case as its smoke
    test of the contract (docs/tests.md)."""
    seen, full = set(), set()
    for c in cases:
        if c.args[:1] == ("study",):
            if c.args[1] in seen:
                full.add(c.id)
            seen.add(c.args[1])
    return full


STUDY_FULL = _study_full_case_ids(CASES)


# ---------------------------------------------------------------- the checks
ERROR = "dirlight: error:"
ANY_ERROR = re.compile(r"^dirlight(?: [a-z]+){0,2}: error:")


def _error_line(stderr: str, usage: bool) -> str:
    """The one error line of stderr, after asserting the contract's shape."""
    assert "Traceback" not in stderr, "a traceback on stderr"
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert lines, "nothing on stderr"
    if usage:
        # argparse's own errors (a bad flag value, a missing argument) exit 2 with its usage block
        # (a `usage:` line and its indented continuation lines) and then `PROG: error: ...`, where
        # PROG is `dirlight`, or `dirlight COMMAND` for a subcommand's flags: argparse names the
        # subparser. That is counted as the one error line; the usage block is allowed for these
        # cases only.
        if lines[0].startswith("usage:"):
            i = 1
            while i < len(lines) and lines[i][:1].isspace():
                i += 1
            lines = lines[i:]
        assert len(lines) == 1 and ANY_ERROR.match(lines[0]), f"not a usage block and one error line: {lines}"
        return lines[0]
    assert not any(ln.startswith("usage:") for ln in lines), "a usage block where the product should have checked"
    errors = [ln for ln in lines if ANY_ERROR.match(ln)]
    assert len(errors) == 1, f"{len(errors)} error lines: {errors}"
    assert lines[-1].startswith(ERROR), f"stderr does not end with the error line: {lines[-3:]}"
    return lines[-1]


def _files(folder: Path) -> dict[str, tuple[str, int]]:
    """Every file under folder: relative path -> (sha256, mtime_ns)."""
    return {str(p.relative_to(folder)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


def _entries(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir()}


def _unwritable(env: Env) -> Path:
    """A folder this process cannot write: a 0o555 folder, or (as root, whom permissions do not
    stop) /sys/kernel, where not even root can create a file."""
    ro = env.tmp / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    env.cleanups.append(lambda: ro.chmod(0o755))
    if not os.access(ro, os.W_OK):
        return ro
    sysfs = Path("/sys/kernel")
    try:
        with tempfile.TemporaryFile(dir=sysfs):
            pass
    except OSError:
        return sysfs
    pytest.skip("no folder here that this user cannot write")


@pytest.fixture(scope="module")
def baked(tmp_path_factory, zygote):
    """The tiny scene baked once (samples 16, bounces 0, texel density 2) and the wrapper script."""
    root = tmp_path_factory.mktemp("bad_input_suite")
    folder = root / "ok"
    folder.mkdir()
    _quad().write_glb(folder / "scene.glb")
    (folder / "scene.toml").write_text(dump_toml(BASE))
    r = _dirlight(["bake", str(folder / "scene.toml"), "--workers", "1"])
    assert r.returncode == 0, r.stderr[-3000:]
    wrapper = root / "enospc.py"
    wrapper.write_text(WRAPPER)
    return folder, wrapper


def test_the_table(baked):
    """At least 40 cases, unique ids; the base scene and its bake are valid (so every case's
    failure is its own breakage)."""
    from baker.bakefolder import read_bake
    from baker.scene import load_scene

    ids = [c.id for c in CASES]
    assert len(ids) >= 40 and len(set(ids)) == len(ids)
    folder, _ = baked
    scene = load_scene(folder / "scene.toml")
    assert [c.name for c in scene.cameras] == ["a"] and scene.sun is not None and scene.occluders
    read_bake(folder / "ok.bake")


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=pytest.mark.full if c.id in STUDY_FULL else ())
                                  for c in CASES])
def test_bad_input(baked, tmp_path, case):
    base, wrapper = baked
    env = Env(tmp=tmp_path, folder=tmp_path / "ok", out=tmp_path / "out")
    shutil.copytree(base, env.folder)
    env.out.mkdir()
    for name, data in PRE_EXISTING.items():
        (env.out / name).write_bytes(data)
    try:
        if any("{ro}" in a for a in case.args):
            env.ro = _unwritable(env)
        if case.setup:
            case.setup(env)
        bake_before, out_before = _files(env.bake), _files(env.out)
        entries_before, out_entries_before = _entries(env.folder), _entries(env.out)
        args = [a.format(**env.fields()) for a in case.args]
        extra = None
        if case.patch:
            extra = {"DLT_PATCH": case.patch, "DLT_UNDER": case.under.format(**env.fields()), "DLT_REPO": str(REPO)}
        try:
            r = _dirlight(args, extra, wrapper if case.patch else None)
        except subprocess.TimeoutExpired:
            pytest.fail(f"dirlight {' '.join(args)} ran past {TIMEOUT_S} s")
        tail = "\n".join(r.stderr.splitlines()[-15:])
        where = f"dirlight {' '.join(args)}\n--- stderr (tail) ---\n{tail}"
        assert r.returncode == 2, f"exit {r.returncode}, not 2: {where}"
        line = _error_line(r.stderr, case.usage)
        print(f"{case.id}: {line}")  # pytest -rP (or -s) lists every case's error line
        assert case.says.lower() in line.lower(), f"the error line does not say {case.says!r}: {line}"
        if case.id == "full-disk-bake-swap-into-place":
            # every rename onto ok.bake fails here, putting the old one back too: the previous bake
            # waits in ok.bake.old, and the next reader of the folder puts it back (bakefolder.recover)
            from baker.bakefolder import recover

            recover(env.bake)
        assert env.bake.is_dir(), f"the bake folder is gone: {where}"
        assert _files(env.bake) == bake_before, f"the existing bake was touched: {where}"
        if case.loadable:
            from baker.bakefolder import read_bake

            read_bake(env.bake)
        entries = _entries(env.folder)
        assert not entries_before - entries, f"removed beside the bake: {sorted(entries_before - entries)}"
        left = sorted(n for n in entries - entries_before if "partial" in n or "tmp" in n or n.endswith(".old"))
        if case.id.startswith("full-disk-bake"):
            # a bake whose passes all ran keeps its checkpoint when the folder cannot be written:
            # `dirlight bake` resumes from it once there is room (README: an interrupted bake
            # resumes from its last finished pass); it must be a complete one, nothing else is left
            checkpoint = env.bake.with_name(env.bake.name + ".partial")
            if checkpoint.name in left:
                assert (checkpoint / "state.npz").is_file() and not list(checkpoint.glob("*.tmp*")), where
                left.remove(checkpoint.name)
        assert not left, f"left beside the bake: {left}: {where}"
        assert _files(env.out) == out_before and _entries(env.out) == out_entries_before, \
            f"the outputs folder changed: {sorted(_entries(env.out) ^ out_entries_before)} {where}"
    finally:
        for cleanup in reversed(env.cleanups):
            cleanup()


# one case of each kind, and one that bakes before it fails
ZYGOTE_CHECKS = ("toml-sun-direction-string", "gltf-node-cycle", "flag-no-command", "flag-shot-gpu-text",
                 "flag-shadowstudy-camera-unknown", "unwritable-shadowstudy-json-under-proc")


@pytest.mark.parametrize("case_id", ZYGOTE_CHECKS)
def test_the_zygote_answers_as_python_m_dirlight(baked, tmp_path, case_id):
    """A case's command in a fork of the zygote and in a fresh `python3 -m dirlight`: the same exit
    code, stdout and stderr."""
    (case,) = [c for c in CASES if c.id == case_id]
    base, _ = baked
    env = Env(tmp=tmp_path, folder=tmp_path / "ok", out=tmp_path / "out")
    shutil.copytree(base, env.folder)
    env.out.mkdir()
    try:
        if any("{ro}" in a for a in case.args):
            env.ro = _unwritable(env)
        if case.setup:
            case.setup(env)
        args = [a.format(**env.fields()) for a in case.args]
        forked, fresh = _dirlight(args), _python_m_dirlight(args)
        assert (forked.returncode, forked.stdout, forked.stderr) == (fresh.returncode, fresh.stdout, fresh.stderr)
        assert fresh.returncode == 2
    finally:
        for cleanup in reversed(env.cleanups):
            cleanup()
