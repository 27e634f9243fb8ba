"""Where a moderngl context comes from: headless EGL (shot, bench, tests) or a glfw window (walk).

The renderer takes either; nothing else in the viewer knows which it has.
"""

from __future__ import annotations

import moderngl

from baker.errors import DirlightError

GL_REQUIRE = 330  # GLSL 3.30 core: the shaders/ files' #version
SOFTWARE_RENDERERS = ("llvmpipe", "softpipe", "swrast", "lavapipe")

_headless: moderngl.Context | None = None


def headless_context() -> moderngl.Context:
    """The process's one standalone EGL context (made on first use, then shared).

    One per process because EGL contexts are costly to create and some drivers leak them.
    """
    global _headless
    if _headless is None:
        try:
            _headless = moderngl.create_context(standalone=True, backend="egl", require=GL_REQUIRE)
        except Exception as e:  # glcontext raises plain Exception when EGL or the driver is missing
            raise DirlightError(f"cannot create a headless OpenGL {GL_REQUIRE / 100:.1f} context via EGL "
                                f"({e})") from None
    return _headless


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
