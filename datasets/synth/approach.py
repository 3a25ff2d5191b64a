"""Forward-looking fixed-wing runway approaches for LandNet (papers/004): 3 deg glide slope from 515 ft.

The aircraft flies a glide path of ``glide_deg`` to an aiming point ``touchdown_m`` past the landing
threshold, starting ``start_ft`` above the runway (papers/004 Sec. 2.3 and its data: images below
515 ft, errors by band 515-400, 400-300, 300-200, <200 ft), starting with a lateral offset that an
S-turn removes by ``align_ft`` (the "sharp turn to align with the runway" of its 400-300 ft band),
with a coordinated-turn bank, a small crab, angle of attack and a flare.

Poses are the aircraft body (FRD, origin at the IMU) in WGS84 with yaw/pitch/roll w.r.t. the local
NED at the aircraft (ZYX), as in LandNet's frames (ECEF/ENU/body/camera, Sec. 2.2). The camera is
mounted by `LandNetCalibration` (papers/004 Table 2: FLIR 640x512, fx 1010.7, fy 1009.5 px,
k1 0.3408, k2 0.1238; camera attitude 1.101882, 5.366247, 0.070693 deg and position 0.007, 0.190,
12.229 m; IMU position 0.0704, 0.4742, 7.2863 m). The text copy of Table 2 lost minus signs and
does not name the axes, so we read: distortion barrel (k1 = -0.3408), the attitude as (roll, pitch,
yaw) of the camera in the body with the camera pitched *down* 5.37 deg (it must see the runway on a
3 deg approach), positions as (right, down, forward) in metres, the lever arm = camera - IMU.
"""

from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from uavloc.errors import ConfigError
from uavloc.geometry import (
    R_BC_FORWARD,
    R_ENU_NED,
    PinholeCamera,
    euler_to_matrix,
    invert,
    make_pose,
)

from .conditions import ConditionRanges, apply_condition, sample_condition, to_infrared

FT = 0.3048
G = 9.80665


@dataclass(frozen=True)
class LandNetCalibration:
    """Camera intrinsics and camera-to-body mount (papers/004 Table 2, signs and axes as read above)."""

    width: int = 640
    height: int = 512
    fx: float = 1010.7
    fy: float = 1009.5
    cx: float = 319.5
    cy: float = 255.5
    dist: tuple[float, float, float, float, float] = (-0.3408, 0.1238, 0.0, 0.0, 0.0)
    attitude_deg: tuple[float, float, float] = (1.101882, -5.366247, 0.070693)  # roll, pitch, yaw in the body
    camera_position_m: tuple[float, float, float] = (0.007, 0.190, 12.229)  # (right, down, forward)
    imu_position_m: tuple[float, float, float] = (0.0704, 0.4742, 7.2863)

    def camera(self) -> PinholeCamera:
        return PinholeCamera(self.width, self.height, self.fx, self.fy, self.cx, self.cy, self.dist)

    @property
    def R_bc(self) -> np.ndarray:
        """Camera (OpenCV) to body FRD: the forward mount turned by (yaw, pitch, roll) ZYX in the body."""
        roll, pitch, yaw = np.radians(self.attitude_deg)
        return euler_to_matrix(np.array([yaw, pitch, roll]), "ZYX") @ R_BC_FORWARD

    @property
    def t_bc(self) -> np.ndarray:
        """Lever arm: camera centre in the body FRD frame (forward, right, down), m."""
        d = np.subtract(self.camera_position_m, self.imu_position_m)  # (right, down, forward)
        return np.array([d[2], d[0], d[1]])

    def to_dict(self) -> dict[str, Any]:
        return {
            "camera": self.camera().to_dict(),
            "camera_to_body": {
                "R_bc": self.R_bc.tolist(),
                "attitude_deg": {
                    "roll": self.attitude_deg[0],
                    "pitch": self.attitude_deg[1],
                    "yaw": self.attitude_deg[2],
                },
                "lever_arm_m": self.t_bc.tolist(),
                "frames": "body FRD (x forward, y right, z down), origin at the IMU; camera OpenCV; x_b = R_bc x_c + t_bc",
            },
            "source": "papers/004 Table 2 (minus signs and axis names missing in the text copy; see datasets/synth/approach.py)",
        }


@dataclass(frozen=True)
class ApproachConfig:
    glide_deg: float = 3.0
    start_ft: float = 515.0
    end_ft: float = 0.0
    touchdown_m: float = 350.0  # aiming point past the threshold
    speed_mps: tuple[float, float] = (58.0, 70.0)
    lateral_offset_m: tuple[float, float] = (40.0, 110.0)  # initial offset (either side), removed by align_ft
    align_ft: float = 300.0
    crab_deg: tuple[float, float] = (-3.0, 3.0)
    aoa_deg: tuple[float, float] = (2.0, 4.0)
    flare_ft: float = 30.0
    flare_pitch_deg: float = 4.0
    jitter_deg: float = 0.15  # turbulence on the attitude (slow)


@dataclass
class Approach:
    """Per-frame aircraft body pose: times, ENU position of the IMU, yaw/pitch/roll (rad, w.r.t. NED),
    height above the runway (m)."""

    t: np.ndarray
    position: np.ndarray
    yaw: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    height: np.ndarray


def _smoothstep(x):
    x = np.clip(x, 0, 1)
    return x * x * (3 - 2 * x)


def make_approach(
    runway, frames: int, rng: np.random.Generator, cfg: ApproachConfig = ApproachConfig()
) -> Approach:
    """A glide-slope approach to ``runway`` (`world.plan.Runway`, ENU) sampled at ``frames`` evenly timed frames."""
    if frames < 2:
        raise ConfigError("an approach needs at least 2 frames")
    tan_g = np.tan(np.radians(cfg.glide_deg))
    h0, h1 = cfg.start_ft * FT, cfg.end_ft * FT
    d0, d1 = h0 / tan_g, h1 / tan_g  # distance before the aiming point
    v = rng.uniform(*cfg.speed_mps)
    T = (d0 - d1) / v
    t = np.linspace(0.0, T, frames)
    d = d0 - v * t  # along-track distance to the aiming point (positive before it)
    h = np.maximum(d, 0.0) * tan_g
    hf = cfg.flare_ft * FT
    flare = _smoothstep(1 - h / max(hf, 1e-6))
    h = h * (1 - 0.5 * flare)  # a shallower path in the flare
    off0 = rng.choice([-1.0, 1.0]) * rng.uniform(*cfg.lateral_offset_m)
    d_align = min(cfg.align_ft * FT, 0.6 * h0) / tan_g  # aligned by align_ft, or by 60 % of a low start
    lat = off0 * (1 - _smoothstep((d0 - d) / max(d0 - d_align, 1e-6)))
    along = cfg.touchdown_m - d  # along the runway axis from the threshold
    xy = runway.point(0.0)[None] + along[:, None] * runway.axis[None] + lat[:, None] * runway.normal[None]
    z = runway.elevation + h + 2.0  # the IMU ~2 m above the wheels
    track_enu = runway.heading + np.arctan2(np.gradient(lat, t), v)
    compass = np.pi / 2 - track_enu
    crab = np.radians(rng.uniform(*cfg.crab_deg)) * (1 - flare)
    yaw = compass + crab
    turn = np.gradient(np.unwrap(compass), t)
    roll = np.clip(
        np.arctan(v * turn / G), -np.radians(25), np.radians(25)
    )  # coordinated turn; > 0 = right wing down
    gamma = -np.radians(cfg.glide_deg) * (1 - 0.5 * flare)
    pitch = gamma + np.radians(rng.uniform(*cfg.aoa_deg)) + np.radians(cfg.flare_pitch_deg) * flare
    jit = lambda: np.radians(cfg.jitter_deg) * np.sin(2 * np.pi * t / rng.uniform(3, 7) + rng.uniform(0, 6.3))  # noqa: E731
    return Approach(t, np.concatenate([xy, z[:, None]], 1), yaw + jit(), pitch + jit(), roll + jit(), h)


def body_T_wb(frame, approach: Approach) -> np.ndarray:
    """``[N, 4, 4]`` body -> map ENU, the attitude taken w.r.t. the local NED at each aircraft position."""
    lat, lon, _ = frame.from_enu(approach.position)
    R_nb = euler_to_matrix(np.stack([approach.yaw, approach.pitch, approach.roll], -1), "ZYX")
    R_wb = frame.R_enu_enulocal(lat, lon) @ R_ENU_NED @ R_nb
    return make_pose(R_wb, approach.position)


def camera_T_cw(T_wb: np.ndarray, calib: LandNetCalibration) -> np.ndarray:
    T_bc = make_pose(calib.R_bc, calib.t_bc)
    return invert(T_wb @ T_bc)


@dataclass(frozen=True)
class ApproachJob:
    out: str
    region: str = "airfield_temperate"
    frames: int = 1400
    seed: int = 0
    ir: bool = False
    fog: bool = False
    image_format: str = "png"
    maps: str | None = None  # folder of region maps (default: <out>/../maps)
    approach: ApproachConfig = field(default_factory=ApproachConfig)
    calibration: LandNetCalibration = field(default_factory=LandNetCalibration)
    world: Any = None  # WorldConfig for generating the map when missing
    map_seed: int | None = None  # seed of a missing map (default: seed); a set of approaches shares one
    ranges: ConditionRanges = field(default_factory=ConditionRanges)
    depth_format: str | None = "png16"


def run_approach(job: ApproachJob) -> Path:
    """Render one approach into a landing sequence folder (resumable, deterministic)."""
    from datasets.landing.sequence import LandingWriter
    from uavloc.render import Renderer, Scene

    from .world.region import WorldConfig, generate_region, load_region, save_region
    from .world.regions import region_spec

    spec = region_spec(job.region)
    if not spec.airport:
        raise ConfigError(
            f"region {job.region!r} has no runway; use one of the airfield regions (preset 'airfields')"
        )
    out = Path(job.out)
    maps = Path(job.maps) if job.maps else out.parent / "maps"
    folder = maps / job.region
    if not (folder / "world.json").is_file():
        map_seed = job.seed if job.map_seed is None else job.map_seed
        save_region(generate_region(job.region, map_seed, job.world or WorldConfig()), folder)
    saved = load_region(folder, night=False)
    runway = saved.runway()
    key = [int(job.seed), zlib.crc32(job.region.encode()), zlib.crc32(b"approach")]
    rng = np.random.default_rng(key)
    app = make_approach(runway, job.frames, rng, job.approach)
    T_wb = body_T_wb(saved.frame, app)
    T_cw = camera_T_cw(T_wb, job.calibration)
    cam = job.calibration.camera()
    names = [f"{i:05d}.{job.image_format}" for i in range(job.frames)]
    condition = "fog" if job.fog else "clean"
    state = sample_condition(condition, np.random.default_rng(key + [1]), job.ranges)
    lat_t, lon_t, alt_t = saved.frame.from_enu_deg(np.array([*runway.point(0.0), runway.elevation]))
    writer = LandingWriter(
        out, names, saved.frame, cam, job.image_format, job.depth_format, calibration=job.calibration.to_dict(),
        region=job.region, condition=condition, ir=job.ir, condition_params=state.to_dict(),
        approach=json_safe(asdict(job.approach)), seed=job.seed, map=str(Path("..") / "maps" / job.region),
        runway={"threshold_lat_deg": float(lat_t), "threshold_lon_deg": float(lon_t), "threshold_alt_m": float(alt_t),
                "heading_compass_deg": float((90 - np.degrees(runway.heading)) % 360), "length_m": runway.length,
                "width_m": runway.width, "designation": saved.info["runway"]["designation"]},
    )  # fmt: skip
    pending = writer.pending()
    if pending:
        ren = Renderer(cam.width, cam.height)
        scene = Scene.from_geomap(saved.day)
        index = {n: i for i, n in enumerate(names)}
        lat, lon, alt = saved.frame.from_enu_deg(app.position)
        try:
            for name in pending:
                i = index[name]
                o = ren.render(scene, cam, T_cw[i], near=0.5, far=20000.0)
                frng = np.random.default_rng(key + [2, i])
                img = apply_condition(state, o.rgb, o.depth, cam, T_cw[i], frng)
                if job.ir:
                    img = to_infrared(img, frng, depth=o.depth)
                aircraft = {
                    "timestamp": round(float(app.t[i]), 6), "lat": float(lat[i]), "lon": float(lon[i]), "alt": float(alt[i]),
                    "roll": float(np.degrees(app.roll[i])), "pitch": float(np.degrees(app.pitch[i])),
                    "yaw": float(np.degrees(app.yaw[i]) % 360), "height_ft": float(app.height[i] / FT),
                }  # fmt: skip
                writer.write_frame(
                    name, img, T_cw[i], t=float(app.t[i]), depth=o.depth, extra={"aircraft": aircraft}
                )
        finally:
            ren.close()
    return writer.finalize()


def json_safe(d: dict) -> dict:
    import json

    return json.loads(json.dumps(d))
