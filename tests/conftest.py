"""Shared fixtures: the repo root, the real samples, tiny configs and a runner for the CLIs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO_ROOT.parent / "shared" / "data"

# Keyword arguments of a SegMap network small enough to export and run in well under a second.
TINY_SEGMAP_NET = dict(
    n_classes=5,
    voxels=(8, 8, 4),
    conv_channels=(4, 8, 8),
    dense_units=32,
    descriptor_dim=16,
    decoder_channels=4,
)

# A SegMap network and data set small enough for a CPU training step in well under a second.
TINY_SEGMAP = [
    "model.net.voxels=[8,8,4]",
    "model.net.conv_channels=[4,8,8]",
    "model.net.dense_units=32",
    "model.net.descriptor_dim=16",
    "model.net.decoder_channels=4",
    "data.synth.n_objects=24",
    "data.synth.views=4",
    "data.synth.dense_samples=3000",
    "data.synth.points_max=400",
    "data.batch_size=16",
    "data.eval_batch_size=32",
    "data.num_workers=0",
    "trainer.log_every_n_steps=1",
    "callbacks.progress_bar=null",
]


def run_module(module: str, *args: str, cwd: Path = REPO_ROOT, timeout: float = 300, env: dict | None = None):
    """Run ``python -m module args`` as a user would; returns the CompletedProcess."""
    full_env = {**os.environ, "PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "0", **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=full_env,
    )


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_data() -> Path:
    if not SHARED_DATA.is_dir():
        pytest.fail(f"the real sample data is missing at {SHARED_DATA}; it must sit beside the checkout")
    return SHARED_DATA


@pytest.fixture(scope="session")
def tiny_segment_root(tmp_path_factory) -> Path:
    """A small synthetic segment database in the segmappy layout, generated once per session."""
    from datasets.segmap.synth import SynthConfig, write_synth_segments

    root = tmp_path_factory.mktemp("segments") / "tiny"
    write_synth_segments(root, SynthConfig(n_objects=24, views=4, dense_samples=3000, points_max=400))
    return root


# A PiLoT network, its LM and data small enough for one CPU step in seconds.
TINY_PILOT = [
    "data.image_size=[128,96]",
    "model.net.net.export_size=[96,128]",
    "model.net.n_anchors=64",
    "model.net.yaw_offsets_deg=[0,-3,3]",
    "model.net.pitch_offsets_deg=[0]",
    "data.batch_size=2",
    "data.eval_batch_size=2",
    "data.num_workers=0",
    "trainer.log_every_n_steps=1",
    "callbacks.progress_bar=null",
]


@pytest.fixture(scope="session")
def tiny_world_root(tmp_path_factory) -> Path:
    """Three small synthetic regions (one per split) with three 128x96 frames each."""
    from datasets.synth.generate import run_world, world_job

    root = tmp_path_factory.mktemp("world") / "tiny"
    job = world_job(
        str(root), regions="swiss_midland,iowa_grid,tuscany", conditions="sunny", altitudes_m=(200,), frames=3,
        width=128, height=96, map_size_m=512, dsm_res_m=4.0, ortho_res_m=1.0, vehicles=1, people=0,
    )  # fmt: skip
    run_world(job, log=lambda *a, **k: None)
    return root


# LandNet / PoseNet: a network and approach set small enough for one CPU step in seconds.
TINY_LANDNET_NET = dict(
    image_size=(64, 64), stem_channels=8, cnn_width=8, stage_blocks=(1, 1, 1, 1), embed_dim=16, num_heads=2,
    head_hidden=16,
)  # fmt: skip
TINY_LANDNET = [
    "model.net.stem_channels=8",
    "model.net.cnn_width=8",
    "model.net.stage_blocks=[1,1,1,1]",
    "model.net.embed_dim=16",
    "model.net.num_heads=2",
    "model.net.head_hidden=16",
]
TINY_POSENET = ["model.net.backbone=resnet18", "model.net.head_hidden=16"]
TINY_LANDING = [
    "data.image_size=[64,64]",
    "data.batch_size=2",
    "data.eval_batch_size=4",
    "data.num_workers=0",
    "data.split_fractions=[0.34,0.33,0.33]",
    "trainer.log_every_n_steps=1",
    "callbacks.progress_bar=null",
]


# Three 4-frame 80x64 runway approaches on a small airfield map (`synthesize_approaches` keywords).
TINY_LANDING_SYNTH = dict(
    approaches=3, frames=4, width=80, height=64, start_ft=120.0, align_ft=60.0, ir_every=3, log=None,
    world={"size_m": [2048.0, 512.0], "dsm_res_m": 4.0, "ortho": {"res_m": 2.0, "band_rows": 128, "margin_m": 32}},
)  # fmt: skip


@pytest.fixture(scope="session")
def tiny_landing_root(tmp_path_factory) -> Path:
    """Three 4-frame 80x64 runway approaches (one per split) on a small airfield map."""
    from datasets.landing.dataset import synthesize_approaches

    root = tmp_path_factory.mktemp("landing") / "tiny"
    synthesize_approaches(str(root), **TINY_LANDING_SYNTH)
    return root


# A YOLO detector and detection data small enough for one CPU step in about a second.
TINY_DETECT = [
    "data.image_size=64",
    "model.net.width_multiple=0.125",
    "model.net.p2=false",
    "data.batch_size=4",
    "data.eval_batch_size=4",
    "data.num_workers=0",
    "trainer.log_every_n_steps=1",
    "callbacks.progress_bar=null",
]


@pytest.fixture(scope="session")
def tiny_detect_synth_root(tmp_path_factory) -> Path:
    """Twelve 2-frame 96x80 synthetic aerial-target sequences (sky only), YOLO + COCO."""
    from datasets.synth.aerial_targets import AerialTargetsConfig, write_aerial_targets

    root = tmp_path_factory.mktemp("aerial") / "tiny"
    config = AerialTargetsConfig(
        sequences=12, frames_per_sequence=2, width=96, height=80, terrain_frames=0, size_px=(4, 20)
    )
    return write_aerial_targets(root, config)


@pytest.fixture(scope="session")
def tiny_halmstad_root(tmp_path_factory, shared_data) -> Path:
    """Three IR clips per class of the real Halmstad set, two frames each, converted to YOLO + COCO."""
    from datasets.detect.halmstad import HalmstadJob, convert_halmstad

    root = tmp_path_factory.mktemp("halmstad") / "IR"
    job = HalmstadJob(
        str(shared_data / "halmstad"),
        str(root),
        modality="IR",
        frame_step=40,
        max_frames_per_clip=2,
        max_clips_per_class=3,
    )
    return convert_halmstad(job)


# A Mask R-CNN-lite network small enough for a CPU step in about a second (any backbone).
TINY_MASKRCNN_NET = dict(
    fpn_channels=32,
    min_size=96,
    max_size=128,
    rpn_pre_nms_top_n_train=64,
    rpn_post_nms_top_n_train=32,
    rpn_pre_nms_top_n_test=32,
    rpn_post_nms_top_n_test=16,
    rpn_batch_size_per_image=32,
    box_batch_size_per_image=32,
    representation_size=64,
    mask_head_layers=(16,),
    box_detections_per_img=8,
    export_size=(72, 96),
)
INDOOR_CLASSES = ["Box", "Building", "Computer", "Table", "Chair", "People", "Other"]


def tiny_maskrcnn_that_detects(**net):
    """An untrained tiny Mask R-CNN-lite that always finds something: box regressors zeroed (boxes =
    anchors) and mask logits set to fill each box, so there are segments to extract."""
    import torch

    from models.maskrcnn_lite import MaskRCNNLite

    torch.manual_seed(0)
    model = MaskRCNNLite(class_names=INDOOR_CLASSES, **{**TINY_MASKRCNN_NET, **net})
    for layer in (model.detector.rpn.head.bbox_pred, model.detector.roi_heads.box_predictor.bbox_pred):
        torch.nn.init.zeros_(layer.weight)
        torch.nn.init.zeros_(layer.bias)
    logits = model.detector.roi_heads.mask_predictor.mask_fcn_logits
    torch.nn.init.zeros_(logits.weight)
    torch.nn.init.constant_(logits.bias, 4.0)
    return model


TINY_MASKRCNN = [
    *(
        f"model.net.{k}={list(v) if isinstance(v, tuple) else v}".replace(" ", "")
        for k, v in TINY_MASKRCNN_NET.items()
    ),
    "model.net.min_size_train=[80,96]",
    "model.scheduler.warmup_iters=2",
    "data.batch_size=2",
    "data.eval_batch_size=2",
    "data.num_workers=0",
    "trainer.log_every_n_steps=1",
    "callbacks.progress_bar=null",
]


@pytest.fixture(scope="session")
def tiny_indoor_root(tmp_path_factory) -> Path:
    """Three synthetic indoor rooms, one 1 s mapping flight (5 frames) and 0.1 s of 30 Hz testing, 160x120."""
    from datasets.synth.indoor import IndoorConfig, write_indoor_dataset

    root = tmp_path_factory.mktemp("indoor") / "tiny"
    config = IndoorConfig(rooms=3, width=160, height=120, fx=96.5, fy=96.5, mapping_seconds=1.0,
                          testing_seconds=0.1, min_mask_pixels=20)  # fmt: skip
    return write_indoor_dataset(root, config)
