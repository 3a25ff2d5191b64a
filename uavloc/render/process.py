"""A renderer in its own process: ``RenderProcess(load_scene, args).render(camera, T_cw)``.

Why a process: moderngl holds Python's GIL inside its draw calls and read-backs, and on a CPU
(llvmpipe) a map render is tens of milliseconds of vertex work in that call. A render *thread*
therefore stalls every other Python thread of the tracker (query features, the solve) for as long
as it renders (measured: feature extraction 53 -> 122 ms beside a render thread,
benchmarks/localize_speed.py). A child process has its own GIL and EGL context; a request is a pose
(bytes), a reply two arrays through a pipe (about 1 ms at 512x512).
"""

from __future__ import annotations

import importlib
import multiprocessing as mp
from collections.abc import Callable
from typing import Any

import numpy as np

from ..errors import InputError, UavlocError
from .renderer import RenderOutput

SceneLoader = str  # "module:function" returning a Scene (importable in a fresh interpreter)


def geomap_scene(folder: str):
    """Scene loader for a saved GeoMap folder: ``RenderProcess("uavloc.render.process:geomap_scene", (folder,))``."""
    from ..map import GeoMap
    from .scene import Scene

    return Scene.from_geomap(GeoMap.load(folder))


def _resolve(loader: SceneLoader) -> Callable[..., Any]:
    module, _, name = loader.partition(":")
    return getattr(importlib.import_module(module), name)


def _serve(conn, loader: SceneLoader, args: tuple, renderer_kwargs: dict) -> None:
    """Child: build the scene and a renderer, then answer render requests until told to stop."""
    try:
        from .renderer import Renderer

        scene = _resolve(loader)(*args)
        renderer = Renderer(64, 64, **renderer_kwargs)
        conn.send(("ready", renderer.gl_renderer))
    except BaseException as exc:  # reported to the parent as one line
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    while True:
        try:
            request = conn.recv()
        except EOFError:  # the parent went away
            break
        if request is None:
            break
        camera, T_cw, kwargs = request
        try:
            out = renderer.render(scene, camera, T_cw, **kwargs)
            conn.send(("ok", out.rgb, out.depth, out.ids))
        except UavlocError as exc:
            conn.send(("uavloc", str(exc)))
        except Exception as exc:
            conn.send(("error", f"{type(exc).__name__}: {exc}"))
    renderer.close()


class RenderProcess:
    """Render ``scene = loader(*args)`` in a spawned child; ``render`` blocks only its calling thread.

    ``loader`` is ``"module:function"`` so the child can rebuild the scene itself (scenes hold large
    arrays; sending a path is cheaper than pickling a map). Errors the renderer raises for bad input
    come back as :class:`UavlocError` with the same message; a dead child is reported, never awaited.
    """

    def __init__(
        self, loader: SceneLoader, args: tuple = (), startup_timeout_s: float = 300.0, **renderer_kwargs
    ):
        ctx = mp.get_context("spawn")  # never fork a process that may already hold a GL context
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(
            target=_serve,
            args=(child, loader, tuple(args), renderer_kwargs),
            name="uavloc-render",
            daemon=True,
        )
        self._process.start()
        child.close()
        self._closed = False
        if not self._conn.poll(startup_timeout_s):
            self.close()
            raise UavlocError(f"the render process did not start within {startup_timeout_s:g} s")
        reply = self._recv()
        if reply[0] != "ready":
            self.close()
            raise UavlocError(f"the render process could not load the scene: {reply[1]}")
        self.gl_renderer = reply[1]

    def _recv(self) -> tuple:
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            code = self._process.exitcode
            raise UavlocError(f"the render process died (exit code {code}); see its log above") from None

    def render(self, camera: Any, T_cw: np.ndarray, **kwargs: Any) -> RenderOutput:
        """What :meth:`Renderer.render` returns for ``camera, T_cw`` (same keywords, scene fixed)."""
        if self._closed:
            raise InputError("this RenderProcess is closed; create a new one")
        try:
            self._conn.send((camera, np.asarray(T_cw, dtype=np.float64), kwargs))
        except (BrokenPipeError, OSError):
            raise UavlocError(f"the render process died (exit code {self._process.exitcode})") from None
        reply = self._recv()
        if reply[0] == "ok":
            return RenderOutput(reply[1], reply[2], reply[3])
        if reply[0] == "uavloc":
            raise UavlocError(reply[1])
        raise UavlocError(f"the render process failed: {reply[1]}")

    def close(self) -> None:
        """Stop the child (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        self._conn.close()

    def __enter__(self) -> RenderProcess:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        try:
            self.close()
        except Exception:
            pass
