"""Synthetic RGB-D indoor rooms: files, rates, classes, and geometry consistent with depth + pose."""

from __future__ import annotations

import json

import numpy as np
from pycocotools import mask as mask_utils

from datasets.synth.indoor import CLASSES, IndoorConfig, write_indoor_dataset
from uavloc.instseg.rgbd_io import read_depth_png, read_intrinsics, read_poses, read_rgb


def test_layout_rates_and_classes(tiny_indoor_root):
    manifest = json.loads((tiny_indoor_root / "manifest.json").read_text())
    assert manifest["class_names"] == CLASSES and len(manifest["flights"]) == 6
    coco = json.loads((tiny_indoor_root / "annotations.json").read_text())
    assert [c["name"] for c in coco["categories"]] == CLASSES
    assert len({i["id"] for i in coco["images"]}) == len(coco["images"]) == 3 * (5 + 3)
    assert len({a["id"] for a in coco["annotations"]}) == len(coco["annotations"])
    seen = {a["category_id"] for a in coco["annotations"]}
    assert {CLASSES.index(c) + 1 for c in ("Building", "Box", "People")} <= seen
    for kind, hz in (("mapping", 5.0), ("testing", 30.0)):
        stamps, names, T = read_poses(tiny_indoor_root / f"room000_{kind}" / "poses.csv")
        np.testing.assert_allclose(np.diff(stamps), 1.0 / hz, atol=1e-6)
        np.testing.assert_allclose(
            T[:, :3, :3].transpose(0, 2, 1) @ T[:, :3, :3], np.tile(np.eye(3), (len(T), 1, 1)), atol=1e-6
        )
        assert (tiny_indoor_root / f"room000_{kind}" / "rgb" / f"{names[-1]}.png").is_file()


def test_depth_and_pose_put_walls_on_the_walls(tiny_indoor_root):
    seq = tiny_indoor_root / "room001_mapping"
    intr = read_intrinsics(seq / "intrinsics.json")
    assert intr.depth_scale == 1000.0 and intr.camera.width == 160
    _, names, T_wc = read_poses(seq / "poses.csv")
    coco = json.loads((seq / "annotations.json").read_text())
    building = CLASSES.index("Building") + 1
    K = intr.K
    checked = 0
    for k, name in enumerate(names):
        image = next(i for i in coco["images"] if i["file_name"].endswith(f"rgb/{name}.png"))
        depth = read_depth_png(seq / "depth" / f"{name}.png", intr.depth_scale)
        assert read_rgb(seq / "rgb" / f"{name}.png").shape == (120, 160, 3)
        assert depth.dtype == np.float32 and depth.max() < 20.0 and (depth > 0).mean() > 0.9
        for ann in coco["annotations"]:
            if ann["image_id"] != image["id"] or ann["category_id"] != building or ann["area"] < 200:
                continue
            mask = mask_utils.decode(ann["segmentation"]).astype(bool)
            v, u = np.nonzero(mask & (depth > 0))
            z = depth[v, u].astype(np.float64)
            pc = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], 1)
            pw = pc @ T_wc[k, :3, :3].T + T_wc[k, :3, 3]
            # a wall is a plane x = 0, x = L, y = 0 or y = L; pillars are 0.4 m boxes (skip those)
            dist = np.min(np.abs(np.stack([pw[:, 0], pw[:, 0] - 10, pw[:, 1], pw[:, 1] - 10])), axis=0)
            if np.median(dist) < 0.1:
                # within 4 sigma of the depth noise (2 mm/m^2 z^2) + mm quantisation and edge pixels
                assert np.mean(dist < 4 * 0.002 * z**2 + 0.02) > 0.95
                checked += 1
            assert pw[:, 2].min() > -0.2 and pw[:, 2].max() < 4.2  # inside floor..ceiling
    assert checked >= 3


def test_deterministic(tmp_path):
    cfg = IndoorConfig(rooms=1, width=64, height=48, fx=38.6, fy=38.6, mapping_seconds=0.4, min_mask_pixels=5)
    a = write_indoor_dataset(tmp_path / "a", cfg)
    b = write_indoor_dataset(tmp_path / "b", cfg)
    assert (a / "annotations.json").read_bytes() == (b / "annotations.json").read_bytes()
    assert (a / "room000_mapping" / "depth" / "000001.png").read_bytes() == (
        b / "room000_mapping" / "depth" / "000001.png"
    ).read_bytes()
    # resumable: a finished flight is not rendered again
    stamp = (a / "room000_mapping" / "done.json").stat().st_mtime_ns
    write_indoor_dataset(a, cfg)
    assert (a / "room000_mapping" / "done.json").stat().st_mtime_ns == stamp


def test_cli_shards_and_merge(tmp_path):
    from datasets.synth.__main__ import main

    args = ["indoor", "--out", str(tmp_path / "d"), "--rooms", "2", "--mapping-seconds", "0.4", "--width", "64",
            "--height", "48"]  # fmt: skip
    assert main([*args, "--shard", "0/2"]) == 0 and main([*args, "--shard", "1/2"]) == 0
    assert main(["indoor", "--out", str(tmp_path / "d"), "--merge"]) == 0
    coco = json.loads((tmp_path / "d" / "annotations.json").read_text())
    assert {i["sequence"] for i in coco["images"]} == {"room000", "room001"} and len(coco["images"]) == 4
    assert main([*args, "--shard", "2/2"]) == 2  # a one-line error, not a traceback
