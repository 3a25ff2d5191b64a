"""Headless OpenGL context on EGL (Mesa llvmpipe on a CPU machine, the GPU driver's EGL on a GPU one)."""

from __future__ import annotations

import logging

from ..errors import UavlocError

__all__ = ["EGL_PACKAGES", "create_egl_context"]

log = logging.getLogger("uavloc.render")

EGL_PACKAGES = "libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1"


def create_egl_context(device_index: int | None = None, require: int = 330):
    """A standalone moderngl context on EGL (``backend='egl'``, never X11); logs the GL renderer string.

    Raises a one-line ``UavlocError`` naming what to install when moderngl or EGL is missing.
    """
    try:
        import moderngl
    except ImportError:
        raise UavlocError(
            "the renderer needs moderngl: pip install moderngl (it is a uavloc dependency)"
        ) from None
    kwargs = {"backend": "egl", "require": require}
    if device_index is not None:
        kwargs["device_index"] = int(device_index)
    try:
        ctx = moderngl.create_standalone_context(**kwargs)
    except Exception as exc:  # glcontext raises plain Exception for a missing libEGL or no device
        msg = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UavlocError(
            f"cannot open a headless EGL OpenGL {require // 100}.{require % 100 // 10} context ({msg}); install "
            f"the Debian packages {EGL_PACKAGES} (make system-deps) or the GPU driver's EGL library"
        ) from None
    log.info(
        "EGL context: %s | %s | %s", ctx.info["GL_RENDERER"], ctx.info["GL_VERSION"], ctx.info["GL_VENDOR"]
    )
    return ctx
