"""Strapdown integration of body-frame IMU readings into attitude, velocity and position.

Per sample interval ``[t_k, t_k+1)`` the readings are held (zero-order hold) and

    R_k+1 = R_k Exp((w_k - b_g) dt)
    a_k   = R_k (f_k - b_a) + g_w
    v_k+1 = v_k + a_k dt
    p_k+1 = p_k + v_k dt + a_k dt^2 / 2

which is the thesis's Eq. 3.9-3.16 written with a rotation matrix instead of summed Euler angles
(summing angles is only right for rotations about one axis). ``g_w`` is gravity in the world
(ENU or EuRoC's z-up frame: ``(0, 0, -9.81)``). The attitude chain is a loop of 3x3 products (it is
sequential by nature); everything else is vectorised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.errors import InputError
from uavloc.geometry import matrix_to_quat, quat_to_matrix, so3_exp

__all__ = ["GRAVITY_W", "StrapdownState", "integrate_strapdown"]

GRAVITY_W = np.array([0.0, 0.0, -9.81])
GRAVITY_W.setflags(write=False)


@dataclass
class StrapdownState:
    """Body states at every sample: ``t`` [N] s, ``p``/``v`` [N,3], ``q`` [N,4] (body -> world, w-first)."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    q: np.ndarray

    @property
    def R(self) -> np.ndarray:
        return quat_to_matrix(self.q)


def integrate_strapdown(
    t: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    p0: np.ndarray,
    v0: np.ndarray,
    q0: np.ndarray,
    gyro_bias: np.ndarray | None = None,
    accel_bias: np.ndarray | None = None,
    gravity_w: np.ndarray = GRAVITY_W,
) -> StrapdownState:
    """Dead-reckon from the state ``(p0, v0, q0)`` at ``t[0]`` through body-frame readings.

    ``t`` [N] seconds, ``gyro``/``accel`` [N,3]; returns the state at each ``t[k]`` (the last reading
    is not used, it would only move past ``t[-1]``).
    """
    t = np.asarray(t, dtype=np.float64)
    gyro = np.asarray(gyro, dtype=np.float64)
    accel = np.asarray(accel, dtype=np.float64)
    n = len(t)
    if gyro.shape != (n, 3) or accel.shape != (n, 3):
        raise InputError(f"gyro {gyro.shape} and accel {accel.shape} must be [{n}, 3] like t")
    if n < 1:
        raise InputError("no IMU samples to integrate")
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise InputError("IMU timestamps must increase strictly")
    w = gyro[:-1] - (0 if gyro_bias is None else np.asarray(gyro_bias))
    f = accel[:-1] - (0 if accel_bias is None else np.asarray(accel_bias))
    dR = so3_exp(w * dt[:, None])
    R = np.empty((n, 3, 3))
    R[0] = quat_to_matrix(np.asarray(q0, dtype=np.float64))
    for k in range(n - 1):
        R[k + 1] = R[k] @ dR[k]
    a_w = np.einsum("kij,kj->ki", R[:-1], f) + np.asarray(gravity_w)
    v = np.empty((n, 3))
    p = np.empty((n, 3))
    v[0], p[0] = v0, p0
    v[1:] = np.asarray(v0) + np.cumsum(a_w * dt[:, None], axis=0)
    p[1:] = np.asarray(p0) + np.cumsum(v[:-1] * dt[:, None] + 0.5 * a_w * dt[:, None] ** 2, axis=0)
    return StrapdownState(t=t, p=p, v=v, q=matrix_to_quat(R))
