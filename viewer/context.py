"""Where a moderngl context comes from: headless EGL or OSMesa (shot, bench, tests) or a glfw
window (walk).

The renderer takes either; nothing else in the viewer knows which it has.

Headless backends (`--gl` on every command that renders, or DIRLIGHT_GL in the environment):
  egl     glcontext's EGL backend (the surfaceless or device platform; `--gpu N` picks the N-th
          EGL device through EGL_EXT_device_enumeration, glcontext's device_index);
  osmesa  Mesa's libOSMesa (Debian `libosmesa6`), made current through ctypes on a 16 x 16
          buffer (we render into our own framebuffers) and handed to moderngl by a loader
          whose load_opengl_function wraps OSMesaGetProcAddress; a core-profile context of
          GL_REQUIRE's version (OSMesaCreateContextAttribs). glcontext has no OSMesa backend.
  auto    EGL, then OSMesa with one note line; neither: one error line naming both causes.
Mesa 25.1 removed OSMesa (docs/gl.md: which systems still ship it).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import sys

import moderngl

from baker.errors import DirlightError

GL_REQUIRE = 330  # GLSL 3.30 core: the shaders/ files' #version
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "lavapipe")
BACKENDS = ("auto", "egl", "osmesa")
ENV_BACKEND = "DIRLIGHT_GL"  # the backend when no --gl is given
ENV_OSMESA = "DIRLIGHT_OSMESA_LIBRARY"  # libOSMesa's path (default: found by ctypes.util)

_headless: moderngl.Context | None = None
_backend: str | None = None  # the backend _headless came from: "egl" or "osmesa"
_request: dict = {"backend": None, "gpu": None}  # set by configure (the CLI's --gl and --gpu)


def configure(backend: str | None = None, gpu: int | None = None) -> None:
    """The headless backend and EGL device the process's context will come from (before its
    first use; None = DIRLIGHT_GL or auto, and EGL's default device)."""
    if backend is not None and backend not in BACKENDS:
        raise DirlightError(f"--gl must be one of {', '.join(BACKENDS)}, got {backend!r}")
    if gpu is not None and gpu < 0:
        raise DirlightError(f"--gpu must be an EGL device index >= 0, got {gpu}")
    if _headless is not None and (backend not in (None, _request["backend"]) or gpu != _request["gpu"]):
        raise DirlightError("the headless GL context exists already: configure its backend first")
    _request.update(backend=backend, gpu=gpu)


def requested_backend() -> str:
    """--gl, else DIRLIGHT_GL, else auto."""
    backend = _request["backend"] or os.environ.get(ENV_BACKEND) or "auto"
    if backend not in BACKENDS:
        raise DirlightError(f"{ENV_BACKEND} must be one of {', '.join(BACKENDS)}, got {backend!r}")
    return backend


def current_backend() -> str | None:
    """"egl" or "osmesa" once the headless context exists."""
    return _backend


def headless_context() -> moderngl.Context:
    """The process's one standalone context (made on first use, then shared), from the requested
    backend (module doc).

    One per process because contexts are costly to create and some drivers leak them.
    """
    global _headless, _backend
    if _headless is not None:
        return _headless
    backend, gpu = requested_backend(), _request["gpu"]
    if gpu is not None and backend == "osmesa":
        raise DirlightError("--gpu picks an EGL device; OSMesa renders on the CPU (use --gl egl or auto)")
    causes = []
    if backend in ("auto", "egl"):
        try:
            _headless, _backend = egl_context(gpu), "egl"
        except Exception as e:  # glcontext raises plain Exception when EGL or the driver is missing
            causes.append(f"EGL: {_one_line(e)}")
    if _headless is None and backend in ("auto", "osmesa") and not (backend == "auto" and gpu is not None):
        try:
            _headless, _backend = osmesa_context(), "osmesa"
            if causes:
                print(f"dirlight: note: {causes[0]}; rendering through OSMesa instead", file=sys.stderr)
        except Exception as e:
            causes.append(f"OSMesa: {_one_line(e)}")
    if _headless is None:
        raise DirlightError(f"cannot create a headless OpenGL {GL_REQUIRE / 100:.1f} core context ("
                            + "; ".join(causes) + ")")
    return _headless


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def egl_context(gpu: int | None = None) -> moderngl.Context:
    """A standalone EGL context on the default device, or on EGL device `gpu`."""
    kw = {} if gpu is None else {"device_index": int(gpu)}
    return moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRE, **kw)


# OSMesa's constants (GL/osmesa.h)
OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, OSMESA_STENCIL_BITS = 0x22, 0x1908, 0x30, 0x31
OSMESA_PROFILE, OSMESA_CORE_PROFILE, OSMESA_MAJOR, OSMESA_MINOR = 0x33, 0x34, 0x36, 0x37
GL_UNSIGNED_BYTE = 0x1401
OSMESA_SIZE = 16  # the default framebuffer's side: nothing is drawn to it


class OSMesaLoader:
    """An OSMesa core-profile context, current on this thread, as a moderngl loader."""

    def __init__(self, require: int = GL_REQUIRE, library: str | None = None) -> None:
        path = library or os.environ.get(ENV_OSMESA) or ctypes.util.find_library("OSMesa")
        if not path:
            raise RuntimeError("libOSMesa not found (Debian/Ubuntu: apt install libosmesa6; Mesa 25.1 removed it)")
        try:
            self.lib = ctypes.CDLL(path)
        except OSError as e:
            raise RuntimeError(f"cannot load {path} ({e})") from None
        create = self.lib.OSMesaCreateContextAttribs
        create.restype, create.argtypes = ctypes.c_void_p, [ctypes.POINTER(ctypes.c_int), ctypes.c_void_p]
        attribs = [OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_STENCIL_BITS, 8,
                   OSMESA_PROFILE, OSMESA_CORE_PROFILE, OSMESA_MAJOR, require // 100, OSMESA_MINOR, require // 10 % 10, 0]
        self.ctx = create((ctypes.c_int * len(attribs))(*attribs), None)
        if not self.ctx:
            raise RuntimeError(f"OSMesaCreateContextAttribs gave no {require / 100:.1f} core-profile context ({path})")
        self.buffer = (ctypes.c_ubyte * (OSMESA_SIZE * OSMESA_SIZE * 4))()
        self._make_current = self.lib.OSMesaMakeCurrent
        self._make_current.restype = ctypes.c_ubyte
        self._make_current.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_uint, ctypes.c_int, ctypes.c_int]
        self._proc = self.lib.OSMesaGetProcAddress
        self._proc.restype, self._proc.argtypes = ctypes.c_void_p, [ctypes.c_char_p]
        self.__enter__()

    def load_opengl_function(self, name: str) -> int:
        return self._proc(name.encode()) or 0

    def __enter__(self):
        if not self._make_current(self.ctx, self.buffer, GL_UNSIGNED_BYTE, OSMESA_SIZE, OSMESA_SIZE):
            raise RuntimeError("OSMesaMakeCurrent failed")
        return self

    def __exit__(self, *exc) -> None:
        pass

    def release(self) -> None:
        if self.ctx:
            destroy = self.lib.OSMesaDestroyContext
            destroy.argtypes = [ctypes.c_void_p]
            destroy(self.ctx)
            self.ctx = None


def osmesa_context(library: str | None = None) -> moderngl.Context:
    """A moderngl context on Mesa's OSMesa (core profile, GL_REQUIRE)."""
    loader = OSMesaLoader(GL_REQUIRE, library)
    moderngl.init_context(loader)
    ctx = moderngl.get_context()
    if ctx.version_code < GL_REQUIRE:
        raise RuntimeError(f"OSMesa gave OpenGL {ctx.version_code}, not {GL_REQUIRE}")
    ctx.extra = {"loader": loader}  # keeps the buffer and the context alive with ctx
    return ctx


def is_software(ctx: moderngl.Context) -> bool:
    """True on Mesa's CPU rasterisers, where GL timer queries measure submission only."""
    name = ctx.info["GL_RENDERER"].lower()
    return any(s in name for s in SOFTWARE_RENDERERS)


def create_window(size: tuple[int, int], title: str = "dirlight", vsync: bool = False):
    """Open a glfw window with a current GL 3.3 core context -> (window, moderngl.Context).

    The caller owns the window: glfw.destroy_window(window); glfw.terminate() when done.
    """
    import glfw

    glfw.ERROR_REPORTING = "ignore"  # a failed init is reported below in one line, not as a warning too
    if not glfw.init():
        raise DirlightError("cannot initialise glfw (is there a display? set DISPLAY or use `shot`)")
    glfw.ERROR_REPORTING = "warn"
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.RESIZABLE, True)
    window = glfw.create_window(size[0], size[1], title, None, None)
    if not window:
        glfw.terminate()
        raise DirlightError("cannot open a glfw window with an OpenGL 3.3 core context")
    glfw.make_context_current(window)
    glfw.swap_interval(1 if vsync else 0)
    return window, moderngl.create_context(require=GL_REQUIRE)


def release_framebuffer(fbo: moderngl.Framebuffer) -> None:
    """Release `fbo`, first binding the default framebuffer if `fbo` is the bound one.

    moderngl re-binds the last used framebuffer after creating a new one; if that one was
    released, the re-bind names a deleted object and raises GL_INVALID_OPERATION.
    """
    ctx = fbo.ctx
    if ctx.fbo is fbo:
        ctx.detect_framebuffer(0).use()
    fbo.release()
