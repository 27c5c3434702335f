"""The one place that creates OpenGL contexts: headless, standalone, on EGL.

EGL needs no display server: on a machine without a GPU, Mesa's llvmpipe renders (OpenGL 4.5
core); with a GPU driver the same call uses the GPU. The Debian packages involved are
``libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri`` (``make setup-system`` installs them).

A standalone context has no window: render into framebuffers of one's own. moderngl rebinds the
framebuffer in use (``ctx.fbo``) after creating another, so releasing the one in use and then
making a new one fails with GL_INVALID_OPERATION: call :func:`unbind_framebuffer` before
releasing it.
"""

from __future__ import annotations

import functools
from typing import TYPE_CHECKING, Any

from ..errors import BtfquiltError

if TYPE_CHECKING:
    import moderngl

__all__ = [
    "check_gl_error",
    "create_context",
    "gl_info",
    "shared_context",
    "unbind_framebuffer",
]

_INSTALL_HINT = (
    "install EGL and Mesa (apt-get install libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri, "
    "or `make setup-system`) or a GPU driver with EGL support"
)


def create_context(require: int = 330) -> moderngl.Context:
    """A new standalone OpenGL context on EGL, of at least version ``require`` (330 = 3.3 core).

    The caller owns it (``ctx.release()`` when done); each call makes a new one.

    Raises
    ------
    BtfquiltError
        (field 'OpenGL') when no context can be had, with the underlying error and what to
        install.
    """
    try:
        import moderngl
    except ImportError as e:  # pragma: no cover - a dependency of the package
        raise BtfquiltError(
            f"the moderngl package is missing ({e}); reinstall btfquilt", field="OpenGL"
        ) from e
    try:
        settings: dict[str, Any] = {"backend": "egl"}
        ctx = moderngl.create_context(standalone=True, require=require, **settings)
    except Exception as e:  # moderngl/glcontext raise plain Exceptions for every failure
        major, minor = divmod(require, 100)
        raise BtfquiltError(
            f"cannot create a headless OpenGL {major}.{minor // 10} context on EGL ({e}); "
            + _INSTALL_HINT,
            field="OpenGL",
        ) from e
    if ctx.version_code < require:  # pragma: no cover - moderngl checks this itself
        version = ctx.version_code
        ctx.release()
        raise BtfquiltError(
            f"OpenGL {version // 100}.{version % 100 // 10} found, {require} needed; "
            + _INSTALL_HINT,
            field="OpenGL",
        )
    return ctx


@functools.lru_cache(maxsize=4)
def shared_context(require: int = 330) -> moderngl.Context:
    """One context per ``require``, made on first use and kept (for tests and the CLI).

    Do not release it; objects made in it should be released by whoever made them.
    """
    return create_context(require)


def gl_info(ctx: moderngl.Context) -> dict[str, Any]:
    """What the context runs on and its limits.

    Returns
    -------
    dict
        ``vendor``, ``renderer``, ``version`` (strings), ``version_code`` (e.g. 450),
        ``max_texture_size``, ``max_array_layers`` (of a texture array),
        ``max_uniform_block_size`` (bytes), ``max_samples``.
    """
    info = ctx.info
    return {
        "vendor": str(info["GL_VENDOR"]),
        "renderer": str(info["GL_RENDERER"]),
        "version": str(info["GL_VERSION"]),
        "version_code": int(ctx.version_code),
        "max_texture_size": int(info["GL_MAX_TEXTURE_SIZE"]),
        "max_array_layers": int(info["GL_MAX_ARRAY_TEXTURE_LAYERS"]),
        "max_uniform_block_size": int(info["GL_MAX_UNIFORM_BLOCK_SIZE"]),
        "max_samples": int(ctx.max_samples),
    }


def check_gl_error(ctx: moderngl.Context, where: str) -> None:
    """Raise if the context has recorded an OpenGL error; clears the error flags.

    Parameters
    ----------
    ctx : moderngl.Context
    where : str
        What was being done, named in the message.

    Raises
    ------
    BtfquiltError
        (field 'OpenGL') naming the error(s), e.g. ``GL_INVALID_OPERATION``.
    """
    errors: list[str] = []
    for _ in range(16):  # glGetError reports one flag a call; a context has a few at most
        err = ctx.error
        if err == "GL_NO_ERROR":
            break
        errors.append(err)
    if errors:
        raise BtfquiltError(f"{where}: {', '.join(errors)}", field="OpenGL")


def unbind_framebuffer(ctx: moderngl.Context) -> None:
    """Bind framebuffer 0, so that the framebuffer in use can be released safely."""
    ctx.detect_framebuffer(0).use()
