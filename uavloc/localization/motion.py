"""Constant-velocity motion model on SE(3): extrapolates the last accepted poses to a new timestamp."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.geometry.se3 import invert, se3_exp, se3_log


@dataclass
class ConstantVelocity:
    """Body-frame twist between the last two accepted poses, held constant.

    ``T_cw(t) = Exp(xi * (t - t1) / (t1 - t0)) T_cw(t1)`` with ``xi = Log(T1 T0^-1)``: the left
    increment of DESIGN.md's convention. With one pose it holds that pose; a gap longer than
    ``max_gap_s`` (or a non-increasing time) stops extrapolating rather than guessing.
    """

    max_gap_s: float = 2.0
    damping: float = 1.0  # 1 = full constant velocity, 0 = constant position
    _t: tuple[float, float] | None = None
    _T: tuple[np.ndarray, np.ndarray] | None = None

    def copy(self) -> ConstantVelocity:
        """An independent snapshot (the stored poses are never modified in place, so sharing is safe)."""
        snap = ConstantVelocity(self.max_gap_s, self.damping)
        snap._t, snap._T = self._t, self._T
        return snap

    def reset(self) -> None:
        self._t = self._T = None

    def update(self, t: float, T_cw: np.ndarray) -> None:
        """Add an accepted pose at time ``t`` (seconds)."""
        T_cw = np.asarray(T_cw, dtype=np.float64)
        if self._T is None:
            self._t, self._T = (t, t), (T_cw, T_cw)
        else:
            self._t, self._T = (self._t[1], t), (self._T[1], T_cw)

    @property
    def ready(self) -> bool:
        return self._T is not None

    def predict(self, t: float) -> np.ndarray:
        """Pose extrapolated to ``t``; raises if no pose was added yet."""
        if self._T is None or self._t is None:
            raise RuntimeError("ConstantVelocity.predict before any update")
        (t0, t1), (T0, T1) = self._t, self._T
        dt01, dt = t1 - t0, t - t1
        if dt01 <= 0 or dt01 > self.max_gap_s or dt > self.max_gap_s:
            return T1.copy()
        xi = se3_log(T1 @ invert(T0))
        return se3_exp(xi * (self.damping * dt / dt01)) @ T1
