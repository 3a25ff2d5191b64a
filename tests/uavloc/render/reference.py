"""An independent reference rasteriser in numpy for the renderer tests (slow, small images only).

Per triangle: project the vertices with the camera's K (no distortion), evaluate the edge
functions at the pixel centres (u, v integers), keep the centres inside, interpolate 1/z
affinely in screen space (perspective-correct), and keep the nearest surface per pixel (z-buffer).
Attributes (uv) use perspective-correct barycentrics. Textures are sampled bilinearly with OpenGL's
texel-centre rule (texel i at s = (i + 0.5) / w) and clamp-to-edge.
"""

from __future__ import annotations

import numpy as np

from uavloc.geometry import PinholeCamera


def reference_render(
    camera: PinholeCamera, T_cw: np.ndarray, tris: np.ndarray, near: float = 1e-3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """World triangles ``[F, 3, 3]`` -> (depth ``[H, W]`` 0 = none, face ``[H, W]`` -1 = none, bary ``[H, W, 3]``)."""
    W, H = camera.width, camera.height
    depth = np.zeros((H, W))
    face = np.full((H, W), -1)
    bary = np.zeros((H, W, 3))
    pc = tris @ T_cw[:3, :3].T + T_cw[:3, 3]
    uu, vv = np.meshgrid(np.arange(W, dtype=np.float64), np.arange(H, dtype=np.float64))
    for f in range(len(tris)):
        z = pc[f, :, 2]
        if np.any(z <= near):
            continue
        u = camera.fx * pc[f, :, 0] / z + camera.cx
        v = camera.fy * pc[f, :, 1] / z + camera.cy
        area = (u[1] - u[0]) * (v[2] - v[0]) - (u[2] - u[0]) * (v[1] - v[0])
        if abs(area) < 1e-12:
            continue
        l1 = ((uu - u[0]) * (v[2] - v[0]) - (u[2] - u[0]) * (vv - v[0])) / area
        l2 = ((u[1] - u[0]) * (vv - v[0]) - (uu - u[0]) * (v[1] - v[0])) / area
        l0 = 1.0 - l1 - l2
        inside = (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        invz = l0 / z[0] + l1 / z[1] + l2 / z[2]
        zz = np.where(inside, 1.0 / np.where(inside, invz, 1.0), np.inf)
        closer = inside & ((face < 0) | (zz < depth))
        depth[closer] = zz[closer]
        face[closer] = f
        b = np.stack([l0 / z[0], l1 / z[1], l2 / z[2]], axis=-1) / np.where(inside, invz, 1.0)[..., None]
        bary[closer] = b[closer]
    return depth, face, bary


def sample_bilinear(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """OpenGL-style bilinear sample of ``texture [h, w, 3]`` at ``uv [..., 2]`` (v = 0 at row 0), clamp to edge."""
    h, w = texture.shape[:2]
    x = np.clip(uv[..., 0] * w - 0.5, 0, w - 1)
    y = np.clip(uv[..., 1] * h - 0.5, 0, h - 1)
    x0, y0 = np.minimum(np.floor(x).astype(int), w - 2), np.minimum(np.floor(y).astype(int), h - 2)
    fx, fy = (x - x0)[..., None], (y - y0)[..., None]
    t = texture.astype(np.float64)
    return (
        t[y0, x0] * (1 - fx) * (1 - fy)
        + t[y0, x0 + 1] * fx * (1 - fy)
        + t[y0 + 1, x0] * (1 - fx) * fy
        + t[y0 + 1, x0 + 1] * fx * fy
    )


def interior(face: np.ndarray, margin: int = 1) -> np.ndarray:
    """Pixels whose ``(2 margin + 1)^2`` neighbourhood shows one face (away from every visible edge)."""
    H, W = face.shape
    ok = face >= 0
    pad = np.pad(face, margin, constant_values=-2)
    for dy in range(-margin, margin + 1):
        for dx in range(-margin, margin + 1):
            ok &= pad[margin + dy : margin + dy + H, margin + dx : margin + dx + W] == face
    return ok


def look_at(centre, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """OpenCV ``T_cw`` of a camera at ``centre`` looking at ``target`` (image y points away from ``up``)."""
    c, t = np.asarray(centre, dtype=np.float64), np.asarray(target, dtype=np.float64)
    z = (t - c) / np.linalg.norm(t - c)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_cw = np.stack([x, y, z])
    T = np.eye(4)
    T[:3, :3] = R_cw
    T[:3, 3] = -R_cw @ c
    return T
