"""OpenGL context creation (headless through EGL) with a user-facing error when there is none."""

from __future__ import annotations

import moderngl

from lumifolia.errors import LumifoliaError

MIN_GL_VERSION = 330

NO_CONTEXT_HELP = (
    "could not create an OpenGL {need} context ({reason}). lumifolia renders headless "
    "through EGL with Mesa; on Debian/Ubuntu install the system packages: "
    "sudo apt-get install libegl1 libgl1 libgl1-mesa-dri"
)

_shared: moderngl.Context | None = None


def create_context(backend: str = "egl") -> moderngl.Context:
    """A new standalone OpenGL ≥ 3.3 core context (EGL: no window or display needed)."""
    need = f"{MIN_GL_VERSION // 100}.{MIN_GL_VERSION // 10 % 10}+"
    try:
        ctx = moderngl.create_context(standalone=True, backend=backend, require=MIN_GL_VERSION)
    except Exception as exc:  # moderngl raises plain Exceptions for missing libraries
        raise LumifoliaError(
            NO_CONTEXT_HELP.format(need=need, reason=str(exc).strip() or type(exc).__name__)
        ) from exc
    return ctx


def shared_context() -> moderngl.Context:
    """One lazily created context per process, reused by render_scene and the CLI."""
    global _shared
    if _shared is None:
        _shared = create_context()
    return _shared


def check_gl_error(ctx: moderngl.Context, where: str) -> None:
    """Raise if the GL error flag is set (glGetError), naming the step that caused it."""
    err = ctx.error
    if err != "GL_NO_ERROR":
        raise RuntimeError(f"OpenGL error {err} after {where}")


_parking: dict[int, moderngl.Framebuffer] = {}


def park(ctx: moderngl.Context) -> None:
    """Bind a persistent 1×1 framebuffer (standalone contexts have no default one).

    moderngl re-binds "the current framebuffer" after creating new ones; if that one was
    released, GL reports INVALID_OPERATION. Parking before releasing a bound framebuffer
    avoids that.
    """
    fbo = _parking.get(id(ctx))
    if fbo is None:
        fbo = ctx.framebuffer(color_attachments=[ctx.renderbuffer((1, 1))])
        _parking[id(ctx)] = fbo
    fbo.use()
