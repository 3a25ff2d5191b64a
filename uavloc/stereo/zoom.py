"""PTZ zoom calibration: focal length (and principal point) as a function of the zoom command.

Calibrations at discrete zooms give ``(Z_i, f_i)``; candidate models are polynomials of degree 1-3
and the exponential ``f = a exp(b Z) + c`` (the paper's choice for its FLIR M300C). The model with the
smallest leave-one-out RMS residual wins (plain residuals always favour the most flexible model).
The fit is inverted on a dense grid for the zoom that gives a wanted focal length / scale.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit

from uavloc.errors import InputError

__all__ = ["ZoomFit", "fit_zoom_curve"]


def _exp(z, a, b, c):
    return a * np.exp(b * z) + c


@dataclass(frozen=True)
class ZoomFit:
    """One fitted model: ``kind`` in {"poly1", "poly2", "poly3", "exp"}, its parameters and residuals."""

    kind: str
    params: tuple[float, ...]
    rms: float  # in-sample RMS residual
    loo_rms: float  # leave-one-out RMS residual (the selection criterion)
    z_range: tuple[float, float]
    candidates: dict

    def __call__(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64)
        if self.kind == "exp":
            return _exp(z, *self.params)
        return np.polyval(self.params, z)

    def inverse(self, value: np.ndarray, samples: int = 4001) -> np.ndarray:
        """Zoom giving ``value`` (clipped to the calibrated zoom range; the fit must be monotonic there)."""
        grid = np.linspace(*self.z_range, samples)
        f = self(grid)
        if not (np.all(np.diff(f) > 0) or np.all(np.diff(f) < 0)):
            raise InputError(f"zoom fit {self.kind} is not monotonic over {self.z_range}; cannot invert it")
        if f[0] > f[-1]:
            grid, f = grid[::-1], f[::-1]
        return np.interp(np.asarray(value, dtype=np.float64), f, grid)


def _fit(kind: str, z: np.ndarray, f: np.ndarray) -> tuple[float, ...]:
    if kind.startswith("poly"):
        return tuple(np.polyfit(z, f, int(kind[-1])))
    span = max(z.max() - z.min(), 1e-9)
    ratio = max(f.max() / max(f.min(), 1e-9), 1.0 + 1e-6)
    b0 = np.log(ratio) / span
    p0 = (max(f.min(), 1e-6) * np.exp(-b0 * z.min()), b0, 0.0)
    params, _ = curve_fit(_exp, z, f, p0=p0, maxfev=20000)
    return tuple(float(v) for v in params)


def fit_zoom_curve(zoom: np.ndarray, value: np.ndarray, kinds=("poly1", "poly2", "poly3", "exp")) -> ZoomFit:
    """Fit ``value(zoom)`` with every candidate model and return the one with the lowest LOO residual."""
    z = np.asarray(zoom, dtype=np.float64).ravel()
    f = np.asarray(value, dtype=np.float64).ravel()
    if len(z) != len(f) or len(z) < 4:
        raise InputError(
            f"zoom fit needs >= 4 (zoom, value) pairs of equal length, got {len(z)} and {len(f)}"
        )
    cands = {}
    for kind in kinds:
        n_par = 3 if kind == "exp" else int(kind[-1]) + 1
        if len(z) <= n_par:
            continue
        try:
            p = _fit(kind, z, f)
            tmp = ZoomFit(kind, p, 0, 0, (z.min(), z.max()), {})
            rms = float(np.sqrt(np.mean((tmp(z) - f) ** 2)))
            loo = []
            for i in range(len(z)):  # a handful of calibration zooms: one refit per left-out sample
                m = np.arange(len(z)) != i
                pi = _fit(kind, z[m], f[m])
                loo.append(ZoomFit(kind, pi, 0, 0, (0, 1), {})(z[i]) - f[i])
            cands[kind] = {"params": p, "rms": rms, "loo_rms": float(np.sqrt(np.mean(np.square(loo))))}
        except (RuntimeError, np.linalg.LinAlgError):
            continue  # the exponential may fail to converge on non-exponential data
    if not cands:
        raise InputError("zoom fit: no candidate model converged; check the (zoom, value) pairs")
    best = min(cands, key=lambda k: cands[k]["loo_rms"])
    c = cands[best]
    return ZoomFit(best, c["params"], c["rms"], c["loo_rms"], (float(z.min()), float(z.max())), cands)
