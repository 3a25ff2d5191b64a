"""``Renderer``: RGB + metric depth (+ instance ids) of a Scene at an OpenCV camera pose, with moderngl.

One headless EGL context per renderer. ``load_scene`` uploads a scene once (a vertex/index buffer
per terrain tile or mesh, one texture per image, mipmapped, anisotropic where the driver has it);
``render`` culls static drawables against the view frustum on the CPU, composes each drawable's
model-view in float64 around its origin (so float32 sees camera-relative metres only), draws, and
reads back: ``rgb`` uint8, ``depth`` float32 camera-space z in metres written by the fragment shader
into an R32F target (0 = nothing drawn; the 24-bit depth buffer only resolves visibility), and
``ids`` int32 (``instance_id``, -1 = nothing drawn). No multisampling, no blending: the output is a
deterministic function of the inputs (bit-identical across runs on one driver). Every call makes
the renderer's own context current, so several renderers can share a thread; a GL context does not
survive ``fork``: create one renderer per process (e.g. lazily in each data-loader worker).
Optional terrain levels of detail (``lod_error_px``) trade a bounded sub-pixel geometric error for
far fewer triangles on large or distant terrain (see ``uavloc.map.tiles``).
"""

from __future__ import annotations

import logging
import math
import weakref
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from ..geometry import PinholeCamera
from ..map.frustum import box_distance, boxes_in_frustum, frustum_planes
from .context import create_egl_context
from .distortion import DistortionRemap
from .projection import gl_projection, model_view
from .scene import Scene
from .shaders import FRAGMENT_COLOURED, FRAGMENT_TEXTURED, VERTEX_COLOURED, VERTEX_TEXTURED

__all__ = ["RenderOutput", "Renderer", "SceneHandle"]

log = logging.getLogger("uavloc.render")

_BOX_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.float64)


@dataclass(eq=False)
class RenderOutput:
    """``rgb`` uint8 [H, W, 3]; ``depth`` float32 [H, W] camera z (m, 0 = none); ``ids`` int32 [H, W] or None."""

    rgb: np.ndarray
    depth: np.ndarray
    ids: np.ndarray | None = None


@dataclass(eq=False)
class _Gpu:
    vao: Any
    buffers: list
    textured: bool
    texture: int
    drawable: Any


@dataclass(eq=False)
class SceneHandle:
    """GPU copy of a Scene (returned by :meth:`Renderer.load_scene`)."""

    scene: Scene
    items: list[_Gpu] = field(default_factory=list)
    textures: list = field(default_factory=list)
    static: np.ndarray = field(default_factory=lambda: np.zeros(0, np.intp))
    static_lo: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    static_hi: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    lod_err: np.ndarray = field(default_factory=lambda: np.zeros((0, 1)))  # [static, levels], inf-padded
    bounds: tuple[np.ndarray, np.ndarray] | None = None
    released: bool = False


@dataclass(eq=False)
class _Targets:
    fbo: Any  # rgb + depth (+ depth buffer)
    fbo_ids: Any  # rgb + depth + ids
    fbo_rgb: Any  # rgb only, for a background clear
    objects: list


def _check_pose(T: Any, name: str) -> np.ndarray:
    try:
        T = np.asarray(T, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a 4x4 numeric rigid transform, got {type(T).__name__}") from None
    if T.shape != (4, 4):
        raise InputError(f"{name} must be a 4x4 rigid transform, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise InputError(f"{name} holds NaN or inf; pass a finite 4x4 pose")
    R = T[:3, :3]
    if (
        not np.allclose(T[3], [0, 0, 0, 1])
        or not np.allclose(R.T @ R, np.eye(3), atol=1e-6)
        or np.linalg.det(R) <= 0
    ):
        raise InputError(
            f"{name} must be rigid (orthonormal R with det +1, last row [0, 0, 0, 1]); re-orthonormalise it"
        )
    return T


SOFTWARE_RASTERISERS = ("llvmpipe", "softpipe", "swrast")


def default_anisotropy(gl_renderer: str) -> float:
    """8 on a GPU driver, 1 (off) on Mesa's software rasterisers.

    Why off there: llvmpipe's anisotropic texture filter (Mesa 22.3.6 on this project's machines) spends
    minutes on some views (one 32k-triangle terrain tile of a SynthCity-like map, seen straight down from
    500 m): 129-143 s with anisotropy 2 or 8 and 51 ms with 1, where a neighbouring view takes 51-55 ms
    either way (benchmarks/render_anisotropy_stall.py on the 2-core Xeon). A tracker waiting for that reference gives up (``FlightConfig.render_timeout_s``) and the
    flight stops. Off costs a little sharpness at grazing angles, which near-nadir aerial views rarely have.
    """
    name = gl_renderer.lower()
    return 1.0 if any(s in name for s in SOFTWARE_RASTERISERS) else 8.0


class Renderer:
    """Headless renderer; ``width, height`` size the first framebuffer (other camera sizes get their own).

    ``anisotropy`` caps anisotropic filtering (clamped to the driver's maximum; 1 disables it; None:
    8 on a GPU driver, 1 on Mesa's software rasterisers, see :func:`default_anisotropy`),
    ``background`` is the RGB of pixels where nothing was drawn. ``lod_error_px > 0`` turns on terrain
    levels of detail: each visible tile is drawn at the coarsest level whose height error, seen from
    its nearest point, projects to at most that many pixels (skirts hide the cracks between levels);
    0 (the default) draws every DSM cell, so depth is exactly the full-resolution surface.
    """

    def __init__(
        self,
        width: int = 512,
        height: int = 512,
        backend: str = "egl",
        *,
        anisotropy: float | None = None,
        background: tuple[int, int, int] = (0, 0, 0),
        device_index: int | None = None,
        lod_error_px: float = 0.0,
    ) -> None:
        if backend != "egl":
            raise InputError(f"backend must be 'egl' (headless, no display server), got {backend!r}")
        import moderngl

        self._mgl = moderngl
        self.ctx = create_egl_context(device_index)
        info = self.ctx.info
        self.gl_renderer = f"{info['GL_RENDERER']} ({info['GL_VERSION']})"
        self.max_texture_size = int(info["GL_MAX_TEXTURE_SIZE"])
        if anisotropy is None:
            anisotropy = default_anisotropy(info["GL_RENDERER"])
        self.anisotropy = float(max(1.0, min(float(anisotropy), float(self.ctx.max_anisotropy or 1.0))))
        bg = np.asarray(background, dtype=np.float64)
        if bg.shape != (3,) or not np.all((bg >= 0) & (bg <= 255)):
            raise InputError(f"background must be 3 ints in 0..255, got {background!r}")
        self.background = tuple(int(v) for v in bg)
        if not (math.isfinite(float(lod_error_px)) and float(lod_error_px) >= 0):
            raise InputError(f"lod_error_px must be >= 0 pixels (0 = full resolution), got {lod_error_px!r}")
        self.lod_error_px = float(lod_error_px)
        self._prog_tex = self.ctx.program(vertex_shader=VERTEX_TEXTURED, fragment_shader=FRAGMENT_TEXTURED)
        self._prog_col = self.ctx.program(vertex_shader=VERTEX_COLOURED, fragment_shader=FRAGMENT_COLOURED)
        self._prog_tex["u_tex"].value = 0
        self._targets: dict[tuple[int, int], _Targets] = {}
        self._handles: weakref.WeakKeyDictionary[Scene, SceneHandle] = weakref.WeakKeyDictionary()
        self._remaps: dict[PinholeCamera, DistortionRemap] = {}
        self._closed = False
        self._targets_for(int(width), int(height))

    # ------------------------------------------------------------------ lifecycle
    def close(self) -> None:
        """Release every GL object and the context (idempotent)."""
        if self._closed:
            return
        with self.ctx:
            for handle in list(self._handles.values()):
                self.release_scene(handle)
            for t in self._targets.values():
                for obj in t.objects:
                    obj.release()
            self._targets.clear()
            self._prog_tex.release()
            self._prog_col.release()
        self.ctx.release()
        self._closed = True

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise InputError("this Renderer is closed; create a new one")

    # ------------------------------------------------------------------ targets
    def _targets_for(self, w: int, h: int) -> _Targets:
        t = self._targets.get((w, h))
        if t is None:
            ctx = self.ctx
            rgb = ctx.renderbuffer((w, h), 4)
            z = ctx.renderbuffer((w, h), 1, dtype="f4")
            ids = ctx.renderbuffer((w, h), 1, dtype="f4")
            zbuf = ctx.depth_renderbuffer((w, h))
            fbo = ctx.framebuffer([rgb, z], zbuf)
            fbo_ids = ctx.framebuffer([rgb, z, ids], zbuf)
            fbo_rgb = ctx.framebuffer([rgb])
            t = _Targets(fbo, fbo_ids, fbo_rgb, [fbo, fbo_ids, fbo_rgb, rgb, z, ids, zbuf])
            self._targets[(w, h)] = t
        return t

    # ------------------------------------------------------------------ scenes
    def _texture(self, image: np.ndarray, repeat: bool):
        img = image
        m = self.max_texture_size
        if max(img.shape[:2]) > m:
            s = m / max(img.shape[:2])
            size = (max(1, int(img.shape[1] * s)), max(1, int(img.shape[0] * s)))
            log.warning(
                "texture %sx%s exceeds GL_MAX_TEXTURE_SIZE %s; downsampled to %s", *img.shape[1::-1], m, size
            )
            img = cv2.resize(img, size, interpolation=cv2.INTER_AREA)
        rgba = np.empty(img.shape[:2] + (4,), np.uint8)
        rgba[..., :3] = img
        rgba[..., 3] = 255
        tex = self.ctx.texture((img.shape[1], img.shape[0]), 4, rgba.tobytes(), alignment=1)
        tex.build_mipmaps()
        tex.filter = (self._mgl.LINEAR_MIPMAP_LINEAR, self._mgl.LINEAR)
        tex.anisotropy = self.anisotropy
        tex.repeat_x = tex.repeat_y = repeat
        return tex

    def load_scene(self, scene: Scene) -> SceneHandle:
        """Upload ``scene`` (once; drawables added later are uploaded on the next call or render)."""
        self._check_open()
        with self.ctx:  # make this renderer's context current (several renderers may share a thread)
            return self._load_scene(scene)

    def _load_scene(self, scene: Scene) -> SceneHandle:
        if isinstance(scene, SceneHandle):
            scene = scene.scene
        if not isinstance(scene, Scene):
            raise InputError(f"load_scene needs a uavloc.render.Scene, got {type(scene).__name__}")
        handle = self._handles.get(scene)
        if handle is None:
            handle = SceneHandle(scene)
            self._handles[scene] = handle
        if len(handle.items) == len(scene.drawables):
            return handle
        repeat_of = {}
        for d in scene.drawables[len(handle.items) :]:
            if d.texture >= 0:
                repeat_of[d.texture] = repeat_of.get(d.texture, False) or d.repeat
        for i in range(len(handle.textures), len(scene.textures)):
            handle.textures.append(self._texture(scene.textures[i], repeat_of.get(i, False)))
        ctx = self.ctx
        for d in scene.drawables[len(handle.items) :]:
            ibo = ctx.buffer(np.ascontiguousarray(d.indices, dtype=np.uint32).tobytes())
            if d.uv is not None:
                data = np.concatenate([d.positions, d.uv], axis=1).astype(np.float32)
                vbo = ctx.buffer(data.tobytes())
                vao = ctx.vertex_array(self._prog_tex, [(vbo, "3f 2f", "in_pos", "in_uv")], ibo, 4)
            else:
                data = np.concatenate([d.positions, d.colors], axis=1).astype(np.float32)
                vbo = ctx.buffer(data.tobytes())
                vao = ctx.vertex_array(self._prog_col, [(vbo, "3f 3f", "in_pos", "in_color")], ibo, 4)
            handle.items.append(_Gpu(vao, [vbo, ibo], d.uv is not None, d.texture, d))
        static = [i for i, g in enumerate(handle.items) if not g.drawable.dynamic]
        handle.static = np.array(static, dtype=np.intp)
        handle.static_lo = np.array([handle.items[i].drawable.lo for i in static]).reshape(-1, 3)
        handle.static_hi = np.array([handle.items[i].drawable.hi for i in static]).reshape(-1, 3)
        n_lev = max([len(handle.items[i].drawable.lods or ()) for i in static] + [1])
        handle.lod_err = np.full((len(static), n_lev), np.inf)
        handle.lod_err[:, 0] = 0.0
        for row, i in enumerate(static):
            for k, lod in enumerate(handle.items[i].drawable.lods or ()):
                handle.lod_err[row, k] = lod[3]
        handle.bounds = scene.bounds() if static else None
        return handle

    def release_scene(self, handle: SceneHandle | Scene) -> None:
        """Free the GPU copy of a scene (it is re-uploaded if rendered again)."""
        if isinstance(handle, Scene):
            handle = self._handles.get(handle)
            if handle is None:
                return
        if handle.released or self._closed:
            return
        with self.ctx:
            for g in handle.items:
                g.vao.release()
                for b in g.buffers:
                    b.release()
            for t in handle.textures:
                t.release()
        handle.released = True
        self._handles.pop(handle.scene, None)

    # ------------------------------------------------------------------ render
    def render(
        self,
        scene: Scene | SceneHandle,
        camera: PinholeCamera,
        T_cw: np.ndarray,
        object_poses: dict[int, np.ndarray] | None = None,
        near: float = 1.0,
        far: float = 20000.0,
        ids: bool = False,
        distortion: str = "remap",
    ) -> RenderOutput:
        """Render ``scene`` seen by ``camera`` at ``T_cw`` (world ENU -> OpenCV camera).

        ``object_poses[instance_id] = T_world_object`` places dynamic meshes (a dynamic mesh whose id is
        missing is not drawn). ``distortion``: for a camera with distortion, ``'remap'`` renders an ideal
        pinhole image and remaps it (``distortion.py``), ``'ignore'`` renders with K alone, ``'error'`` refuses.
        """
        self._check_open()
        with self.ctx:  # make this renderer's context current (several renderers may share a thread)
            return self._render(scene, camera, T_cw, object_poses, near, far, ids, distortion)

    def _render(self, scene, camera, T_cw, object_poses, near, far, ids, distortion) -> RenderOutput:
        if not isinstance(camera, PinholeCamera):
            raise InputError(f"camera must be a uavloc.geometry.PinholeCamera, got {type(camera).__name__}")
        T_cw = _check_pose(T_cw, "T_cw")
        near, far = float(near), float(far)
        if not (math.isfinite(near) and math.isfinite(far) and 0 < near < far):
            raise InputError(
                f"near and far must be finite with 0 < near < far (metres), got near={near}, far={far}"
            )
        if distortion not in ("remap", "ignore", "error"):
            raise InputError(f"distortion must be 'remap', 'ignore' or 'error', got {distortion!r}")
        handle = scene if isinstance(scene, SceneHandle) and scene.released is False else None
        handle = self._load_scene(scene if handle is None else handle.scene)
        self._check_inside(handle, T_cw, far)
        poses = {}
        for k, T in (object_poses or {}).items():
            poses[int(k)] = _check_pose(T, f"object_poses[{k}]")
        if camera.has_distortion and distortion == "error":
            raise InputError(f"camera has distortion {camera.dist}; pass distortion='remap' or 'ignore'")
        if camera.has_distortion and distortion == "remap":
            remap = self._remaps.get(camera)
            if remap is None:
                remap = self._remaps[camera] = DistortionRemap.for_camera(camera)
            out = self._draw(handle, remap.ideal, T_cw, poses, near, far, ids)
            rgb, depth, id_img = remap.apply(out.rgb, out.depth, out.ids)
            return RenderOutput(rgb, depth, id_img)
        return self._draw(handle, camera, T_cw, poses, near, far, ids)

    def _check_inside(self, handle: SceneHandle, T_cw: np.ndarray, far: float) -> None:
        if handle.bounds is None:
            return
        lo, hi = handle.bounds
        c = -T_cw[:3, :3].T @ T_cw[:3, 3]
        gap = np.maximum(np.maximum(lo - c, c - hi), 0.0)
        dist = float(np.hypot(gap[0], gap[1]))
        if dist > far:
            raise InputError(
                f"T_cw puts the camera at ENU ({c[0]:.1f}, {c[1]:.1f}, {c[2]:.1f}) m, {dist / 1000:.1f} km outside the "
                f"map (x {lo[0]:.0f}..{hi[0]:.0f}, y {lo[1]:.0f}..{hi[1]:.0f}) and beyond far={far:g} m; is the pose in "
                "this map's ENU frame (metres, world-to-camera)?"
            )

    def _draw(self, handle, camera, T_cw, poses, near, far, want_ids) -> RenderOutput:
        W, H = camera.width, camera.height
        tg = self._targets_for(W, H)
        fbo = tg.fbo_ids if want_ids else tg.fbo
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
        if any(self.background):
            r, g, b = (v / 255.0 for v in self.background)
            tg.fbo_rgb.use()
            tg.fbo_rgb.clear(r, g, b, 1.0)
            fbo.use()
        ctx = self.ctx
        ctx.enable(self._mgl.DEPTH_TEST)
        ctx.disable(self._mgl.CULL_FACE | self._mgl.BLEND)
        P = gl_projection(camera, near, far)
        planes = frustum_planes(camera, T_cw, near, far)
        centre = -T_cw[:3, :3].T @ T_cw[:3, 3]
        draw, skirts = [], False
        if len(handle.static):
            vis = np.flatnonzero(boxes_in_frustum(handle.static_lo, handle.static_hi, planes))
            dist = np.maximum(box_distance(handle.static_lo[vis], handle.static_hi[vis], centre), near)
            level = np.zeros(len(vis), np.intp)
            if self.lod_error_px > 0:
                allowed = self.lod_error_px * dist / max(camera.fx, camera.fy)
                level = np.cumprod(handle.lod_err[vis] <= allowed[:, None], axis=1).sum(axis=1) - 1
                skirts = bool(level.max(initial=0) > 0)
            # front to back, so the depth test can reject hidden fragments early
            order = np.argsort(dist, kind="stable")
            draw = [(handle.items[handle.static[vis[k]]], None, int(level[k])) for k in order]
        for g in handle.items:
            d = g.drawable
            if d.dynamic and d.instance_id in poses:
                T_wo = poses[d.instance_id]
                corners = d.lo + _BOX_CORNERS * (d.hi - d.lo)
                cw = corners @ T_wo[:3, :3].T + T_wo[:3, 3]
                if boxes_in_frustum(cw.min(0), cw.max(0), planes)[0]:
                    draw.append((g, T_wo, 0))
        bound_tex = None
        for g, T_wo, lev in draw:
            d = g.drawable
            MV = model_view(T_cw, d.origin, T_wo)
            prog = self._prog_tex if g.textured else self._prog_col
            prog["u_mvp"].write((P @ MV).T.astype(np.float32).tobytes())
            zrow = prog.get("u_zrow", None)
            if zrow is not None:
                zrow.write(MV[2].astype(np.float32).tobytes())
            prog["u_id"].value = float(d.instance_id + 1)
            if g.textured and bound_tex != g.texture:
                handle.textures[g.texture].use(0)
                bound_tex = g.texture
            if d.lods:
                first, n_surface, n_skirt, _ = d.lods[lev]
                g.vao.render(
                    self._mgl.TRIANGLES, vertices=n_surface + (n_skirt if skirts else 0), first=first
                )
            else:
                g.vao.render(self._mgl.TRIANGLES)
        rgb = np.empty((H, W, 3), np.uint8)
        fbo.read_into(rgb, components=3, attachment=0, alignment=1)
        depth = np.empty((H, W), np.float32)
        fbo.read_into(depth, components=1, attachment=1, alignment=1, dtype="f4")
        id_img = None
        if want_ids:
            f = np.empty((H, W), np.float32)
            fbo.read_into(f, components=1, attachment=2, alignment=1, dtype="f4")
            id_img = f.astype(np.int32) - 1
        return RenderOutput(rgb, depth, id_img)
