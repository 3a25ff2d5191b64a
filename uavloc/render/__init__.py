"""Headless rasteriser of maps (moderngl on EGL): RGB + metric depth (+ instance ids) at OpenCV poses.

- :class:`Scene`: terrain tiles of a GeoMap + meshes (static or dynamic), CPU arrays.
- :class:`Renderer`: ``load_scene`` uploads once, ``render(scene, camera, T_cw, ...)`` returns a
  :class:`RenderOutput` (``rgb`` uint8, ``depth`` float32 camera z in metres, ``ids`` int32).
- :func:`gl_projection`: the exact OpenCV-pinhole-to-clip matrix (pixel centres at integers).
"""

from .context import EGL_PACKAGES, create_egl_context
from .distortion import DistortionRemap
from .projection import gl_projection, model_view
from .renderer import Renderer, RenderOutput, SceneHandle
from .scene import Drawable, Scene

__all__ = [
    "Renderer", "RenderOutput", "SceneHandle", "Scene", "Drawable", "gl_projection", "model_view",
    "DistortionRemap", "create_egl_context", "EGL_PACKAGES",
]  # fmt: skip
