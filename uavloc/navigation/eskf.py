"""Error-state EKF: quaternion nominal state, 15-d error state, IMU-rate prediction, pose/position updates.

Nominal state ``x = (p, v, q, b_a, b_g)``: body position and velocity in the world, attitude ``q``
(body -> world, w-first; kept as the matrix ``R``), accelerometer and gyro biases. Error state
``dx = (dp, dv, dtheta, db_a, db_g)`` with the attitude error on the right (in the body frame):
``R_true = R Exp(dtheta)`` (Sola, "Quaternion kinematics for the error-state Kalman filter", 2017,
Sec. 5 and 7, local angular error). The thesis's 9-d state (papers/002 Sec. 2.8) is the first 9 of
these; the biases are what stop the velocity from walking off between visual updates.

* :meth:`ErrorStateEKF.predict` integrates one IMU interval (zero-order hold) and propagates
  ``P <- F P F^T + Q`` with the discrete ``F`` of that interval, ``Q`` from the noise densities.
* :meth:`ErrorStateEKF.update` takes a residual, its Jacobian and noise, gates it on the Mahalanobis
  distance (chi-square quantile), updates with the Joseph form, injects ``dx`` into the nominal state
  and resets the error (``P <- G P G^T``, ``G = I - [dtheta/2]x`` on the attitude block).
* ``P`` is symmetrised after every step and checked by Cholesky after every update; a failed check is
  repaired by eigenvalue flooring and counted in ``spd_repairs`` (tests expect it to stay 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import block_diag, cho_factor, cho_solve
from scipy.stats import chi2

from uavloc.errors import InputError
from uavloc.geometry import matrix_to_quat, quat_to_matrix, skew, so3_exp, so3_log
from uavloc.geometry.rotations import _sinc_coeffs
from uavloc.geometry.se3 import _c_coeff
from uavloc.imu.strapdown import GRAVITY_W

__all__ = [
    "EkfNoise",
    "EkfState",
    "UpdateResult",
    "ErrorStateEKF",
    "P_IDX",
    "V_IDX",
    "TH_IDX",
    "BA_IDX",
    "BG_IDX",
    "POSITION_VELOCITY",
]

P_IDX, V_IDX, TH_IDX, BA_IDX, BG_IDX = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
N_ERR = 15
POSITION_VELOCITY = np.zeros(N_ERR, dtype=bool)  # an update mask: position and velocity only
POSITION_VELOCITY[0:6] = True


@dataclass(frozen=True)
class EkfNoise:
    """Process noise densities (as in a Kalibr/EuRoC ``sensor.yaml``) and a common inflation factor.

    Real IMUs are worse than their datasheet (vibration, temperature, model errors), so the densities
    are multiplied by ``inflation`` before use; 1 for synthetic data with the same noise model.
    """

    gyro_noise_density: float = 1.6968e-4  # rad/s/sqrt(Hz)
    gyro_random_walk: float = 1.9393e-5  # rad/s^2/sqrt(Hz)
    accel_noise_density: float = 2.0e-3  # m/s^2/sqrt(Hz)
    accel_random_walk: float = 3.0e-3  # m/s^3/sqrt(Hz)
    inflation: float = 1.0


@dataclass
class EkfState:
    """A copy of the whole filter state (nominal, covariance, time) for buffers and replay."""

    t: float
    p: np.ndarray
    v: np.ndarray
    R: np.ndarray
    ba: np.ndarray
    bg: np.ndarray
    P: np.ndarray

    def copy(self) -> EkfState:
        return EkfState(
            self.t, self.p.copy(), self.v.copy(), self.R.copy(), self.ba.copy(), self.bg.copy(), self.P.copy()
        )

    @property
    def q(self) -> np.ndarray:
        return matrix_to_quat(self.R)

    @property
    def T_wb(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.R, self.p
        return T


@dataclass
class UpdateResult:
    """Outcome of one measurement update: accepted or gated out, its Mahalanobis distance squared."""

    kind: str
    accepted: bool
    mahalanobis2: float
    gate: float
    dof: int
    residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    correction: np.ndarray = field(default_factory=lambda: np.zeros(N_ERR))


class ErrorStateEKF:
    """The filter; ``gate_probability`` is the chi-square acceptance probability (1 disables gating)."""

    def __init__(
        self,
        noise: EkfNoise = EkfNoise(),
        gravity_w: np.ndarray = GRAVITY_W,
        gate_probability: float = 0.999,
    ):
        if not 0 < gate_probability <= 1:
            raise InputError(f"gate_probability={gate_probability}: must be in (0, 1]; 1 disables gating")
        self.noise = noise
        self.gravity_w = np.asarray(gravity_w, dtype=np.float64)
        self.gate_probability = float(gate_probability)
        self._gates: dict[int, float] = {}
        self.spd_repairs = 0
        self.state: EkfState | None = None

    # ------------------------------------------------------------------ set-up and access
    def initialize(
        self,
        t: float,
        p: np.ndarray,
        v: np.ndarray,
        q: np.ndarray,
        sigma_p: float = 0.1,
        sigma_v: float = 0.1,
        sigma_theta: float = np.radians(2.0),
        sigma_ba: float = 0.1,
        sigma_bg: float = 0.01,
        ba: np.ndarray | None = None,
        bg: np.ndarray | None = None,
    ) -> None:
        """Start at time ``t`` (s) with the nominal state given and a diagonal covariance."""
        sig = np.concatenate([np.full(3, s) for s in (sigma_p, sigma_v, sigma_theta, sigma_ba, sigma_bg)])
        if np.any(sig <= 0) or not np.all(np.isfinite(sig)):
            raise InputError(f"initial sigmas must be finite and > 0, got {sig[::3].tolist()}")
        self.state = EkfState(
            float(t),
            np.asarray(p, dtype=np.float64).copy(),
            np.asarray(v, dtype=np.float64).copy(),
            quat_to_matrix(np.asarray(q, dtype=np.float64)),
            np.zeros(3) if ba is None else np.asarray(ba, dtype=np.float64).copy(),
            np.zeros(3) if bg is None else np.asarray(bg, dtype=np.float64).copy(),
            np.diag(sig**2),
        )

    def _require(self) -> EkfState:
        if self.state is None:
            raise InputError("the EKF is not initialised; call initialize(t, p, v, q) first")
        return self.state

    @property
    def t(self) -> float:
        return self._require().t

    def snapshot(self) -> EkfState:
        return self._require().copy()

    def restore(self, state: EkfState) -> None:
        self.state = state.copy()

    # ------------------------------------------------------------------ prediction
    def predict(self, gyro: np.ndarray, accel: np.ndarray, dt: float) -> None:
        """Integrate one interval of ``dt`` s with body-frame readings held constant, propagate ``P``."""
        s = self._require()
        if dt < 0:
            raise InputError(f"dt={dt}: the EKF cannot predict backwards; replay from a snapshot instead")
        if dt == 0:
            return
        w = np.asarray(gyro, dtype=np.float64) - s.bg
        a = np.asarray(accel, dtype=np.float64) - s.ba
        dR = so3_exp(w * dt)
        Ra = s.R @ a
        acc_w = Ra + self.gravity_w
        # F of the interval (first order in dt, with the dt^2 position terms)
        F = np.eye(N_ERR)
        Rax = s.R @ skew(a)
        F[P_IDX, V_IDX] = np.eye(3) * dt
        F[P_IDX, TH_IDX] = -0.5 * Rax * dt * dt
        F[P_IDX, BA_IDX] = -0.5 * s.R * dt * dt
        F[V_IDX, TH_IDX] = -Rax * dt
        F[V_IDX, BA_IDX] = -s.R * dt
        F[TH_IDX, TH_IDX] = dR.T
        F[TH_IDX, BG_IDX] = -_right_jacobian(w * dt) * dt
        n = self.noise
        k = n.inflation**2 * dt
        q = np.concatenate(
            [
                np.zeros(3),
                np.full(3, n.accel_noise_density**2 * k),
                np.full(3, n.gyro_noise_density**2 * k),
                np.full(3, n.accel_random_walk**2 * k),
                np.full(3, n.gyro_random_walk**2 * k),
            ]
        )
        # nominal state
        s.p = s.p + s.v * dt + 0.5 * acc_w * dt * dt
        s.v = s.v + acc_w * dt
        s.R = s.R @ dR
        P = F @ s.P @ F.T
        P[np.diag_indices(N_ERR)] += q
        s.P = 0.5 * (P + P.T)
        s.t += dt

    # ------------------------------------------------------------------ updates
    def gate(self, dof: int) -> float:
        """The Mahalanobis-squared threshold for ``dof`` residual components."""
        if dof not in self._gates:
            self._gates[dof] = (
                float("inf") if self.gate_probability >= 1 else float(chi2.ppf(self.gate_probability, dof))
            )
        return self._gates[dof]

    def update(
        self,
        residual: np.ndarray,
        H: np.ndarray,
        R_meas: np.ndarray,
        kind: str = "generic",
        states: np.ndarray | None = None,
    ) -> UpdateResult:
        """Gate, update, inject and reset for ``residual = z - h(x)`` and ``H = dh/d(dx)`` (``z ~ h(x) + H dx``).

        ``states``: boolean mask [15] of the error-state components this update may correct (None:
        all). The others are "considered" (Schmidt-Kalman): their rows of the gain are zeroed, so
        their estimates stay, and the Joseph form keeps the covariance right for that gain.
        """
        s = self._require()
        y = np.asarray(residual, dtype=np.float64).ravel()
        H = np.asarray(H, dtype=np.float64).reshape(len(y), N_ERR)
        R_meas = np.asarray(R_meas, dtype=np.float64).reshape(len(y), len(y))
        PHt = s.P @ H.T
        S = H @ PHt + R_meas
        S = 0.5 * (S + S.T)
        try:
            cf = cho_factor(S)
        except np.linalg.LinAlgError:
            raise InputError(
                f"{kind} update: innovation covariance is not positive definite; check R_meas"
            ) from None
        d2 = float(y @ cho_solve(cf, y))
        gate = self.gate(len(y))
        if not np.isfinite(d2) or d2 > gate:
            return UpdateResult(kind, False, d2, gate, len(y), y)
        K = cho_solve(cf, PHt.T).T  # P H^T S^-1
        if states is not None:
            mask = np.asarray(states, dtype=bool).reshape(N_ERR)
            K[~mask] = 0.0
        dx = K @ y
        A = np.eye(N_ERR) - K @ H
        P = A @ s.P @ A.T + K @ R_meas @ K.T  # Joseph form: stays SPD with rounding
        self._inject(dx)
        G = np.eye(N_ERR)
        G[TH_IDX, TH_IDX] = np.eye(3) - skew(0.5 * dx[TH_IDX])
        P = G @ P @ G.T
        s.P = self._spd(0.5 * (P + P.T))
        return UpdateResult(kind, True, d2, gate, len(y), y, dx)

    def _inject(self, dx: np.ndarray) -> None:
        s = self._require()
        s.p = s.p + dx[P_IDX]
        s.v = s.v + dx[V_IDX]
        s.R = s.R @ so3_exp(dx[TH_IDX])
        # re-orthonormalise the attitude (products of many exps drift at 1e-16 per step)
        u, _, vt = np.linalg.svd(s.R)
        s.R = u @ vt
        s.ba = s.ba + dx[BA_IDX]
        s.bg = s.bg + dx[BG_IDX]

    def _spd(self, P: np.ndarray) -> np.ndarray:
        try:
            np.linalg.cholesky(P)
            return P
        except np.linalg.LinAlgError:
            self.spd_repairs += 1
            lam, vec = np.linalg.eigh(P)
            lam = np.maximum(lam, 1e-12 * max(1.0, float(lam.max())))
            return (vec * lam) @ vec.T

    def update_position(
        self, p_meas: np.ndarray, cov: np.ndarray, lever_b: np.ndarray | None = None, kind: str = "position"
    ) -> UpdateResult:
        """World position of the body point ``lever_b`` (default the body origin): ``z = p + R l``."""
        s = self._require()
        lever = np.zeros(3) if lever_b is None else np.asarray(lever_b, dtype=np.float64)
        H = np.zeros((3, N_ERR))
        H[:, P_IDX] = np.eye(3)
        H[:, TH_IDX] = -s.R @ skew(lever)
        y = np.asarray(p_meas, dtype=np.float64) - (s.p + s.R @ lever)
        return self.update(y, H, _cov(cov, 3), kind)

    def update_points(
        self,
        points_w: np.ndarray,
        lever_b: np.ndarray,
        sigma_m: float | np.ndarray,
        kind: str = "landmarks",
        states: np.ndarray | None = None,
    ) -> UpdateResult:
        """Known world points seen at body-frame offsets: ``z_i = p + R l_i`` stacked (3M residual).

        The centroid measurement of the thesis: a matched map segment's world centroid ``points_w[i]``
        and the same segment's centroid measured from the depth, in the body frame, ``lever_b[i]``.
        Unlike ``p = c_w - R l`` it keeps the attitude coupling in ``H``. ``sigma_m``: one sigma, one
        per point [M], or one 3x3 world-frame covariance per point [M, 3, 3] (a surface fit pins only
        the directions it saw). ``states``: as in `update`.
        """
        s = self._require()
        c = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
        lever = np.asarray(lever_b, dtype=np.float64).reshape(-1, 3)
        if len(c) != len(lever) or len(c) == 0:
            raise InputError(
                f"points_w {c.shape} and lever_b {lever.shape} must be the same non-empty [M, 3]"
            )
        m = len(c)
        H = np.zeros((m, 3, N_ERR))
        H[:, :, P_IDX] = np.eye(3)
        H[:, :, TH_IDX] = -s.R @ skew(lever)
        y = c - (s.p + lever @ s.R.T)
        cov = _point_covariances(sigma_m, m)
        # gate each point on its own first (3 dof): one wrong match must not sink or corrupt the rest
        S = H @ s.P[None] @ np.swapaxes(H, 1, 2) + cov
        d2 = np.einsum("mi,mi->m", y, np.linalg.solve(S, y[..., None])[..., 0])
        keep = d2 <= self.gate(3)
        if not keep.any():
            return UpdateResult(kind, False, float(d2.min()), self.gate(3), 3, y.ravel())
        y, H, cov = y[keep], H[keep], cov[keep]
        R_meas = block_diag(*cov)  # the points' errors are independent
        return self.update(y.ravel(), H.reshape(-1, N_ERR), R_meas, kind, states)

    def update_pose(
        self, p_meas: np.ndarray, R_meas_wb: np.ndarray, cov: np.ndarray, kind: str = "pose"
    ) -> UpdateResult:
        """Full body pose ``(p, R_wb)``; residual ``[p_m - p, Log(R^T R_m)]``, ``cov`` 6x6 (or 6 sigmas)."""
        s = self._require()
        H = np.zeros((6, N_ERR))
        H[0:3, P_IDX] = np.eye(3)
        H[3:6, TH_IDX] = np.eye(3)
        y = np.concatenate([np.asarray(p_meas, float) - s.p, so3_log(s.R.T @ np.asarray(R_meas_wb, float))])
        return self.update(y, H, _cov(cov, 6), kind)

    # ------------------------------------------------------------------ evaluation
    def nees(self, p_true: np.ndarray, R_true: np.ndarray | None = None) -> float:
        """Normalised estimation error squared of position (3 dof) or position + attitude (6 dof)."""
        s = self._require()
        e = np.asarray(p_true, float) - s.p
        idx = list(range(0, 3))
        if R_true is not None:
            e = np.concatenate([e, so3_log(s.R.T @ np.asarray(R_true, float))])
            idx += list(range(6, 9))
        P = s.P[np.ix_(idx, idx)]
        return float(e @ np.linalg.solve(P, e))


def _right_jacobian(phi: np.ndarray) -> np.ndarray:
    """SO(3) right Jacobian ``Jr(phi) = I - B [phi]x + C [phi]x^2`` (exact ``d Exp(phi + d) / d d``)."""
    theta2 = np.array(float(phi @ phi))
    _, b = _sinc_coeffs(theta2)
    k = skew(phi)
    return np.eye(3) - float(b) * k + float(_c_coeff(theta2)) * (k @ k)


def _cov(cov: np.ndarray, n: int) -> np.ndarray:
    """An n x n covariance from one sigma (scalar), n sigmas (1-d) or the n x n matrix itself."""
    c = np.asarray(cov, dtype=np.float64)
    if c.ndim == 0:
        return np.eye(n) * float(c) ** 2
    if c.shape == (n,):
        return np.diag(c**2)
    if c.shape == (n, n):
        return c
    raise InputError(f"measurement covariance must be a sigma, {n} sigmas or {n}x{n}, got shape {c.shape}")


def _point_covariances(sigma_m: float | np.ndarray, m: int) -> np.ndarray:
    """[m, 3, 3] covariances from one sigma, one sigma per point, or the covariances themselves."""
    a = np.asarray(sigma_m, dtype=np.float64)
    if a.ndim <= 1 and a.size in (1, m):
        return np.eye(3) * (np.broadcast_to(a.reshape(-1), (m,)) ** 2)[:, None, None]
    if a.shape == (m, 3, 3) and np.all(np.isfinite(a)):
        return 0.5 * (a + np.swapaxes(a, 1, 2))
    raise InputError(
        f"sigma_m of shape {a.shape}: give one sigma, one per point ({m}) or [{m}, 3, 3] covariances (metres)"
    )
