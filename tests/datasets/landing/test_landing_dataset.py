"""LandNet samples: runway-frame labels vs the aircraft data, split by approach, augmentation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from datasets.landing.augment import LandingAugment
from datasets.landing.dataset import IMAGE_MEAN, IMAGE_STD, LandingDataModule, LandingFrames
from datasets.landing.sequence import LandingSequence
from uavloc.errors import ConfigError, DataError
from uavloc.geometry import quat_to_matrix
from uavloc.landing.pose import aircraft_T_rb, to_wgs84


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
    aug = LandingAugment()
    a = aug(img, (80, 64), np.random.default_rng(5))
    b = aug(img, (80, 64), np.random.default_rng(5))
    assert np.array_equal(a, b) and a.shape == (64, 80, 3) and 0 <= a.min() and a.max() <= 1
    off = LandingAugment(
        rotation_deg=0, crop_scale=(1, 1), brightness=0, contrast=0, saturation=0, grey_p=0, fog_p=0
    )
    same = off(img, (80, 64), np.random.default_rng(1))
    assert np.allclose(same, img / 255.0, atol=1e-6)  # an identity warp
    grey = LandingAugment(grey_p=1.0, fog_p=0.0)(img, (80, 64), np.random.default_rng(2))
    assert np.array_equal(grey[..., 0], grey[..., 2])
    # a pure rotation by r degrees moves a corner-offset point by r about the centre (cv2 reference)
    M = LandingAugment(rotation_deg=10, crop_scale=(1, 1)).affine(80, 64, 80, 64, np.random.default_rng(3))
    angle = np.degrees(np.arctan2(M[1, 0], M[0, 0]))
    R = cv2.getRotationMatrix2D((39.5, 31.5), -angle, 1.0)
    assert np.allclose(M, R, atol=1e-9)
