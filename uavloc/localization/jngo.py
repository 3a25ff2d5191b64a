"""JNGO in vectorised numpy for the runtime: the same algorithm as ``models/lm.py`` (a test holds the two
to 1e-9 in float64), without torch.

Multi-hypothesis Levenberg-Marquardt on the feature-metric cost: project the anchors with every
hypothesis, bilinearly sample query features, confidences and their analytic gradients from one
gather of channel-last rows, accumulate ``J^T W J`` / ``J^T W r`` from per-anchor channel sums and
the 2x6 projection-pose Jacobian, solve the damped 6x6 systems, update ``T <- Exp(dxi) T``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry.se3 import se3_exp
from uavloc.localization.kernels import HAVE_NUMBA, normal_equations_fused

ROBUST_LOSSES = ("l2", "huber", "cauchy", "barron")


def robust_cost(squared: np.ndarray, kind: str = "huber", scale: float = 0.1, alpha: float = 0.0):
    """(rho(s), rho'(s)) of squared residual norms ``s`` (the IRLS weight is ``rho'``)."""
    c2 = scale * scale
    if kind == "l2":
        return squared, np.ones_like(squared)
    if kind == "huber":
        norm = np.sqrt(np.maximum(squared, 1e-12))
        inside = squared <= c2
        return np.where(inside, squared, 2 * scale * norm - c2), np.where(inside, 1.0, scale / norm)
    if kind == "cauchy":
        return c2 * np.log1p(squared / c2), 1.0 / (1.0 + squared / c2)
    if kind == "barron":
        if abs(alpha) < 1e-6:
            return robust_cost(squared, "cauchy", scale)
        if abs(alpha - 2.0) < 1e-6:
            return squared, np.ones_like(squared)
        b = abs(alpha - 2.0)
        base = squared / (c2 * b) + 1.0
        return 2 * c2 * b / alpha * (base ** (alpha / 2) - 1.0), base ** (alpha / 2 - 1.0)
    raise InputError(f"robust loss {kind!r} unknown; choose one of {', '.join(ROBUST_LOSSES)}")


def bilinear_corners(height: int, width: int, uv: np.ndarray):
    """Flat indices [4,P] of the four taps (00, 10, 01, 11) around ``uv`` [P,2] (border-clamped), the
    fractional offsets a, b [P,1] and the inside mask [P]; non-finite points count as outside."""
    uv = np.where(np.isfinite(uv), uv, -1.0)
    u = np.clip(uv[:, 0], 0, width - 1)
    v = np.clip(uv[:, 1], 0, height - 1)
    u0 = np.minimum(np.floor(u), max(width - 2, 0))
    v0 = np.minimum(np.floor(v), max(height - 2, 0))
    a, b = (u - u0)[:, None], (v - v0)[:, None]
    right, down = int(width > 1), width * int(height > 1)
    base = v0.astype(np.int64) * width + u0.astype(np.int64)
    index = np.array([0, right, down, down + right])[:, None] + base[None]
    inside = (uv[:, 0] >= 0) & (uv[:, 0] <= width - 1) & (uv[:, 1] >= 0) & (uv[:, 1] <= height - 1)
    return index, a, b, inside


def sample_maps(maps: np.ndarray, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bilinear samples [P,K] of channel-last ``maps`` [H,W,K] at ``uv`` [P,2] and the inside mask [P]."""
    height, width, K = maps.shape
    index, a, b, inside = bilinear_corners(height, width, uv)
    a, b = a.astype(maps.dtype), b.astype(maps.dtype)
    f00, f10, f01, f11 = np.take(
        np.ascontiguousarray(maps).reshape(-1, K), index.reshape(-1), axis=0
    ).reshape(4, -1, K)
    top = f00 + a * (f10 - f00)
    return top + b * (f01 + a * (f11 - f01) - top), inside


@dataclass
class LevelMaps:
    """One pyramid level: query features [H,W,C] + confidence [H,W], reference samples at the anchors."""

    features: np.ndarray
    confidence: np.ndarray
    ref_features: np.ndarray  # [N,C]
    ref_confidence: np.ndarray  # [N]
    intrinsics: np.ndarray  # (fx, fy, cx, cy) at this level
    fused: bool = True  # float32 maps: the numba kernel when numba is installed; else the numpy path
    rows: np.ndarray = field(init=False, repr=False)  # [H*W,C] contiguous feature rows
    confidence_flat: np.ndarray = field(init=False, repr=False)  # [H*W]

    def __post_init__(self) -> None:
        height, width, C = self.features.shape
        self.rows = np.ascontiguousarray(self.features).reshape(height * width, C)
        self.confidence_flat = np.ascontiguousarray(self.confidence, dtype=self.rows.dtype).reshape(-1)
        self.ref_rows = np.ascontiguousarray(self.ref_features, dtype=self.rows.dtype)

    @property
    def uses_kernel(self) -> bool:
        """Whether the numba kernels run for this level (float32 maps, numba installed, ``fused``)."""
        return self.fused and HAVE_NUMBA and self.rows.dtype == np.float32

    def residual_sums(self, uv: np.ndarray, with_gradients: bool) -> dict[str, np.ndarray]:
        """Per-point sums over channels of the residual ``f_q(uv) - f_ref`` and its image gradients.

        uv [M,N,2]. Returns rr (= |r|^2), and with gradients gxgx, gxgy, gygy, gxr, gyr, all [M,N],
        plus the sampled query confidence and the inside mask. Only these sums enter the normal
        equations (DESIGN.md cost note), so the [M,N,C] gradients are reduced as soon as they exist:
        one gather of the four taps, then ``einsum`` over channels (no [M,N,C,6] Jacobian).
        """
        M, N = uv.shape[:2]
        height, width, C = self.features.shape
        index, a, b, inside = bilinear_corners(height, width, uv.reshape(-1, 2))
        a, b = a.astype(self.rows.dtype), b.astype(self.rows.dtype)
        f00, f10, f01, f11 = np.take(self.rows, index.reshape(-1), axis=0).reshape(4, M * N, C)
        d_top, d_bottom = f10 - f00, f11 - f01
        top = f00 + a * d_top
        gy = f01 + a * d_bottom - top
        r = top + b * gy - np.broadcast_to(self.ref_features[None], (M, N, C)).reshape(M * N, C)
        c00, c10, c01, c11 = np.take(self.confidence_flat, index)
        c_top = c00 + a[:, 0] * (c10 - c00)
        conf = c_top + b[:, 0] * (c01 + a[:, 0] * (c11 - c01) - c_top)
        out = {"rr": np.einsum("pc,pc->p", r, r), "confidence": conf, "inside": inside}
        if with_gradients:
            gx = d_top + b * (d_bottom - d_top)
            out.update(
                gxgx=np.einsum("pc,pc->p", gx, gx),
                gxgy=np.einsum("pc,pc->p", gx, gy),
                gygy=np.einsum("pc,pc->p", gy, gy),
                gxr=np.einsum("pc,pc->p", gx, r),
                gyr=np.einsum("pc,pc->p", gy, r),
            )
        return {k: v.reshape(M, N) for k, v in out.items()}


@dataclass
class JNGOResult:
    T_cw: np.ndarray  # [4,4] best hypothesis
    cost: float
    hypotheses: np.ndarray  # [K,4,4]
    hypothesis_cost: np.ndarray  # [K]
    valid_fraction: float
    admissible: bool = True  # False: no hypothesis passed ``admissible``; T_cw is the lowest cost anyway


class JNGO:
    """Numpy twin of ``models.lm.JNGO`` (one sample, M hypotheses)."""

    def __init__(
        self,
        iterations: Sequence[int] = (2, 3, 4),
        robust: str = "huber",
        robust_scale: float = 0.1,
        robust_alpha: float = 0.0,
        damping: float | Sequence[float] = 1e-3,
        keep_top_k: int = 4,
        min_valid_fraction: float = 0.1,
        use_confidence: bool = True,
    ):
        if robust not in ROBUST_LOSSES:
            raise InputError(f"robust={robust!r}: choose one of {', '.join(ROBUST_LOSSES)}")
        self.iterations = tuple(int(i) for i in iterations)
        self.robust, self.robust_scale, self.robust_alpha = robust, float(robust_scale), float(robust_alpha)
        self.damping = np.broadcast_to(np.asarray(damping, dtype=np.float64), (6,)).copy()
        if np.any(self.damping <= 0) or not np.all(np.isfinite(self.damping)):
            raise InputError(f"damping must be positive and finite, got {self.damping.tolist()}")
        self.keep_top_k, self.min_valid_fraction, self.use_confidence = (
            int(keep_top_k),
            float(min_valid_fraction),
            use_confidence,
        )

    def _residuals(self, level: LevelMaps, anchors: np.ndarray, T: np.ndarray, with_gradients: bool):
        points_c = np.einsum("mij,nj->mni", T[:, :3, :3], anchors) + T[:, None, :3, 3]
        z = points_c[..., 2]
        front = z > 1e-6
        inv_z = 1.0 / np.maximum(z, 1e-6)
        fx, fy, cx, cy = level.intrinsics
        uv = np.stack([fx * points_c[..., 0] * inv_z + cx, fy * points_c[..., 1] * inv_z + cy], -1)
        sums = level.residual_sums(uv.astype(level.rows.dtype), with_gradients)
        rho, w_robust = robust_cost(
            sums["rr"].astype(np.float64), self.robust, self.robust_scale, self.robust_alpha
        )
        valid = (front & sums["inside"]).astype(np.float64)
        support = valid * (sums["confidence"] * level.ref_confidence[None] if self.use_confidence else 1.0)
        return points_c, inv_z, sums, rho, w_robust * support, support, valid

    def _fused(self, level: LevelMaps, want_h: bool, anchors: np.ndarray, T: np.ndarray):
        return normal_equations_fused(
            level, anchors, T, self.robust, self.robust_scale, self.robust_alpha, self.use_confidence, want_h
        )

    def cost(self, level: LevelMaps, anchors: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if level.uses_kernel:
            _, _, weighted, support_sum, count = self._fused(level, False, anchors, T)
            fraction = count / max(anchors.shape[0], 1)
            cost = weighted / np.maximum(support_sum, 1e-9)
            return np.where(fraction >= self.min_valid_fraction, cost, np.inf), fraction
        _, _, _, rho, _, support, valid = self._residuals(level, anchors, T, False)
        fraction = valid.mean(-1)
        cost = (support * rho).sum(-1) / np.maximum(support.sum(-1), 1e-9)
        return np.where(fraction >= self.min_valid_fraction, cost, np.inf), fraction

    def normal_equations(
        self, level: LevelMaps, anchors: np.ndarray, T: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if level.uses_kernel:
            H, g, _, _, _ = self._fused(level, True, anchors, T)
            return H, g
        points_c, inv_z, sums, _, weight, _, _ = self._residuals(level, anchors, T, True)
        axx, axy, ayy, bx, by = (sums[k] for k in ("gxgx", "gxgy", "gygy", "gxr", "gyr"))
        fx, fy = level.intrinsics[:2]
        x, y, z = points_c[..., 0], points_c[..., 1], points_c[..., 2]
        xn, yn = x * inv_z, y * inv_z
        # J = d(uv)/d(points_c) @ [-[p]x | I]; rows written out (projection 2x3 times pose 3x6).
        zero = np.zeros_like(x)
        ju = fx * np.stack(
            [-xn * y * inv_z, inv_z * z + xn * x * inv_z, -y * inv_z, inv_z, zero, -xn * inv_z], -1
        )
        jv = fy * np.stack(
            [-(inv_z * z + yn * y * inv_z), yn * x * inv_z, x * inv_z, zero, inv_z, -yn * inv_z], -1
        )
        # H = sum_n [ju jv] (w A_n) [ju jv]^T as one batched matmul over the stacked 2N rows.
        rows = np.concatenate([ju, jv], axis=1)  # [M,2N,6]
        w = weight[..., None]
        lu = w * (axx[..., None] * ju + axy[..., None] * jv)
        lv = w * (axy[..., None] * ju + ayy[..., None] * jv)
        H = np.swapaxes(rows, -1, -2) @ np.concatenate([lu, lv], axis=1)
        g = np.einsum("mki,mk->mi", rows, np.concatenate([weight * bx, weight * by], axis=1))
        return H, g

    def solve(self, H: np.ndarray, g: np.ndarray) -> np.ndarray:
        """Damped steps; a system that is singular or not finite gets a zero step."""
        A = H + np.diag(self.damping) + 1e-9 * np.eye(6)
        ok = np.all(np.isfinite(A), axis=(1, 2)) & np.all(np.isfinite(g), axis=1)
        delta = np.zeros_like(g)
        if ok.any():
            try:
                delta[ok] = -np.linalg.solve(A[ok], g[ok][..., None])[..., 0]
            except np.linalg.LinAlgError:
                for i in np.flatnonzero(ok):  # rare: isolate the singular system(s)
                    try:
                        delta[i] = -np.linalg.solve(A[i], g[i])
                    except np.linalg.LinAlgError:
                        delta[i] = 0.0
        return delta

    def step(self, level: LevelMaps, anchors: np.ndarray, T: np.ndarray) -> np.ndarray:
        H, g = self.normal_equations(level, anchors, T)
        return se3_exp(self.solve(H, g)) @ T

    def run(
        self,
        levels: Sequence[LevelMaps],
        anchors: np.ndarray,
        T_init: np.ndarray,
        admissible: Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> JNGOResult:
        """Refine hypotheses ``T_init`` [M,4,4] (re-centred world frame) over coarse-to-fine ``levels``.

        ``admissible(T) -> bool [M]`` (e.g. within the prior's gate) ranks inadmissible hypotheses
        after every admissible one when the coarse level prunes to ``keep_top_k``, and the answer is
        the lowest-cost admissible one: a wrong basin that the prior rules out cannot win on cost.
        """
        if len(levels) != len(self.iterations):
            raise InputError(f"{len(levels)} pyramid levels but iterations={self.iterations}")
        T = np.asarray(T_init, dtype=np.float64)
        if T.ndim != 3 or T.shape[1:] != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"T_init must be finite [M,4,4] poses, got shape {T.shape}")
        for index, (level, count) in enumerate(zip(levels, self.iterations)):
            for _ in range(count):
                T = self.step(level, anchors, T)
            if index == 0 and len(T) > self.keep_top_k:
                cost, _ = self.cost(level, anchors, T)
                if admissible is not None:
                    cost = np.where(admissible(T), cost, cost + 1e6)  # finite: still ranked among themselves
                T = T[np.argsort(cost, kind="stable")[: self.keep_top_k]]
        cost, fraction = self.cost(levels[-1], anchors, T)
        ok = np.ones(len(T), bool) if admissible is None else np.asarray(admissible(T), bool)
        best = int(np.argmin(np.where(ok, cost, np.inf))) if ok.any() else int(np.argmin(cost))
        return JNGOResult(T[best], float(cost[best]), T, cost, float(fraction[best]), bool(ok.any()))
