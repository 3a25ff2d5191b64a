"""Headless OpenGL context on EGL (Mesa llvmpipe on a CPU machine, the GPU driver's EGL on a GPU one)."""

from __future__ import annotations

import importlib
import importlib.util
import logging
import os
import sys

from ..errors import UavlocError

__all__ = ["EGL_PACKAGES", "create_egl_context"]

log = logging.getLogger("uavloc.render")

EGL_PACKAGES = "libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgbm1"

# Libraries that bundle their own LLVM and segfault when imported after Mesa's llvmpipe has loaded
# its libLLVM into the process (seen with triton 3.8 vs Mesa 22.3 / LLVM 15: `import triton` after the
# first EGL context crashes; the other order works). torch imports triton lazily (torch.compile, some
# torch.onnx paths), so a process that renders and then trains or exports would crash. Importing them
# first, when installed, avoids it; set UAVLOC_NO_LLVM_PRELOAD=1 to skip.
_LLVM_USERS = ("triton",)


def _preload_llvm_users() -> None:
    if os.environ.get("UAVLOC_NO_LLVM_PRELOAD"):
        return
    for name in _LLVM_USERS:
        if name in sys.modules or importlib.util.find_spec(name) is None:
            continue
        try:
            importlib.import_module(name)
        except Exception as exc:  # a broken optional install must not stop rendering
            log.debug("preloading %s failed: %s", name, exc)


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
    _preload_llvm_users()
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
