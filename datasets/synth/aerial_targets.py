"""Synthetic small aerial targets (drones, birds, aircraft, helicopters) over sky, cloud and terrain, as YOLO + COCO.

Backgrounds: skies with the zenith/horizon colours of the world's weather conditions
(``datasets.synth.conditions``) and fBm-like cloud layers; terrain frames rendered from the
procedural world by ``uavloc.render`` (``datasets.synth.generate.run_world``), used whole or below a
random horizon under a sky. Targets: procedural silhouettes drawn 4x supersampled (quadrotor, bird
with flapping wings, fixed-wing aircraft, helicopter), 3-30 px long, rotated, motion-blurred along
a random direction and alpha-blended; the label is the tight box of the blurred alpha (> 0.1), so
it is exact. ``ir=True`` renders thermal-looking frames (grey, hot targets). Sequences of a few
frames share background and condition (targets drift between frames) and are the split groups.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from datasets.datamodule import split_groups
from datasets.detect.coco_format import write_coco
from datasets.detect.records import DetRecord
from datasets.detect.yolo_format import write_manifest, write_yolo_labels
from datasets.synth.conditions import sample_condition

CLASS_NAMES = ("drone", "bird", "airplane", "helicopter")
SKY_CONDITIONS = ("sunny", "cloudy", "sunset", "fog")


@dataclass
class AerialTargetsConfig:
    """What to generate (``data.source.*`` of the detect_synth experiment)."""

    sequences: int = 40
    frames_per_sequence: int = 5
    width: int = 320
    height: int = 256
    targets_per_frame: tuple[int, int] = (1, 4)
    size_px: tuple[float, float] = (3.0, 30.0)
    motion_blur_px: tuple[float, float] = (0.0, 6.0)
    terrain_fraction: float = 0.4  # sequences with rendered terrain (whole frame or below a horizon)
    terrain_frames: int = 6  # world frames to render as terrain backgrounds (0 = sky only)
    terrain_world: str | None = None  # an existing world folder to take frames from instead
    terrain_regions: Sequence[str] = ("swiss_midland", "tuscany")
    ir_fraction: float = 0.0
    split_fractions: Sequence[float] = (0.7, 0.15, 0.15)
    seed: int = 0
    image_format: str = "png"
    extra: dict = field(default_factory=dict)


# --- backgrounds ---
def smooth_noise(
    shape: tuple[int, int], rng: np.random.Generator, cell_px: float, octaves: int = 4
) -> np.ndarray:
    """Fractal value noise in about [-1, 1]: octaves of bicubically upsampled random lattices."""
    h, w = shape
    out = np.zeros(shape, np.float32)
    total = 0.0
    for k in range(octaves):
        cell = max(cell_px / 2**k, 2.0)
        small = rng.uniform(-1, 1, (int(h / cell) + 3, int(w / cell) + 3)).astype(np.float32)
        out += 0.5**k * cv2.resize(small, (w, h), interpolation=cv2.INTER_CUBIC)
        total += 0.5**k
    return out / total


def sky_background(shape: tuple[int, int], rng: np.random.Generator, condition: str) -> np.ndarray:
    """Float RGB [h,w,3] in [0,1]: zenith-to-horizon gradient of the condition plus soft clouds."""
    state = sample_condition(condition, rng)
    h, w = shape
    t = np.linspace(0, 1, h, dtype=np.float32)[:, None, None] ** rng.uniform(0.6, 1.4)
    zenith, horizon = np.asarray(state.sky_zenith, np.float32), np.asarray(state.sky_horizon, np.float32)
    tilt = rng.uniform(-0.3, 0.3)  # camera roll: the gradient is not always vertical
    t = np.clip(t + tilt * (np.linspace(-0.5, 0.5, w, dtype=np.float32)[None, :, None]), 0, 1)
    sky = zenith + (horizon - zenith) * t
    cover = {"sunny": 0.25, "cloudy": 0.8, "sunset": 0.4, "fog": 0.6}.get(condition, 0.4) * rng.uniform(
        0.3, 1.2
    )
    field_ = smooth_noise(shape, rng, cell_px=rng.uniform(40, 160))
    density = np.clip((field_ + 1) / 2 - (1 - cover), 0, None) / max(cover, 1e-3)
    density = np.clip(density * rng.uniform(1.5, 3.0), 0, 1)[..., None]
    shade = 0.08 * smooth_noise(shape, rng, cell_px=20)[..., None]
    cloud = np.clip(np.asarray(state.airlight, np.float32) * rng.uniform(0.95, 1.15) + shade, 0, 1)
    return sky * (1 - density) + cloud * density


def terrain_pool(config: AerialTargetsConfig, out: Path) -> list[Path]:
    """Rendered world frames to use as terrain backgrounds (rendered once into ``<out>/_world``)."""
    if config.terrain_fraction <= 0 or (config.terrain_frames <= 0 and not config.terrain_world):
        return []
    root = Path(config.terrain_world) if config.terrain_world else out / "_world"
    found = sorted(p for p in root.rglob("images/*") if p.suffix.lower() in (".png", ".jpg"))
    if found or config.terrain_world:
        return found
    from datasets.synth.generate import run_world, world_job

    job = world_job(
        str(root), regions=",".join(config.terrain_regions), conditions="sunny,cloudy", altitudes_m=(150, 400),
        frames=max(2, config.terrain_frames // (2 * len(config.terrain_regions)) + 1), width=config.width,
        height=config.height, map_size_m=768, dsm_res_m=4.0, ortho_res_m=1.0, vehicles=0, people=0,
        seed=config.seed, image_format="png", depth_format=None,
    )  # fmt: skip
    run_world(job, log=lambda *a, **k: None)
    return sorted(p for p in root.rglob("images/*") if p.suffix.lower() in (".png", ".jpg"))


def terrain_background(path: Path, shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    image = cv2.cvtColor(cv2.imread(str(path), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    image = cv2.resize(image, (shape[1], shape[0]), interpolation=cv2.INTER_AREA)
    if rng.random() < 0.5:
        image = image[:, ::-1]
    return image.astype(np.float32) / 255.0


# --- target silhouettes (alpha masks, drawn at 4x and downsampled) ---
def _poly(canvas: np.ndarray, points: np.ndarray, centre: float, scale: float) -> None:
    pts = np.round((np.asarray(points) * scale + centre) * 16).astype(np.int32)
    cv2.fillPoly(canvas, [pts], 1.0, lineType=cv2.LINE_AA, shift=4)


def _ellipse(
    canvas: np.ndarray,
    c: tuple[float, float],
    axes: tuple[float, float],
    centre: float,
    scale: float,
    angle: float = 0,
) -> None:
    cx, cy = (np.asarray(c) * scale + centre) * 16
    ax = (max(1, int(axes[0] * scale * 16)), max(1, int(axes[1] * scale * 16)))
    cv2.ellipse(canvas, (int(cx), int(cy)), ax, angle, 0, 360, 1.0, -1, lineType=cv2.LINE_AA, shift=4)


def silhouette(kind: str, rng: np.random.Generator, size: int = 96) -> np.ndarray:
    """Alpha mask [size,size] float32 of one target drawn in unit coordinates (long side ~1)."""
    m = np.zeros((size, size), np.float32)
    c, s = size / 2, size * 0.45
    if kind == "drone":  # quadrotor seen from below/side: arms, body, four rotor discs
        arm = rng.uniform(0.35, 0.45)
        for a in (45, 135, 225, 315):
            r = math.radians(a + rng.uniform(-5, 5))
            tip = np.array([math.cos(r), math.sin(r)]) * arm
            normal = np.array([-tip[1], tip[0]]) / arm * 0.03
            _poly(m, [-normal, normal, tip + normal, tip - normal], c, s)
            _ellipse(m, tuple(tip), (0.18, 0.18 * rng.uniform(0.3, 1.0)), c, s)
        _ellipse(m, (0, 0), (0.14, 0.1), c, s)
    elif kind == "bird":  # body + two wings, flap phase bends them up or down
        span = rng.uniform(0.8, 1.0)
        lift = rng.uniform(-0.35, 0.35)
        for side in (-1, 1):
            tip = np.array([side * span, -lift])
            elbow = np.array([side * span * 0.45, -lift * 0.2 - 0.05])
            _poly(m, [[0, -0.04], elbow, tip, elbow + [0, 0.12], [0, 0.08]], c, s)
        _ellipse(m, (0, 0.02), (0.22, 0.07), c, s)
    elif kind == "airplane":  # fuselage, swept wings, tailplane
        _ellipse(m, (0, 0), (0.95, 0.09), c, s)
        sweep = rng.uniform(0.05, 0.3)
        _poly(m, [[0.15, 0], [-0.15 - sweep, -0.8], [-0.3 - sweep, -0.8], [-0.2, 0]], c, s)
        _poly(m, [[0.15, 0], [-0.15 - sweep, 0.8], [-0.3 - sweep, 0.8], [-0.2, 0]], c, s)
        _poly(m, [[-0.7, 0], [-0.85, -0.3], [-0.95, -0.3], [-0.9, 0], [-0.95, 0.3], [-0.85, 0.3]], c, s)
    else:  # helicopter: cabin, tail boom, main rotor blade line, skids
        _ellipse(m, (0.2, 0.1), (0.35, 0.22), c, s)
        _poly(m, [[0, 0.05], [-0.85, 0.0], [-0.85, 0.06], [0, 0.17]], c, s)
        _poly(m, [[-0.8, -0.15], [-0.72, -0.15], [-0.7, 0.1], [-0.78, 0.1]], c, s)
        blade = rng.uniform(0.7, 0.95)
        _poly(
            m, [[0.2 - blade, -0.16], [0.2 + blade, -0.2], [0.2 + blade, -0.17], [0.2 - blade, -0.13]], c, s
        )
        _poly(m, [[-0.05, 0.36], [0.5, 0.36], [0.5, 0.4], [-0.05, 0.4]], c, s)
    return m


def render_target(
    kind: str,
    length_px: float,
    angle_deg: float,
    blur_px: float,
    blur_dir_deg: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """Alpha [h,w] of one target at ``length_px`` (long side), rotated and motion-blurred."""
    mask = silhouette(kind, rng)
    rot = cv2.getRotationMatrix2D((mask.shape[1] / 2, mask.shape[0] / 2), angle_deg, 1.0)
    mask = cv2.warpAffine(mask, rot, mask.shape[::-1], flags=cv2.INTER_LINEAR)
    ys, xs = np.nonzero(mask > 0.02)
    if len(xs) == 0:
        return np.zeros((1, 1), np.float32)
    mask = mask[ys.min() : ys.max() + 1, xs.min() : xs.max() + 1]
    gain = length_px / max(mask.shape)
    size = (max(1, round(mask.shape[1] * gain)), max(1, round(mask.shape[0] * gain)))
    small = cv2.resize(mask, size, interpolation=cv2.INTER_AREA)
    pad = int(math.ceil(blur_px)) + 2
    small = np.pad(small, pad)
    if blur_px >= 1:
        k = int(math.ceil(blur_px)) | 1
        kernel = np.zeros((k, k), np.float32)
        kernel[k // 2, :] = 1.0
        kernel = cv2.warpAffine(
            kernel, cv2.getRotationMatrix2D((k / 2 - 0.5, k / 2 - 0.5), blur_dir_deg, 1.0), (k, k)
        )
        small = cv2.filter2D(small, -1, kernel / max(kernel.sum(), 1e-6))
    return np.clip(small, 0, 1)


TARGET_COLOURS = {  # RGB ranges in [0,1] of the silhouettes in visible light
    "drone": ((0.05, 0.05, 0.05), (0.35, 0.35, 0.38)),
    "bird": ((0.05, 0.04, 0.03), (0.35, 0.3, 0.25)),
    "airplane": ((0.55, 0.55, 0.58), (0.95, 0.95, 0.97)),
    "helicopter": ((0.1, 0.12, 0.1), (0.5, 0.5, 0.45)),
}


def compose_frame(
    background: np.ndarray,
    targets: list[dict],
    rng: np.random.Generator,
    ir: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Blend ``targets`` (dicts with kind/x/y/length/angle/blur/colour) into ``background``; returns uint8 RGB, boxes, classes."""
    image = background.copy()
    h, w = image.shape[:2]
    boxes, classes = [], []
    for t in targets:
        alpha = render_target(t["kind"], t["length"], t["angle"], t["blur"], t["blur_dir"], rng)
        ah, aw = alpha.shape
        x0, y0 = int(round(t["x"] - aw / 2)), int(round(t["y"] - ah / 2))
        xa, ya = max(0, -x0), max(0, -y0)
        xb, yb = min(aw, w - x0), min(ah, h - y0)
        if xb <= xa or yb <= ya:
            continue
        a = alpha[ya:yb, xa:xb, None] * t["opacity"]
        region = image[y0 + ya : y0 + yb, x0 + xa : x0 + xb]
        image[y0 + ya : y0 + yb, x0 + xa : x0 + xb] = (
            region * (1 - a) + np.asarray(t["colour"], np.float32) * a
        )
        ys, xs = np.nonzero(alpha[ya:yb, xa:xb] > 0.1)
        if len(xs) < 2:
            continue
        boxes.append([x0 + xa + xs.min(), y0 + ya + ys.min(), x0 + xa + xs.max() + 1, y0 + ya + ys.max() + 1])
        classes.append(CLASS_NAMES.index(t["kind"]))
    image = image + rng.normal(0, 0.006, image.shape).astype(np.float32)  # sensor noise
    if ir:
        grey = image.mean(2, keepdims=True)
        image = np.repeat(grey, 3, 2)
    out = (np.clip(image, 0, 1) * 255).round().astype(np.uint8)
    return out, np.asarray(boxes, np.float32).reshape(-1, 4), np.asarray(classes, np.int64)


def _sequence(
    config: AerialTargetsConfig, index: int, terrain: list[Path]
) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Frames of one sequence: one background and condition, targets drifting with constant velocity."""
    rng = np.random.default_rng([config.seed, index])
    shape = (config.height, config.width)
    ir = rng.random() < config.ir_fraction
    condition = SKY_CONDITIONS[int(rng.integers(len(SKY_CONDITIONS)))]
    background = sky_background(shape, rng, condition)
    if terrain and rng.random() < config.terrain_fraction:
        ground = terrain_background(terrain[int(rng.integers(len(terrain)))], shape, rng)
        if rng.random() < 0.5:
            background = ground
        else:  # horizon: sky above, terrain below a soft edge
            horizon = rng.uniform(0.35, 0.8) * shape[0]
            rows = np.arange(shape[0], dtype=np.float32)[:, None, None]
            blend = np.clip((rows - horizon) / 3.0 + 0.5, 0, 1)
            background = background * (1 - blend) + ground * blend
    if ir:
        background = 0.35 + 0.25 * (background.mean(2, keepdims=True) - 0.5) * np.ones(3, np.float32)
    n = int(rng.integers(config.targets_per_frame[0], config.targets_per_frame[1] + 1))
    lo, hi = np.log(config.size_px[0]), np.log(config.size_px[1])
    targets = []
    for _ in range(n):
        kind = CLASS_NAMES[int(rng.integers(len(CLASS_NAMES)))]
        cmin, cmax = TARGET_COLOURS[kind]
        colour = rng.uniform(cmin, cmax) if not ir else np.full(3, rng.uniform(0.75, 1.0))
        targets.append(
            {"kind": kind, "x": rng.uniform(0.05, 0.95) * config.width, "y": rng.uniform(0.05, 0.95) * config.height,
             "vx": rng.normal(0, 3), "vy": rng.normal(0, 1.5), "length": float(np.exp(rng.uniform(lo, hi))),
             "angle": rng.uniform(-30, 30) if kind != "drone" else rng.uniform(0, 360),
             "blur": rng.uniform(*config.motion_blur_px), "blur_dir": rng.uniform(0, 180),
             "colour": colour, "opacity": rng.uniform(0.75, 1.0)}
        )  # fmt: skip
    frames = []
    for f in range(config.frames_per_sequence):
        moved = [{**t, "x": t["x"] + f * t["vx"], "y": t["y"] + f * t["vy"]} for t in targets]
        frames.append(compose_frame(background, moved, rng, ir))
    return frames


def write_aerial_targets(
    out: str | Path, config: AerialTargetsConfig, shard: tuple[int, int] = (0, 1)
) -> Path:
    """Write sequences ``shard[0]::shard[1]`` as YOLO (+ data.yaml, split by sequence) and COCO; returns ``out``.

    Sequences already written (their label folder holds every frame) are skipped, so a rerun resumes.
    The manifest and COCO files are (re)written from all sequences present, by the last shard to run.
    """
    out = Path(out)
    terrain = terrain_pool(config, out)
    suffix = "." + config.image_format.lstrip(".")
    for index in range(shard[0], config.sequences, shard[1]):
        name = f"seq_{index:05d}"
        labels = out / "labels" / name
        if labels.is_dir() and len(list(labels.glob("*.txt"))) == config.frames_per_sequence:
            continue
        (out / "images" / name).mkdir(parents=True, exist_ok=True)
        for f, (image, boxes, classes) in enumerate(_sequence(config, index, terrain)):
            path = out / "images" / name / f"{f:04d}{suffix}"
            ok, data = cv2.imencode(suffix, cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
            path.write_bytes(data.tobytes())
            write_yolo_labels(out, DetRecord(path, config.width, config.height, boxes, classes, name))
    return write_index(out, config)


def write_index(out: Path, config: AerialTargetsConfig) -> Path:
    """data.yaml (splits by sequence) and annotations_<split>.json from the label files on disk."""
    from datasets.detect.yolo_format import parse_label_file

    names = sorted(p.name for p in (out / "labels").iterdir() if p.is_dir())
    groups = split_groups(names, config.split_fractions, config.seed)
    image_id = 1
    split_images = {}
    suffix = "." + config.image_format.lstrip(".")
    for split, members in groups.items():
        records = []
        for name in members:
            for label in sorted((out / "labels" / name).glob("*.txt")):
                image = out / "images" / name / (label.stem + suffix)
                boxes, classes = parse_label_file(label, config.width, config.height)
                records.append(DetRecord(image, config.width, config.height, boxes, classes, name, image_id))
                image_id += 1
        split_images[split] = [str(r.image.relative_to(out)) for r in records]
        write_coco(out / f"annotations_{split}.json", records, CLASS_NAMES, out / "images")
    extra = {
        "source": "datasets.synth.aerial_targets (synthetic)",
        "split_by": "sequence",
        "image_sizes": {n: [config.width, config.height] for n in names},
        "format_version": 1,
        "config": {
            k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(config).items() if k != "extra"
        },
    }
    return write_manifest(out, CLASS_NAMES, split_images, extra).parent
