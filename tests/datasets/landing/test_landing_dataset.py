"""LandNet samples: runway-frame labels vs the aircraft data, split by approach, augmentation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from datasets.landing.augment import LandingAugment
from datasets.landing.dataset import (
    IMAGE_MEAN,
    IMAGE_STD,
    LandingDataModule,
    LandingFrames,
    synthesize_approaches,
)
from datasets.landing.sequence import LandingSequence
from tests.conftest import TINY_LANDING_SYNTH
from uavloc.errors import ConfigError, DataError
from uavloc.geometry import PinholeCamera, quat_to_matrix
from uavloc.landing.pose import aircraft_T_rb, to_wgs84

NO_COLOUR = {"brightness": 0, "contrast": 0, "saturation": 0, "grey_p": 0, "fog_p": 0}


def _module(root, **kw):
    kw = {
        "image_size": (64, 64),
        "split_fractions": (0.34, 0.33, 0.33),
        "num_workers": 0,
        "batch_size": 2,
        **kw,
    }
    return LandingDataModule(str(root), **kw)


def test_labels_give_back_the_aircraft_poses_csv(tiny_landing_root):
    dm = _module(tiny_landing_root)
    ds = dm.dataset("test")
    seq = LandingSequence.open(dm.splits()["test"][0])
    lab = ds.labels[0]
    # camera label -> mount -> WGS84: the poses.csv the generator wrote from the aircraft state
    T_rb = aircraft_T_rb(lab["T_rc"], lab["T_bc"])
    ac = to_wgs84(ds.runway, T_rb)
    a = seq.aircraft
    assert np.allclose(ac.lat_deg, a["lat"], atol=1e-8) and np.allclose(ac.lon_deg, a["lon"], atol=1e-8)
    assert np.allclose(ac.alt_m, a["alt"], atol=2e-3)
    for k in ("roll", "pitch"):
        assert np.allclose(getattr(ac, f"{k}_deg"), a[k], atol=1e-4)
    assert np.allclose((ac.yaw_deg - a["yaw"] + 180) % 360 - 180, 0, atol=1e-4)
    assert np.allclose(quat_to_matrix(lab["quaternion"]), lab["T_rc"][:, :3, :3], atol=1e-9)
    assert np.all(lab["quaternion"][:, 0] >= 0)
    # the IMU is ~2 m over the wheels; below the start height and descending to the runway
    assert ac.height_ft[0] > ac.height_ft[-1] and np.allclose(a["height_ft"], lab["height_ft"])


def test_split_is_by_approach_and_fills_the_model(tiny_landing_root):
    dm = _module(tiny_landing_root)
    sp = dm.splits()
    names = [{p.name for p in v} for v in sp.values()]
    assert all(len(n) == 1 for n in names) and len(set.union(*names)) == 3
    over = dm.model_overrides()
    p = dm.dataset("train").positions()
    assert np.allclose(over["net.position_mean"], p.mean(0)) and over["net.image_size"] == [64, 64]
    assert over["net.runway"]["width_m"] > 0
    test = dm.dataset("test")
    item = test[0]
    assert item["image"].shape == (3, 64, 64) and item["position"].shape == (3,)
    with pytest.raises(ConfigError, match="test_approaches"):
        _module(tiny_landing_root, test_approaches=["nope"]).splits()
    two_left = _module(tiny_landing_root, test_approaches=["approach_001"])  # 2 approaches: 2 train, 0 val
    assert [len(v) for v in two_left.splits().values()] == [2, 0, 1]
    with pytest.raises(ConfigError, match="no approach left for the val split .* 'val': 0"):
        two_left.dataset("val")
    half = _module(tiny_landing_root, test_approaches=["approach_001"], val_fraction=0.5)
    assert [len(v) for v in half.splits().values()] == [1, 1, 1]
    assert not {p.name for p in half.splits()["val"]} & {p.name for p in half.splits()["train"]}
    with pytest.raises(ConfigError, match="data.val_fraction=1.0"):
        _module(tiny_landing_root, val_fraction=1.0)


def test_missing_root_is_one_line(tmp_path):
    with pytest.raises(DataError, match="no landing sequences"):
        _module(tmp_path / "none").prepare_data()


def test_eval_image_is_the_area_resize(tiny_landing_root):
    ds = LandingFrames([sorted(tiny_landing_root.glob("approach_*"))[0]], (32, 48))
    raw = ds.seqs[0].image(1)
    want = cv2.resize(raw, (48, 32), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    got = ds[1]["image"].numpy().transpose(1, 2, 0) * IMAGE_STD + IMAGE_MEAN
    assert np.allclose(got, want, atol=1e-5)


def test_augmentation_is_seeded_and_identity_when_off():
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (64, 80, 3), dtype=np.uint8)
    aug = LandingAugment(geometry="image", rotation_deg=3.0, crop_scale=(0.85, 1.0))  # the paper's
    a, Ra = aug(img, (80, 64), np.random.default_rng(5))
    b, _ = aug(img, (80, 64), np.random.default_rng(5))
    assert np.array_equal(Ra, np.eye(3))  # "image" geometry leaves the label
    assert np.array_equal(a, b) and a.shape == (64, 80, 3) and 0 <= a.min() and a.max() <= 1
    off = LandingAugment(geometry="image", rotation_deg=0, crop_scale=(1, 1), **NO_COLOUR)
    same, _ = off(img, (80, 64), np.random.default_rng(1))
    assert np.allclose(same, img / 255.0, atol=1e-6)  # an identity warp
    plain, R0 = LandingAugment(rotation_deg=0.0, pan_tilt_deg=0.0, **NO_COLOUR)(
        img, (80, 64), np.random.default_rng(1)
    )  # camera geometry with no turn: no resampling, the label as it is
    assert np.allclose(plain, img / 255.0, atol=1e-6) and np.array_equal(R0, np.eye(3))
    grey, _ = LandingAugment(rotation_deg=0.0, pan_tilt_deg=0.0, grey_p=1.0, fog_p=0.0)(
        img, (80, 64), np.random.default_rng(2)
    )
    assert np.array_equal(grey[..., 0], grey[..., 2])
    # a pure rotation by r degrees moves a corner-offset point by r about the centre (cv2 reference)
    M = LandingAugment(rotation_deg=10, crop_scale=(1, 1)).affine(80, 64, 80, 64, np.random.default_rng(3))
    angle = np.degrees(np.arctan2(M[1, 0], M[0, 0]))
    R = cv2.getRotationMatrix2D((39.5, 31.5), -angle, 1.0)
    assert np.allclose(M, R, atol=1e-9)


def _blob_image(K, dist, points_c, wh):
    """Black image with a Gaussian blob where OpenCV projects each camera-frame point."""
    uv = cv2.projectPoints(points_c, np.zeros(3), np.zeros(3), K, dist)[0][:, 0]
    u, v = np.meshgrid(np.arange(wh[0]), np.arange(wh[1]))
    img = np.zeros((wh[1], wh[0]), np.float64)
    for x, y in uv:
        img += np.exp(-((u - x) ** 2 + (v - y) ** 2) / (2 * 1.5**2))
    return np.repeat((255 * np.clip(img, 0, 1)).astype(np.uint8)[..., None], 3, -1)


def _centroids(img, near, radius=5):
    g = img[..., 0].astype(np.float64)
    v, u = np.mgrid[: g.shape[0], : g.shape[1]]
    out = []
    for x, y in near:
        m = ((u - x) ** 2 + (v - y) ** 2 <= radius**2) * g
        out.append([(m * u).sum() / m.sum(), (m * v).sum() / m.sum()])
    return np.array(out)


def test_camera_geometry_turns_the_view_as_opencv_projects_the_turned_camera():
    cam = PinholeCamera(160, 128, 252.675, 252.375, 79.5, 63.5, (-0.3408, 0.1238, 0.0, 0.0, 0.0))
    K = cam.K
    dist = np.array(cam.dist)
    # points spread over the view, several of them where the barrel distortion is strong
    P = np.array([[x, y, 1.0] for x in (-0.18, 0.0, 0.2) for y in (-0.14, 0.0, 0.15)]) * 40.0
    src = _blob_image(K, dist, P, (160, 128))
    aug = LandingAugment(geometry="camera", rotation_deg=3.0, pan_tilt_deg=2.0, **NO_COLOUR)
    out, R = aug(src, (160, 128), np.random.default_rng(7), cam)
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    assert 0.3 < angle < np.sqrt(3**2 + 2 * 2**2) + 1e-9
    # the new camera sees a point p (old camera frame) at R^T p: OpenCV's projection of that
    want = cv2.projectPoints(P @ R, np.zeros(3), np.zeros(3), K, dist)[0][:, 0]
    inside = (want[:, 0] > 6) & (want[:, 0] < 153) & (want[:, 1] > 6) & (want[:, 1] < 121)
    assert inside.sum() >= 7
    got = _centroids((out * 255).astype(np.uint8), want[inside])
    assert np.abs(got - want[inside]).max() < 0.35
    # the label turns with the view; without the warp the blobs would be off by pixels
    before = cv2.projectPoints(P, np.zeros(3), np.zeros(3), K, dist)[0][:, 0]
    assert np.abs(before[inside] - want[inside]).max() > 3.0


def test_camera_geometry_item_keeps_the_position_and_turns_the_attitude(tiny_landing_root):
    seq = sorted(tiny_landing_root.glob("approach_*"))[0]
    plain = LandingFrames([seq], (32, 48))
    aug = LandingAugment(geometry="camera", rotation_deg=3.0, pan_tilt_deg=2.0, crop_scale=(1.0, 1.0))
    turned = LandingFrames([seq], (32, 48), aug)
    a, b = plain[3], turned[3]
    assert torch.equal(a["position"], b["position"]) and torch.equal(a["T_rc"][:3, 3], b["T_rc"][:3, 3])
    R = a["T_rc"][:3, :3].numpy().T @ b["T_rc"][:3, :3].numpy()  # old camera <- new camera
    angle = np.degrees(np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)))
    assert 0.05 < angle < np.sqrt(17) + 1e-6
    q = b["quaternion"].double().numpy()
    assert q[0] >= 0 and np.allclose(quat_to_matrix(q), b["T_rc"][:3, :3].numpy(), atol=1e-6)
    with pytest.raises(ConfigError, match="crop_scale"):
        LandingAugment(geometry="camera", crop_scale=(0.85, 1.0))
    with pytest.raises(ConfigError, match="geometry"):
        LandingAugment(geometry="zoom")


def test_config_and_class_defaults_are_one_augmentation():
    """configs/data/landing_synth.yaml and LandingAugment() give the same jitter (label-exact, turned)."""
    import dataclasses

    import yaml

    from tests.conftest import REPO_ROOT

    cfg = yaml.safe_load((REPO_ROOT / "configs" / "data" / "landing_synth.yaml").read_text())["augment"]
    default = LandingAugment()
    for field in dataclasses.fields(LandingAugment):
        want = getattr(default, field.name)
        got = cfg[field.name]
        assert (tuple(got) if isinstance(want, tuple) else got) == want, field.name
    assert default.geometry == "camera" and default.rotation_deg > 0 and default.pan_tilt_deg > 0


def test_a_shard_renders_its_approaches_exactly_as_the_serial_run(tiny_landing_root, tmp_path):
    root = tmp_path / "shard"
    written = synthesize_approaches(str(root), shard=(1, 2), **TINY_LANDING_SYNTH)
    assert [p.name for p in written] == ["approach_001"]
    assert sorted(p.name for p in root.glob("approach_*")) == ["approach_001"]
    # The map comes from the base seed, not from the first approach this shard renders.
    serial_map = tiny_landing_root / "maps" / "airfield_temperate" / "world.json"
    assert (root / "maps" / "airfield_temperate" / "world.json").read_bytes() == serial_map.read_bytes()
    for name in ("poses.csv", "images/00003.png"):
        assert (root / "approach_001" / name).read_bytes() == (
            tiny_landing_root / "approach_001" / name
        ).read_bytes()
    with pytest.raises(ConfigError, match=r"shard=\[2, 2\]"):
        synthesize_approaches(str(root), shard=(2, 2), **TINY_LANDING_SYNTH)
