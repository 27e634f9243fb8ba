"""`dirlight study soak SCENE`: many frames headless along the bench's camera path, with the scene's
characters and props, and the scene reloaded many times; resident memory and the count of live GL
objects at the start and at the end (docs/commands.md).

Live GL objects are counted by the driver itself: glIsTexture / glIsBuffer / glIsFramebuffer /
glIsVertexArray / glIsRenderbuffer / glIsProgram over every name up to the next one the driver
hands out (Mesa never reuses a name soon, so the next name only grows; the live count is what
must stay flat). Resident memory is /proc/self/statm's resident pages.
"""

from __future__ import annotations

import argparse
import ctypes
import ctypes.util
import functools
import os
import time
from pathlib import Path

import moderngl
import numpy as np

from baker.bakefolder import Bake
from baker.errors import DirlightError
from baker.scene import Scene
from dirlight import args as args_

KINDS = ("texture", "buffer", "framebuffer", "renderbuffer", "vertex_array", "program")
_IS = {"texture": "glIsTexture", "buffer": "glIsBuffer", "framebuffer": "glIsFramebuffer",
       "renderbuffer": "glIsRenderbuffer", "vertex_array": "glIsVertexArray", "program": "glIsProgram"}
WARMUP = 20  # frames before the first reading (programs compiled, targets allocated)
RELOAD_WARMUP = 10  # reloads before the reload reading: the allocator and the driver settle over the
# first ones (measured, courtyard: +10 MiB over 30 reloads, then flat to 80; GL objects flat throughout)


def _gl_function(ctx: moderngl.Context, name: str, restype=ctypes.c_ubyte):
    """A GL entry point of the current context, as ctypes restype f(GLuint)."""
    from viewer.context import current_backend

    proto = ctypes.CFUNCTYPE(restype, ctypes.c_uint)
    if current_backend() == "osmesa":
        address = ctx.extra["loader"].load_opengl_function(name)
    else:
        address = _egl_get_proc_address()(name.encode())
    if not address:
        raise RuntimeError(f"no {name} in this context")
    return proto(address)


@functools.lru_cache(maxsize=1)
def _egl_get_proc_address():
    """libEGL's eglGetProcAddress, found once (ctypes.util.find_library runs ldconfig each call)."""
    egl = ctypes.CDLL(ctypes.util.find_library("EGL"))
    egl.eglGetProcAddress.restype, egl.eglGetProcAddress.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
    return egl.eglGetProcAddress


def next_names(ctx: moderngl.Context) -> dict[str, int]:
    """The name the driver hands out next, per kind (a throwaway object each, released)."""
    tex = ctx.texture((1, 1), 4)
    buf = ctx.buffer(reserve=4)
    rb = ctx.renderbuffer((1, 1))
    fbo = ctx.framebuffer([tex])
    prog = ctx.program(vertex_shader="#version 330 core\nvoid main() { gl_Position = vec4(0.0); }",
                       fragment_shader="#version 330 core\nout vec4 f;\nvoid main() { f = vec4(1.0); }")
    vao = ctx.vertex_array(prog, [])
    names = {"texture": tex.glo, "buffer": buf.glo, "renderbuffer": rb.glo, "framebuffer": fbo.glo,
             "vertex_array": vao.glo, "program": prog.glo}
    for obj in (vao, prog, fbo, rb, buf, tex):
        obj.release()
    return names


def live_objects(ctx: moderngl.Context) -> dict[str, int]:
    """Live GL objects per kind: the names below the next one that the driver says exist."""
    top = next_names(ctx)
    # a deleted program stays alive while it is the current one (GL 4.6 core, 7.3): unbind it
    _gl_function(ctx, "glUseProgram", None)(0)
    out = {}
    for kind in KINDS:
        is_kind = _gl_function(ctx, _IS[kind])
        out[kind] = sum(1 for name in range(1, top[kind] + 1) if is_kind(name))
    return out


def resident_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def reading(ctx: moderngl.Context) -> dict:
    ctx.finish()
    return {"resident_mib": round(resident_mib(), 1), "gl_objects": live_objects(ctx)}


def soak(scene: Scene, bake: Bake, frames: int = 10_000, size: tuple[int, int] = (320, 180), reloads: int = 20,
         ctx: moderngl.Context | None = None, log=print) -> dict:
    """Render `frames` frames along bench.camera_path (the occluders and props moving), reading
    memory and GL objects after WARMUP frames and at the end; then create and release the
    renderer `reloads` times, reading again. -> {"frames", "size", "start", "end", "reloads",
    "after_reloads", "seconds"}."""
    from viewer.bench import BENCH_FPS, camera_path
    from viewer.context import headless_context
    from viewer.renderer import Renderer

    ctx = headless_context() if ctx is None else ctx
    path = camera_path(scene, min(frames, 600))
    renderer = Renderer(ctx, scene, bake)
    t0 = time.perf_counter()
    try:
        for k in range(WARMUP):
            renderer.render(renderer.frame(path[k % len(path)], size, time=k / BENCH_FPS))
        start = reading(ctx)
        log(f"soak: after {WARMUP} frames: {start}")
        for k in range(frames):
            renderer.render(renderer.frame(path[k % len(path)], size, time=(WARMUP + k) / BENCH_FPS))
            if (k + 1) % 2000 == 0:
                log(f"soak: {k + 1} frames, {resident_mib():.1f} MiB resident")
        end = reading(ctx)
        log(f"soak: after {frames} more frames: {end}")
    finally:
        renderer.release()
    released = reading(ctx)

    def reload() -> None:
        r = Renderer(ctx, scene, bake)
        r.render(r.frame(path[0], size))
        r.release()

    for _ in range(RELOAD_WARMUP):
        reload()
    warmed = reading(ctx)
    for _ in range(reloads):
        reload()
    after = reading(ctx)
    log(f"soak: released: {released}; after {RELOAD_WARMUP} reloads: {warmed}; after {reloads} more: {after}")
    return {"frames": frames, "size": list(size), "start": start, "end": end, "released": released,
            "reload_warmup": RELOAD_WARMUP, "warmed": warmed, "reloads": reloads, "after_reloads": after,
            "seconds": round(time.perf_counter() - t0, 1)}


def markdown(result: dict) -> str:
    rows = [(f"after {WARMUP} frames", result["start"]), (f"after {result['frames']} more frames", result["end"]),
            ("renderer released", result["released"]), (f"after {result['reload_warmup']} reloads", result["warmed"]),
            (f"after {result['reloads']} more reloads", result["after_reloads"])]
    head = "| when | resident MiB | " + " | ".join(KINDS) + " |\n|---|---|" + "---|" * len(KINDS) + "\n"
    return head + "\n".join(f"| {when} | {r['resident_mib']} | " + " | ".join(str(r["gl_objects"][k]) for k in KINDS)
                            + " |" for when, r in rows)


def is_flat(result: dict, memory_mib: float = 8.0) -> bool:
    """The GL objects equal at the start and the end of the frames and all through the reloads
    (none left by a released renderer); resident memory within memory_mib over the frames and over
    the reloads after their warm-up."""
    s, e, rel, warm, after = (result[k] for k in ("start", "end", "released", "warmed", "after_reloads"))
    return (s["gl_objects"] == e["gl_objects"] and rel["gl_objects"] == warm["gl_objects"] == after["gl_objects"]
            and abs(e["resident_mib"] - s["resident_mib"]) <= memory_mib
            and abs(after["resident_mib"] - warm["resident_mib"]) <= memory_mib and np.isfinite(s["resident_mib"]))


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="dirlight study soak", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("scene", type=Path)
    args_.add_gl_args(p)
    p.add_argument("--frames", type=int, default=10_000)
    p.add_argument("--size", type=args_.size, default=(320, 180))
    p.add_argument("--reloads", type=int, default=20, help="times the renderer is created and released after the frames")
    args_.add_bake_args(p, out=False)

    return p


def command(args) -> int:
    if args.reloads < 0:
        raise DirlightError("--reloads must be >= 0")
    scene, bake = args_.scene_and_bake(args)
    result = soak(scene, bake, args.frames, args.size, args.reloads, log=args_.log)
    print(markdown(result))
    flat = is_flat(result)
    print(f"{result['frames']} frames at {args.size[0]}x{args.size[1]} and {args.reloads} reloads in {result['seconds']} s: "
          + ("flat (GL objects equal, resident memory within 8 MiB)" if flat else "NOT FLAT"))
    return 0 if flat else 1


def main(argv: list[str] | None = None) -> int:
    return args_.run(build_parser().parse_args(argv), command)


if __name__ == "__main__":
    raise SystemExit(main())
