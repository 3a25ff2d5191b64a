"""UAV camera trajectories at 30 fps: barrel-roll orbits, straight cruise, curved sweeps; DJI-class limits.

A trajectory gives per frame the camera centre (ENU, m) and its attitude as a gimbal sees it:

* ``heading`` - compass direction of the optical axis' horizontal part (rad, from north towards east);
* ``pitch`` - **depression below the horizon** (rad): 90 deg = nadir, 20 deg = oblique; positive down;
* ``roll`` - rotation about the optical axis (rad, positive = image turns clockwise), tiny (gimbal).

The camera is then the body-FRD-like frame x = optical axis with ZYX attitude (heading, -pitch, roll)
w.r.t. NED, mounted forward (`uavloc.geometry.R_BC_FORWARD`) - see `Trajectory.T_cw`.

Altitudes are heights above ``ground_z`` (the region's median ground, ENU z) and are flown level
(no terrain following, so vertical speed stays within limits). Motion limits are those of
PiLoT's Table 2 (papers/000: maximum inter-frame motion of a DJI Matrice 4 at 30 fps: yaw 6.7 deg,
pitch 3.0 deg, roll 0.1 deg, 0.7 m horizontally, 0.3 m vertically); `check_limits` enforces them.

Barrel-roll orbits follow papers/000 Sec. 2.1 / Fig. 8: a horizontal orbit at a fixed radius around
a centre, with step-wise changes of pitch, yaw (offset from looking at the centre) and altitude
(up-and-down arcs).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from uavloc.errors import ConfigError
from uavloc.geometry import R_BC_FORWARD, T_cw_from_attitude

FPS = 30.0
FLIGHT_KINDS = ("barrel_roll", "cruise", "sweep")


@dataclass(frozen=True)
class MotionLimits:
    """Largest allowed change between consecutive frames (papers/000 Table 2, 30 fps)."""

    yaw_deg: float = 6.7
    pitch_deg: float = 3.0
    roll_deg: float = 0.1
    horizontal_m: float = 0.7
    vertical_m: float = 0.3


@dataclass
class Trajectory:
    """Camera samples: times ``t`` [N] (s), ``position`` [N, 3] ENU, ``heading``/``pitch``/``roll`` [N] rad."""

    t: np.ndarray
    position: np.ndarray
    heading: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    kind: str = ""
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.t)

    def T_cw(self) -> np.ndarray:
        """``[N, 4, 4]`` world (ENU) -> OpenCV camera."""
        return T_cw_from_attitude(self.position, self.heading, -self.pitch, self.roll, R_bc=R_BC_FORWARD)


def timestamps(frames: int, fps: float = FPS) -> np.ndarray:
    return np.arange(int(frames), dtype=np.float64) / float(fps)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def stepped(t: np.ndarray, values: np.ndarray, step_s: float, transition_s: float) -> np.ndarray:
    """Piecewise-constant ``values`` held for ``step_s`` each, with smoothstep transitions of ``transition_s``."""
    values = np.asarray(values, float)
    k = np.floor(t / step_s).astype(np.int64)
    frac = t - k * step_s
    cur = values[k % len(values)]
    prev = values[(k - 1) % len(values)]
    w = _smoothstep(frac / max(transition_s, 1e-9))
    out = prev + (cur - prev) * w
    out[k == 0] = values[0]
    return out


def _smooth_jitter(t: np.ndarray, rng: np.random.Generator, amp: float, period_s: float) -> np.ndarray:
    """Sum of three slow random sines (amplitude ``amp``), for gimbal roll and small yaw wander."""
    out = np.zeros_like(t)
    for _ in range(3):
        out += (
            amp / 3 * np.sin(2 * np.pi * t / (period_s * rng.uniform(0.6, 1.6)) + rng.uniform(0, 2 * np.pi))
        )
    return out


def _heading_to(dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Compass heading of the ENU direction (dx east, dy north)."""
    return np.arctan2(dx, dy)


@dataclass(frozen=True)
class OrbitConfig:
    radius_m: tuple[float, float] = (180.0, 380.0)
    speed_mps: tuple[float, float] = (7.0, 13.0)
    pitch_steps_deg: tuple[float, ...] = (35.0, 50.0, 65.0, 80.0, 90.0, 60.0, 40.0)
    yaw_offset_steps_deg: tuple[float, ...] = (0.0, 25.0, -25.0, 45.0, -45.0, 10.0)
    step_s: float = 6.0
    transition_s: float = 2.5
    altitude_arc_m: tuple[float, float] = (10.0, 40.0)  # amplitude of the up-and-down arcs
    altitude_period_s: float = 45.0
    roll_jitter_deg: float = 0.3


@dataclass(frozen=True)
class CruiseConfig:
    speed_mps: tuple[float, float] = (8.0, 16.0)
    pitch_deg: tuple[float, float] = (30.0, 90.0)
    pitch_drift_deg: float = 8.0
    yaw_wander_deg: float = 4.0
    roll_jitter_deg: float = 0.3


@dataclass(frozen=True)
class SweepConfig:
    speed_mps: tuple[float, float] = (8.0, 14.0)
    heading_swing_deg: tuple[float, float] = (35.0, 70.0)
    heading_period_s: tuple[float, float] = (30.0, 50.0)
    pitch_deg: tuple[float, float] = (25.0, 85.0)  # range swept sinusoidally
    pitch_period_s: float = 36.0
    camera_yaw_lead_deg: float = 20.0  # the camera looks ahead into the turn
    roll_jitter_deg: float = 0.3


@dataclass(frozen=True)
class FlightConfig:
    """Which flight and its parameter ranges; the seed picks values in the ranges."""

    kind: str = "barrel_roll"
    orbit: OrbitConfig = field(default_factory=OrbitConfig)
    cruise: CruiseConfig = field(default_factory=CruiseConfig)
    sweep: SweepConfig = field(default_factory=SweepConfig)
    min_pitch_deg: float = 20.0
    max_pitch_deg: float = 90.0


def barrel_roll(t, centre, altitude, rng, cfg: OrbitConfig) -> Trajectory:
    R = rng.uniform(*cfg.radius_m)
    v = rng.uniform(*cfg.speed_mps)
    sense = rng.choice([-1.0, 1.0])
    a0 = rng.uniform(0, 2 * np.pi)
    alpha = a0 + sense * v * t / R
    x = centre[0] + R * np.cos(alpha)
    y = centre[1] + R * np.sin(alpha)
    arc = rng.uniform(*cfg.altitude_arc_m)
    z = centre[2] + altitude + arc * np.sin(2 * np.pi * t / cfg.altitude_period_s + rng.uniform(0, 2 * np.pi))
    pitches = np.radians(rng.permutation(np.asarray(cfg.pitch_steps_deg)))
    offsets = np.radians(rng.permutation(np.asarray(cfg.yaw_offset_steps_deg)))
    pitch = stepped(t, pitches, cfg.step_s, cfg.transition_s)
    heading = _heading_to(centre[0] - x, centre[1] - y) + stepped(
        t + cfg.step_s / 2, offsets, cfg.step_s, cfg.transition_s
    )
    roll = np.radians(_smooth_jitter(t, rng, cfg.roll_jitter_deg, 20.0))
    return Trajectory(t, np.stack([x, y, z], -1), np.unwrap(heading), pitch, roll, "barrel_roll",
                      {"radius_m": R, "speed_mps": v, "centre": list(map(float, centre))})  # fmt: skip


def cruise(t, centre, altitude, rng, cfg: CruiseConfig) -> Trajectory:
    v = rng.uniform(*cfg.speed_mps)
    psi = rng.uniform(0, 2 * np.pi)
    d = np.array([np.sin(psi), np.cos(psi)])
    s = v * (t - t[-1] / 2)
    x, y = centre[0] + s * d[0], centre[1] + s * d[1]
    z = np.full_like(t, centre[2] + altitude)
    p0 = rng.uniform(*cfg.pitch_deg)
    pitch = np.radians(np.clip(p0 + _smooth_jitter(t, rng, cfg.pitch_drift_deg, 25.0), 20.0, 90.0))
    heading = psi + np.radians(_smooth_jitter(t, rng, cfg.yaw_wander_deg, 15.0))
    roll = np.radians(_smooth_jitter(t, rng, cfg.roll_jitter_deg, 20.0))
    return Trajectory(t, np.stack([x, y, z], -1), heading, pitch, roll, "cruise", {"speed_mps": v})


def sweep(t, centre, altitude, rng, cfg: SweepConfig) -> Trajectory:
    v = rng.uniform(*cfg.speed_mps)
    psi0 = rng.uniform(0, 2 * np.pi)
    amp = np.radians(rng.uniform(*cfg.heading_swing_deg))
    per = rng.uniform(*cfg.heading_period_s)
    phase = rng.uniform(0, 2 * np.pi)
    track = psi0 + amp * np.sin(2 * np.pi * t / per + phase)
    dt = np.diff(t, prepend=t[0])
    x = np.cumsum(v * np.sin(track) * dt)
    y = np.cumsum(v * np.cos(track) * dt)
    x, y = x - 0.5 * (x.max() + x.min()) + centre[0], y - 0.5 * (y.max() + y.min()) + centre[1]
    z = np.full_like(t, centre[2] + altitude)
    lo, hi = np.radians(cfg.pitch_deg[0]), np.radians(cfg.pitch_deg[1])
    pitch = lo + (hi - lo) * 0.5 * (
        1 + np.sin(2 * np.pi * t / cfg.pitch_period_s + rng.uniform(0, 2 * np.pi))
    )
    turn = np.gradient(track, t) if len(t) > 1 else np.zeros_like(t)
    lead = np.radians(cfg.camera_yaw_lead_deg) * np.tanh(turn / np.radians(5.0))
    heading = track + lead
    roll = np.radians(_smooth_jitter(t, rng, cfg.roll_jitter_deg, 20.0))
    return Trajectory(t, np.stack([x, y, z], -1), heading, pitch, roll, "sweep", {"speed_mps": v})


def make_flight(
    kind: str,
    frames: int,
    centre: np.ndarray,
    altitude_m: float,
    rng: np.random.Generator,
    cfg: FlightConfig = FlightConfig(),
    fps: float = FPS,
    max_radius_m: float | None = None,
) -> Trajectory:
    """A ``kind`` flight of ``frames`` frames around ``centre`` (ENU xy + ground z) at ``altitude_m`` above it.

    ``max_radius_m`` keeps the camera within that distance of the centre (small maps): orbits shrink,
    cruises and sweeps slow down.
    """
    if kind not in FLIGHT_KINDS:
        raise ConfigError(f"unknown flight {kind!r}; choose from {', '.join(FLIGHT_KINDS)}")
    if not 100.0 <= altitude_m <= 800.0:
        raise ConfigError(f"altitude {altitude_m} m is outside 100..800 m (the UAV envelope of papers/000)")
    t = timestamps(frames, fps)
    centre = np.asarray(centre, float)
    fn = {
        "barrel_roll": (barrel_roll, cfg.orbit),
        "cruise": (cruise, cfg.cruise),
        "sweep": (sweep, cfg.sweep),
    }[kind]
    sub = fn[1]
    if max_radius_m is not None:
        half_time = max(t[-1] / 2, 1e-9)
        if kind == "barrel_roll":
            lo, hi = sub.radius_m
            sub = replace(sub, radius_m=(min(lo, 0.8 * max_radius_m), min(hi, max_radius_m)))
        else:
            cap = max(0.5, 0.9 * max_radius_m / half_time)
            lo, hi = sub.speed_mps
            sub = replace(sub, speed_mps=(min(lo, cap), min(hi, cap)))
    traj = fn[0](t, centre, float(altitude_m), rng, sub)
    traj.pitch = np.clip(traj.pitch, np.radians(cfg.min_pitch_deg), np.radians(cfg.max_pitch_deg))
    traj.meta.update({"altitude_m": float(altitude_m), "fps": fps})
    return traj


def frame_motion(traj: Trajectory) -> dict[str, np.ndarray]:
    """Per-step absolute changes: yaw/pitch/roll (deg), horizontal and vertical displacement (m)."""
    d = np.diff(traj.position, axis=0)
    dyaw = np.angle(np.exp(1j * np.diff(traj.heading)))
    return {
        "yaw_deg": np.degrees(np.abs(dyaw)),
        "pitch_deg": np.degrees(np.abs(np.diff(traj.pitch))),
        "roll_deg": np.degrees(np.abs(np.diff(traj.roll))),
        "horizontal_m": np.hypot(d[:, 0], d[:, 1]),
        "vertical_m": np.abs(d[:, 2]),
    }


def check_limits(traj: Trajectory, limits: MotionLimits = MotionLimits()) -> None:
    """Raise a one-line ConfigError naming the first quantity whose per-frame change exceeds ``limits``."""
    motion = frame_motion(traj)
    for key, values in motion.items():
        cap = getattr(limits, key)
        if len(values) and values.max() > cap:
            i = int(np.argmax(values))
            raise ConfigError(
                f"{traj.kind} flight moves {values[i]:.3f} {key.split('_')[-1]} in {key.split('_')[0]} between frames "
                f"{i} and {i + 1} (limit {cap}); lower the speed or lengthen the transitions"
            )
