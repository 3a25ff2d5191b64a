"""Weather and illumination applied to a clean daylight render: sunny, cloudy, sunset, night, fog, rain, snow.

The reference map is always the clean daytime one; queries get a condition. A condition is sampled
once per sequence (`sample_condition`: fog visibility, tints, rain angle ... from the sequence's
seed) and applied per frame (`apply_condition`, with the frame's own random stream for noise,
streaks and flakes), so a sequence is consistent and every frame is reproducible on its own.

Fog is Koschmieder's model ``I = J t + A (1 - t)`` with ``t = exp(-beta d)``, ``d`` the distance along
the pixel's ray (``z * |K^-1 [u, v, 1]|`` from the rendered camera-space depth ``z``; sky pixels,
depth 0, have ``t = 0``) and ``beta = 3.912 / visibility`` (2 % contrast threshold). Every condition
also gets a little of it as aerial perspective. Sky pixels are painted with a gradient by the ray's
elevation angle. Images are display RGB in 0-1 inside, uint8 at the boundary.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from uavloc.errors import ConfigError
from uavloc.geometry import PinholeCamera

CONDITIONS = ("clean", "sunny", "cloudy", "sunset", "night", "fog", "rain", "snow")
KOSCHMIEDER = 3.912  # -ln(0.02)


@dataclass(frozen=True)
class ConditionState:
    """One sequence's condition: everything `apply_condition` needs besides the frame."""

    name: str
    gain: tuple[float, float, float] = (1.0, 1.0, 1.0)
    saturation: float = 1.0
    contrast: float = 1.0
    gamma: float = 1.0
    visibility_m: float = 25000.0
    airlight: tuple[float, float, float] = (0.80, 0.84, 0.90)
    sky_horizon: tuple[float, float, float] = (0.78, 0.84, 0.92)
    sky_zenith: tuple[float, float, float] = (0.33, 0.52, 0.82)
    cloud_shadow: float = 0.0  # depth of large soft darkening blobs
    noise_read: float = 0.004  # sensor read noise (std, 0-1 units)
    noise_shot: float = 0.0005  # shot noise variance per unit signal
    emission_gain: float = 0.0  # night: how much of the emission render is added
    bloom: float = 0.0
    rain_streaks: int = 0
    rain_angle_deg: float = 0.0
    rain_length_px: float = 0.0
    snow_cover: float = 0.0
    snow_flakes: int = 0
    blur_px: float = 0.0

    def to_dict(self) -> dict:
        from dataclasses import asdict

        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class ConditionRanges:
    """Ranges the per-sequence parameters are drawn from (uniform)."""

    fog_visibility_m: tuple[float, float] = (400.0, 2000.0)
    haze_visibility_m: tuple[float, float] = (12000.0, 40000.0)
    cloudy_visibility_m: tuple[float, float] = (4000.0, 9000.0)
    rain_visibility_m: tuple[float, float] = (1500.0, 4000.0)
    snow_visibility_m: tuple[float, float] = (1200.0, 3500.0)
    night_level: tuple[float, float] = (0.04, 0.09)  # moonlight as a fraction of daylight
    night_emission: tuple[float, float] = (0.8, 1.3)
    rain_streaks_per_mpx: tuple[int, int] = (1500, 4000)
    snow_flakes_per_mpx: tuple[int, int] = (1500, 5000)
    snow_cover: tuple[float, float] = (0.55, 0.85)
    extra: dict = field(default_factory=dict)


def sample_condition(
    name: str, rng: np.random.Generator, ranges: ConditionRanges = ConditionRanges()
) -> ConditionState:
    """Draw one sequence's parameters of condition ``name``."""
    if name not in CONDITIONS:
        raise ConfigError(f"unknown condition {name!r}; choose from {', '.join(CONDITIONS)}")
    u = rng.uniform
    haze = float(u(*ranges.haze_visibility_m))
    if name == "clean":
        return ConditionState("clean", visibility_m=1e9, noise_read=0.0, noise_shot=0.0)
    if name == "sunny":
        return ConditionState(
            "sunny", gain=(1.04, 1.0, 0.95), saturation=1.08, contrast=1.06, visibility_m=haze
        )
    if name == "cloudy":
        g = float(u(0.72, 0.85))
        return ConditionState(
            "cloudy", gain=(g * 0.97, g, g * 1.04), saturation=0.72, contrast=0.82,
            visibility_m=float(u(*ranges.cloudy_visibility_m)), airlight=(0.72, 0.74, 0.77),
            sky_horizon=(0.76, 0.77, 0.79), sky_zenith=(0.58, 0.60, 0.64), cloud_shadow=float(u(0.15, 0.3)),
        )  # fmt: skip
    if name == "sunset":
        g = float(u(0.55, 0.7))
        return ConditionState(
            "sunset", gain=(g * 1.25, g * 0.88, g * 0.62), saturation=0.95, contrast=1.12, gamma=1.1,
            visibility_m=float(u(6000, 15000)), airlight=(0.95, 0.62, 0.40), sky_horizon=(1.0, 0.62, 0.32),
            sky_zenith=(0.30, 0.28, 0.50), noise_read=0.006,
        )  # fmt: skip
    if name == "night":
        lv = float(u(*ranges.night_level))
        return ConditionState(
            "night", gain=(lv * 0.8, lv * 0.9, lv * 1.25), saturation=0.5, contrast=1.0, gamma=1.0,
            visibility_m=haze, airlight=(0.02, 0.025, 0.04), sky_horizon=(0.03, 0.035, 0.06),
            sky_zenith=(0.005, 0.008, 0.02), noise_read=0.012, noise_shot=0.004,
            emission_gain=float(u(*ranges.night_emission)), bloom=0.6,
        )  # fmt: skip
    if name == "fog":
        return ConditionState(
            "fog", gain=(0.95, 0.97, 1.0), saturation=0.85, contrast=0.95,
            visibility_m=float(u(*ranges.fog_visibility_m)), airlight=(0.80, 0.81, 0.83),
            sky_horizon=(0.80, 0.81, 0.83), sky_zenith=(0.74, 0.76, 0.80),
        )  # fmt: skip
    if name == "rain":
        return ConditionState(
            "rain", gain=(0.66, 0.68, 0.72), saturation=0.65, contrast=0.8,
            visibility_m=float(u(*ranges.rain_visibility_m)), airlight=(0.58, 0.60, 0.63),
            sky_horizon=(0.55, 0.57, 0.60), sky_zenith=(0.40, 0.42, 0.46), noise_read=0.007,
            rain_streaks=int(rng.integers(*ranges.rain_streaks_per_mpx)), rain_angle_deg=float(u(-20, 20)),
            rain_length_px=float(u(12, 28)), blur_px=0.7,
        )  # fmt: skip
    return ConditionState(  # snow
        "snow", gain=(0.93, 0.96, 1.02), saturation=0.6, contrast=0.85,
        visibility_m=float(u(*ranges.snow_visibility_m)), airlight=(0.86, 0.88, 0.91),
        sky_horizon=(0.85, 0.87, 0.9), sky_zenith=(0.70, 0.73, 0.78), snow_cover=float(u(*ranges.snow_cover)),
        snow_flakes=int(rng.integers(*ranges.snow_flakes_per_mpx)),
    )  # fmt: skip


# ----------------------------------------------------------------------------------------------- pieces


def ray_norms(camera: PinholeCamera) -> np.ndarray:
    """``|K^-1 [u, v, 1]|`` per pixel ``[H, W]`` (ray length per unit camera-space depth; ideal pinhole)."""
    u = (np.arange(camera.width, dtype=np.float64) - camera.cx) / camera.fx
    v = (np.arange(camera.height, dtype=np.float64) - camera.cy) / camera.fy
    return np.sqrt(1.0 + u[None, :] ** 2 + v[:, None] ** 2).astype(np.float32)


def ray_distance(depth: np.ndarray, camera: PinholeCamera) -> np.ndarray:
    """Distance along each pixel's ray (m) from camera-space z; ``inf`` where depth is 0 or NaN (sky)."""
    d = depth.astype(np.float32) * ray_norms(camera)
    return np.where(np.isfinite(depth) & (depth > 0), d, np.float32(np.inf))


def fog(J: np.ndarray, distance: np.ndarray, beta: float, airlight: np.ndarray) -> np.ndarray:
    """Koschmieder: ``I = J t + A (1 - t)``, ``t = exp(-beta d)``; ``J`` ``[H, W, 3]`` 0-1, ``d`` ``[H, W]`` m."""
    t = np.exp(-np.float32(beta) * distance)[..., None]
    return J * t + np.asarray(airlight, np.float32) * (1.0 - t)


def sky_elevation(camera: PinholeCamera, T_cw: np.ndarray) -> np.ndarray:
    """Elevation angle (rad) of every pixel's ray above the horizon ``[H, W]``."""
    u = (np.arange(camera.width, dtype=np.float64) - camera.cx) / camera.fx
    v = (np.arange(camera.height, dtype=np.float64) - camera.cy) / camera.fy
    R_wc = np.asarray(T_cw, float)[:3, :3].T
    up = R_wc[2]  # world z of the camera axes
    dz = up[0] * u[None, :] + up[1] * v[:, None] + up[2]
    return np.arcsin(np.clip(dz / np.sqrt(1 + u[None, :] ** 2 + v[:, None] ** 2), -1, 1)).astype(np.float32)


_SKY_CACHE: dict = {}


def _sky(state: ConditionState, camera: PinholeCamera, T_cw: np.ndarray) -> np.ndarray:
    key = (camera, np.asarray(T_cw, float).tobytes())
    el = _SKY_CACHE.get(key)
    if el is None:  # the conditions of one frame share the camera pose
        _SKY_CACHE.clear()
        el = _SKY_CACHE[key] = sky_elevation(camera, T_cw)
    t = np.clip(el / np.radians(40.0), 0.0, 1.0) ** 0.7
    h, z = np.asarray(state.sky_horizon, np.float32), np.asarray(state.sky_zenith, np.float32)
    return h + (z - h) * t[..., None]


def _smooth_noise(shape: tuple[int, int], rng: np.random.Generator, cell_px: float) -> np.ndarray:
    small = rng.uniform(-1, 1, (max(2, int(shape[0] / cell_px) + 2), max(2, int(shape[1] / cell_px) + 2)))
    return cv2.resize(small.astype(np.float32), (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)


def _tone(img: np.ndarray, state: ConditionState) -> np.ndarray:
    img = img * np.asarray(state.gain, np.float32)
    if state.saturation != 1.0:
        grey = img.mean(axis=-1, keepdims=True)
        img = grey + (img - grey) * np.float32(state.saturation)
    if state.contrast != 1.0:
        mean = img.mean(axis=(0, 1), keepdims=True)
        img = mean + (img - mean) * np.float32(state.contrast)
    img = np.clip(img, 0.0, None)
    if state.gamma != 1.0:
        img = img ** np.float32(state.gamma)
    return img


def _streaks(
    shape: tuple[int, int], n: int, angle_deg: float, length: float, rng: np.random.Generator
) -> np.ndarray:
    """Rain streaks: sparse points smeared by a line kernel."""
    H, W = shape
    img = np.zeros(shape, np.float32)
    if n <= 0:
        return img
    rr, cc = rng.integers(0, H, n), rng.integers(0, W, n)
    img[rr, cc] = rng.uniform(0.4, 1.0, n).astype(np.float32)
    k = max(3, int(length) | 1)
    kern = np.zeros((k, k), np.float32)
    a = np.radians(angle_deg)
    c = k // 2
    for s in np.linspace(-c, c, 4 * k):
        kern[int(round(c + s * np.cos(a))), int(round(c + s * np.sin(a)))] = 1.0
    kern /= kern.sum()
    img = cv2.filter2D(img, -1, kern) * np.float32(k * 0.5)
    return cv2.GaussianBlur(img, (0, 0), 0.6)


def _flakes(shape: tuple[int, int], n: int, rng: np.random.Generator) -> np.ndarray:
    H, W = shape
    img = np.zeros(shape, np.float32)
    if n <= 0:
        return img
    for sigma, share in ((0.7, 0.7), (1.5, 0.25), (3.0, 0.05)):
        m = max(1, int(n * share))
        layer = np.zeros(shape, np.float32)
        layer[rng.integers(0, H, m), rng.integers(0, W, m)] = rng.uniform(0.5, 1.0, m).astype(np.float32)
        img += cv2.GaussianBlur(layer, (0, 0), sigma) * np.float32(2 * np.pi * sigma**2 * 0.5)
    return np.clip(img, 0, 1)


# ----------------------------------------------------------------------------------------------- apply


def apply_condition(
    state: ConditionState,
    rgb: np.ndarray,
    depth: np.ndarray,
    camera: PinholeCamera,
    T_cw: np.ndarray,
    rng: np.random.Generator,
    emission: np.ndarray | None = None,
) -> np.ndarray:
    """The query image of a clean render ``rgb`` uint8 (``depth`` camera z, 0 = sky) under ``state``."""
    J = rgb.astype(np.float32) / 255.0
    sky = ~(np.isfinite(depth) & (depth > 0))
    H, W = depth.shape
    mpx = H * W / 1e6
    if state.snow_cover > 0:  # snow lies on the ground: whiten, keep some texture and dark edges
        lum = J.mean(axis=-1)
        cover = np.clip(state.snow_cover + 0.25 * _smooth_noise((H, W), rng, 40) + 0.6 * (lum - 0.35), 0, 1)
        snow = (0.82 + 0.25 * (lum - lum.mean()))[..., None] * np.float32([0.97, 0.98, 1.0])
        J = J + (snow - J) * cover[..., None]
    img = _tone(J, state)
    if state.cloud_shadow > 0:
        img = (
            img * (1.0 - state.cloud_shadow * np.clip(_smooth_noise((H, W), rng, 120) + 0.2, 0, 1))[..., None]
        )
    if state.emission_gain > 0 and emission is not None:
        e = emission.astype(np.float32) / 255.0 * np.float32(state.emission_gain)
        if state.bloom > 0:
            bright = np.clip(e - 0.5, 0, None)
            e = (
                e
                + state.bloom * cv2.GaussianBlur(bright, (0, 0), 3.0)
                + 0.5 * state.bloom * cv2.GaussianBlur(bright, (0, 0), 9.0)
            )
        img = img + e
    d = ray_distance(depth, camera)
    img = fog(img, d, KOSCHMIEDER / state.visibility_m, np.asarray(state.airlight, np.float32))
    sky_rgb = _sky(state, camera, T_cw)
    # sky seen through the same atmosphere: blend towards the airlight by how far below 0 deg it is
    img = np.where(sky[..., None], sky_rgb, img)
    if state.rain_streaks > 0:
        st = _streaks((H, W), int(state.rain_streaks * mpx), state.rain_angle_deg, state.rain_length_px, rng)
        img = img + st[..., None] * np.float32(0.35)
    if state.snow_flakes > 0:
        fl = _flakes((H, W), int(state.snow_flakes * mpx), rng)
        img = img + (np.float32(0.95) - img) * fl[..., None]
    if state.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), state.blur_px)
    if state.noise_read > 0 or state.noise_shot > 0:
        sigma = np.sqrt(state.noise_read**2 + state.noise_shot * np.clip(img, 0, 1))
        img = img + sigma * rng.standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


def clean_with_sky(rgb: np.ndarray, depth: np.ndarray, camera: PinholeCamera, T_cw: np.ndarray) -> np.ndarray:
    """The clean reference look: the render with a daylight sky where nothing was drawn (no noise)."""
    state = ConditionState("clean", visibility_m=1e9, noise_read=0.0, noise_shot=0.0)
    return apply_condition(state, rgb, depth, camera, T_cw, np.random.default_rng(0))


def to_infrared(
    rgb: np.ndarray,
    rng: np.random.Generator,
    blur_px: float = 0.8,
    noise: float = 0.015,
    depth: np.ndarray | None = None,
    sky_level: float = 0.05,
) -> np.ndarray:
    """An IR-like grey image (LandNet's FLIR camera): vegetation and water cool (dark), pavement and
    roofs warm (bright), a cold sky (where ``depth`` is 0), a little blur, faint fixed-pattern column
    noise and temporal noise; 3 equal channels."""
    J = rgb.astype(np.float32) / 255.0
    r, g, b = J[..., 0], J[..., 1], J[..., 2]
    green = np.clip(g - 0.5 * (r + b), 0, 1)
    blue = np.clip(b - 0.5 * (r + g), 0, 1)
    lum = 0.3 * r + 0.59 * g + 0.11 * b
    t = 0.25 + 0.9 * lum - 1.6 * green - 1.2 * blue
    if depth is not None:
        sky = ~(np.isfinite(depth) & (depth > 0))
        ground = t[~sky] if (~sky).any() else t
        t = np.where(sky, np.float32(np.percentile(ground, 1)) - np.float32(sky_level), t)
    t = cv2.GaussianBlur(t, (0, 0), blur_px) if blur_px > 0 else t
    cols = rng.normal(0.0, noise * 0.25, (1, t.shape[1])).astype(np.float32)
    t = t + cols + rng.normal(0.0, noise, t.shape).astype(np.float32)
    lo, hi = np.percentile(t, 1), np.percentile(t, 99.5)
    grey = np.clip((t - lo) / max(hi - lo, 1e-6), 0, 1)
    out = np.round(grey * 255).astype(np.uint8)
    return np.repeat(out[..., None], 3, axis=2)


def with_visibility(state: ConditionState, visibility_m: float) -> ConditionState:
    """A copy with another fog visibility (e.g. to sweep fog density)."""
    return replace(state, visibility_m=float(visibility_m))
