"""Mask R-CNN-lite vs torchvision's ResNet-50 FPN Mask R-CNN, same data and same training budget.

    python benchmarks/maskrcnn_compare.py --stage all        # generate, train, export, score, time
    python benchmarks/maskrcnn_compare.py --stage train --backbones mobilenet_v3_large_fpn resnet50_fpn
    python benchmarks/maskrcnn_compare.py --stage report     # score + latency of finished runs
    python benchmarks/maskrcnn_compare.py --stage train --backbones mobileone_s0_fpn_p2   # a named variant (+ P2 level)
    python benchmarks/maskrcnn_compare.py --stage latency --backbones mobileone_s0_fpn_p2_wide resnet50_fpn
    python benchmarks/maskrcnn_compare.py --stage speed --backbones mobileone_s1_fpn resnet50_fpn   # s per step
    python benchmarks/maskrcnn_compare.py --stage data --data data/bench/indoor_160_seed1 --rooms 6 --data-seed 1
    python benchmarks/maskrcnn_compare.py --stage heldout --heldout data/bench/indoor_160_seed1 --backbones ...

Stages: ``data`` writes the synthetic indoor rooms (`datasets.synth.indoor`) at ``--width x
--height``; ``train`` runs ``python -m train experiment=maskrcnn_synth`` once per backbone with the
same steps, batch and schedule (the ResNet-50 reference with torchvision's full heads: FPN 256,
box head 1024, four 256-channel mask convs; the lite ones with the config's lite heads);
``report`` exports each best checkpoint (``python -m export``), scores PyTorch and onnxruntime
segm/bbox mAP on the test rooms with pycocotools (the export parity by mAP), and times the ONNX
graph on the CPU at 640x480 (a re-export of the same weights with ``min_size 480, max_size 640``,
and with ``--graph-score-thresh 0.5`` the runtime's score cut inside the graph, for every model).
``heldout`` scores the report's ONNX graphs on every image of another data folder (rooms of
another generator seed, which neither training nor checkpoint selection saw). ``speed`` times training steps (data loading, forward, backward, SGD step) of each model in turn
on this machine, so that an equal wall-clock budget can be turned into epochs per model.
The goal of issue 8: lite segm mAP >= 90% of the reference at <= 1/3 of its ONNX CPU latency.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402

REFERENCE = "resnet50_fpn"
# torchvision's full Mask R-CNN heads (the reference's): FPN 256, box head 1024, four 256-ch mask convs.
FULL_HEADS = [
    "model.net.fpn_channels=256",
    "model.net.representation_size=1024",
    "model.net.mask_head_layers=[256,256,256,256]",
]
# Named variants of a backbone: (backbone, extra overrides). `_wide` isolates the backbone: the
# lite encoder under the reference's full heads.
VARIANTS = {
    "mobileone_s0_fpn_p2": ("mobileone_s0_fpn", ["model.net.fpn_min_stride=4"]),
    "mobileone_s0_fpn_p2_wide": ("mobileone_s0_fpn", ["model.net.fpn_min_stride=4", *FULL_HEADS]),
    # wider encoders with depthwise-separable FPN output and RPN convs (the stride-4 level's cost)
    "mobileone_s1_fpn_sep": ("mobileone_s1_fpn", ["model.net.separable_convs=true"]),
    "mobileone_s2_fpn_sep": ("mobileone_s2_fpn", ["model.net.separable_convs=true"]),
    # wider encoders with a narrower FPN (its dense 3x3 convs on the stride-4 level set the cost)
    "mobileone_s2_fpn_64": ("mobileone_s2_fpn", ["model.net.fpn_channels=64"]),
    "mobileone_s2_fpn_96": ("mobileone_s2_fpn", ["model.net.fpn_channels=96"]),
    "mobileone_s3_fpn_64": ("mobileone_s3_fpn", ["model.net.fpn_channels=64"]),
    # the reference's box head and four-conv mask head on S1's FPN 128: in a runtime graph
    # (export.inference.score_thresh=0.5) the mask head runs only on the kept detections
    "mobileone_s1_fpn_heads": (
        "mobileone_s1_fpn",
        ["model.net.representation_size=1024", "model.net.mask_head_layers=[256,256,256,256]"],
    ),
    # trained BN in the FPN, RPN conv and mask head (folded into the convs in the exported graph)
    "mobileone_s0_fpn_p2_bn": (
        "mobileone_s0_fpn",
        ["model.net.fpn_min_stride=4", "model.net.head_norm=batchnorm"],
    ),
    "mobileone_s1_fpn_bn": ("mobileone_s1_fpn", ["model.net.head_norm=batchnorm"]),
    # twice the recipe's learning rate: the from-scratch lite model's val mAP still climbs at the
    # last step, so at a fixed step budget a faster schedule may be what it lacks
    "mobileone_s1_fpn_lr04": ("mobileone_s1_fpn", ["model.optimizer.lr=0.04"]),
}


def _data_args(a) -> list[str]:
    return [
        f"data.annotations={a.data}/annotations.json",
        f"data.synth.rooms={a.rooms}",
        f"data.synth.width={a.width}",
        f"data.synth.height={a.height}",
        f"data.synth.fx={a.width * 386.0 / 640}",
        f"data.synth.fy={a.width * 386.0 / 640}",
        f"data.synth.mapping_seconds={a.seconds}",
        f"data.synth.min_mask_pixels={max(20, int(80 * a.width / 640))}",
        f"data.batch_size={a.batch}",
        f"data.eval_batch_size={a.batch}",
        "data.num_workers=0",
    ]


def _model_args(a, name: str) -> list[str]:
    backbone, extra = VARIANTS.get(name, (name, []))
    short = a.height
    args = extra + [
        f"model.net.backbone={backbone}",
        f"model.net.min_size={short}",
        f"model.net.max_size={a.width}",
        f"model.net.min_size_train=[{int(short * 0.85)},{short},{int(short * 1.15)}]",
        f"model.net.anchor_sizes={a.anchors}",
        f"model.net.rpn_post_nms_top_n_train={a.proposals}",
        f"model.net.box_batch_size_per_image={a.roi_batch}",
        f"model.scheduler.warmup_iters={a.warmup}",
    ]
    return args + (FULL_HEADS if backbone == REFERENCE else [])


def _logs(a, backbone: str) -> Path:
    """The run folder root of one model: ``--reference-logs`` for the reference when given (e.g. its
    10-epoch run beside lite runs of another length), else ``--logs``."""
    return Path(a.reference_logs if backbone == REFERENCE and a.reference_logs else a.logs)


def _run(cmd: list[str], log: Path) -> None:
    print("$", " ".join(cmd), flush=True)
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "1"}
    with open(log, "w") as handle:
        result = subprocess.run(cmd, cwd=ROOT, stdout=handle, stderr=subprocess.STDOUT, env=env)
    if result.returncode != 0:
        raise SystemExit(f"failed ({result.returncode}); see {log}")


def stage_data(a) -> None:
    from datasets.synth.indoor import IndoorConfig, write_indoor_dataset

    f = a.width * 386.0 / 640
    cfg = IndoorConfig(rooms=a.rooms, width=a.width, height=a.height, fx=f, fy=f, mapping_seconds=a.seconds,
                       min_mask_pixels=max(20, int(80 * a.width / 640)), seed=a.data_seed)  # fmt: skip
    start = time.perf_counter()
    write_indoor_dataset(a.data, cfg)
    print(f"data: {a.data} in {time.perf_counter() - start:.0f} s")


def _train_cmd(a, backbone: str) -> list[str]:
    cmd = [sys.executable, "-m", "train", "experiment=maskrcnn_synth", f"run_name=bench_{backbone}",
           f"paths.log_dir={_logs(a, backbone)}", "overwrite=true", "callbacks.progress_bar=null", f"seed={a.seed}",
           "++trainer.enable_progress_bar=false", *_data_args(a), *_model_args(a, backbone)]  # fmt: skip
    if a.max_time:  # equal wall-clock budget, all backbones trained side by side under the same load
        cmd += [f"++trainer.max_time={a.max_time}", "trainer.max_epochs=1000", "trainer.limit_val_batches=0",
                "callbacks.model_checkpoint=null", "model.scheduler.milestones=[1000,1001]",
                "callbacks.last_checkpoint.every_n_train_steps=10", "callbacks.last_checkpoint.every_n_epochs=null"]  # fmt: skip
    else:  # equal epochs with the 1x step schedule scaled to them
        cmd += [f"trainer.max_epochs={a.epochs}",
                f"model.scheduler.milestones=[{int(a.epochs * 2 / 3)},{int(a.epochs * 11 / 12)}]"]  # fmt: skip
    return ["nice", "-n", "10", *cmd]


def stage_train(a) -> None:
    for b in a.backbones:
        _logs(a, b).mkdir(parents=True, exist_ok=True)
    todo = [
        b
        for b in a.backbones
        if a.retrain or not (_logs(a, b) / "train" / f"bench_{b}" / "bench.json").is_file()
    ]
    env = {**os.environ, "PYTHONWARNINGS": "ignore", "HYDRA_FULL_ERROR": "1"}
    start = time.perf_counter()
    procs, elapsed = {}, {}
    for backbone in todo:
        started = time.perf_counter()
        print("$", " ".join(_train_cmd(a, backbone)), flush=True)
        log = open(_logs(a, backbone) / f"train_{backbone}.log", "w")
        procs[backbone] = subprocess.Popen(
            _train_cmd(a, backbone), cwd=ROOT, stdout=log, stderr=subprocess.STDOUT, env=env
        )
        if not a.max_time:  # sequential when the budget is epochs
            procs[backbone].wait()
            elapsed[backbone] = time.perf_counter() - started
    for backbone, proc in procs.items():
        if proc.wait() != 0:
            raise SystemExit(f"{backbone}: training failed; see {_logs(a, backbone)}/train_{backbone}.log")
        out = _logs(a, backbone) / "train" / f"bench_{backbone}"
        metrics = json.loads((out / "metrics.json").read_text())
        metrics["wall_s"] = elapsed.get(backbone, time.perf_counter() - start)  # parallel: the shared wall
        (out / "bench.json").write_text(json.dumps(metrics, indent=2))
        print(f"{backbone}: done, test segm mAP {metrics['metrics'].get('test/segm_mAP')}")


def onnx_map(onnx_path: Path, data: str | Path, heldout: bool = False) -> dict[str, float]:
    """segm/bbox mAP of the ONNX model (the runtime segmenter) on the test split of ``data`` (every
    image of it with ``heldout``); with ``heldout`` also ``segm_mAP/<room>`` per room (sequence)."""
    from datasets.instseg.coco_eval import coco_map, predictions_to_coco
    from datasets.instseg.datamodule import InstanceSegDataModule
    from uavloc.instseg.rgbd_io import read_rgb
    from uavloc.instseg.segmenter import InstanceSegmenter

    annotations = f"{data}/annotations.json"
    dm = InstanceSegDataModule(annotations=annotations, test_annotations=annotations if heldout else None,
                               split="test", num_workers=0)  # fmt: skip
    dm.setup()
    coco, indices = dm.coco("test"), dm._split["test"]
    seg = InstanceSegmenter(onnx_path, score_threshold=None)
    results: dict[str, list] = {}
    images: dict[str, list[int]] = {}
    for i in indices:
        rec = coco.images[int(i)]
        det = seg(read_rgb(rec.path))
        results.setdefault(rec.group, []).extend(
            predictions_to_coco(
                rec.image_id, det.boxes, det.labels + 1, det.scores, det.masks, coco.category_ids
            )
        )
        images.setdefault(rec.group, []).append(rec.image_id)
    every = [r for group in results.values() for r in group]
    metrics = coco_map(coco.ground_truth([i for ids in images.values() for i in ids]), every)
    if heldout:
        for group in sorted(images):
            metrics[f"segm_mAP/{group}"] = coco_map(coco.ground_truth(images[group]), results[group])[
                "segm_mAP"
            ]
    return metrics


def stage_heldout(a) -> None:
    """The report's ONNX graphs (``--stage report`` first) scored on every image of ``--heldout``:
    rooms none of the models saw, neither in training nor in checkpoint selection (e.g. written by
    ``--stage data --data-seed 1``). One 40-frame test room decides by about a hundredth (the seed
    spread); more rooms tell models apart, and the per-room column shows the spread."""
    graphs = {b: _logs(a, b) / "export" / f"bench_{b}.onnx" for b in a.backbones}
    for item in a.graphs:  # graphs of other --logs folders (e.g. longer runs), as NAME=PATH
        name, _, path = item.partition("=")
        graphs[name] = Path(path)
    summary = {}
    for name, onnx_path in graphs.items():
        if not onnx_path.is_file():
            print(f"{name}: {onnx_path} missing; run --stage report first")
            continue
        summary[name] = onnx_map(onnx_path, a.heldout, heldout=True)
    if not summary:
        return
    rooms = sorted(k.split("/", 1)[1] for k in next(iter(summary.values())) if k.startswith("segm_mAP/"))
    ref = summary.get(REFERENCE)
    rows = []
    for name, m in summary.items():
        of_ref = m["segm_mAP"] / max(ref["segm_mAP"], 1e-9) if ref else float("nan")
        rows.append([name, m["segm_mAP"], of_ref, m["segm_mAP50"], m["segm_mAP75"], m["bbox_mAP"],
                     *(m[f"segm_mAP/{r}"] for r in rooms)])  # fmt: skip
    print_table(
        f"Mask R-CNN (ONNX, onnxruntime) on the held-out rooms of {a.heldout} ({len(rooms)} rooms); "
        f"graphs of {', '.join(sorted({str(graphs[n].parent) for n in summary}))}; {machine()}",
        [
            "backbone",
            "segm mAP",
            f"of {REFERENCE}",
            "segm mAP50",
            "segm mAP75",
            "bbox mAP",
            *(f"segm {r}" for r in rooms),
        ],  # fmt: skip
        rows,
    )


def _export_640(task, a, backbone: str) -> Path:
    """The same weights re-exported with the 480/640 resize inside the graph (the timed graph)."""
    import copy

    from export.onnx_export import export_onnx

    net = copy.deepcopy(task.plain_net).eval()
    net.set_inference(min_size=480, max_size=640, score_thresh=a.graph_score_thresh)
    net.export_size = (480, 640)
    net.export_masks = a.export_masks
    suffix = ("" if a.export_masks == "roi" else "_image") + (
        "" if a.graph_score_thresh is None else f"_thresh{a.graph_score_thresh:g}"
    )
    path = _logs(a, backbone) / "export" / f"bench_{backbone}_640{suffix}.onnx"
    export_onnx(net, path)
    return path


def _latencies(paths: dict[str, Path], a) -> dict[str, dict[str, float]]:
    """Median ms of the runtime's whole call (`InstanceSegmenter`: graph, score >= 0.5, paste of the
    kept masks) on one real 640x480 TUM frame, the models timed in turn so that the box's drift
    hits all of them alike; plus the graph's detection count (the mask head runs on all of them)."""
    from uavloc.instseg.rgbd_io import read_rgb
    from uavloc.instseg.segmenter import InstanceSegmenter

    image = read_rgb(ROOT.parent / "shared" / "data" / "rgbd_frames" / "TUM_color.png")
    segmenters = {name: InstanceSegmenter(path, score_threshold=0.5, intra_op_threads=a.threads)
                  for name, path in paths.items()}  # fmt: skip
    x = (image.astype(np.float32) / 255.0).transpose(2, 0, 1)[None]
    graph_dets = {
        name: len(seg.model.run(image=x)["scores"]) for name, seg in segmenters.items()
    }  # + warm-up
    times: dict[str, list[float]] = {name: [] for name in paths}
    for _ in range(a.repeats):
        for name, seg in segmenters.items():
            start = time.perf_counter()
            seg(image)
            times[name].append((time.perf_counter() - start) * 1000)
    return {name: {"ms": float(np.median(times[name])), "MB": paths[name].stat().st_size / 1e6,
                   "graph_detections": graph_dets[name]} for name in paths}  # fmt: skip


def _speed_setup(a, backbone: str):
    """The model, its SGD optimizer and an endless iterator over the training batches of one run."""
    import itertools

    import torch
    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    from train.run import build_datamodule

    with initialize_config_dir(config_dir=str(ROOT / "configs"), version_base="1.3"):
        cfg = compose(
            "train", overrides=["experiment=maskrcnn_synth", *_data_args(a), *_model_args(a, backbone)]
        )
    datamodule = build_datamodule(cfg)
    datamodule.setup("fit")
    task = instantiate(cfg.model, _convert_="all")
    task.net.train()
    params = [p for p in task.parameters() if p.requires_grad]
    optimizer = torch.optim.SGD(
        params, lr=1e-4, momentum=0.9, weight_decay=float(cfg.model.optimizer.weight_decay)
    )
    batches = itertools.cycle(datamodule.train_dataloader())
    return task, params, optimizer, batches, float(cfg.trainer.gradient_clip_val)


def stage_speed(a) -> None:
    """Seconds per training step of each model, timed in turn (rounds of ``--speed-steps`` steps each,
    a few warm-up steps first), so that the box's drift hits every model alike. A small lr keeps the
    from-scratch models out of the loss spikes; the cost of a step does not depend on it."""
    import torch

    from train.tasks.instseg import _targets_for_model

    torch.manual_seed(a.seed)
    runs = {b: _speed_setup(a, b) for b in a.backbones}

    def steps(name: str, n: int) -> float:
        task, params, optimizer, batches, clip = runs[name]
        start = time.perf_counter()
        for _ in range(n):
            images, targets = next(batches)
            loss = sum(task.net(images, _targets_for_model(targets)).values())
            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, clip)
            optimizer.step()
        return time.perf_counter() - start

    for name in runs:
        steps(name, 3)  # warm-up: allocator, first-call paths
    seconds: dict[str, list[float]] = {name: [] for name in runs}
    for _ in range(a.speed_rounds):
        for name in runs:
            seconds[name].append(steps(name, a.speed_steps) / a.speed_steps)
    ref = float(np.median(seconds[REFERENCE])) if REFERENCE in seconds else None
    rows = []
    for name, values in seconds.items():
        s = float(np.median(values))
        ratio = (ref / s) if ref else float("nan")
        rows.append([name, s, min(values), max(values), ratio, a.epochs * ratio])
    print_table(
        f"Mask R-CNN training step (batch {a.batch}, {a.width}x{a.height}, data loading included), "
        f"median of {a.speed_rounds} rounds of {a.speed_steps} steps, {torch.get_num_threads()} thread(s); {machine()}",
        [
            "backbone",
            "s / step",
            "min",
            "max",
            f"steps per {REFERENCE} step",
            f"epochs in {REFERENCE}'s {a.epochs}-epoch time",
        ],
        rows,
    )


def stage_latency(a) -> None:
    """ONNX latency at 640x480 only, from each run's latest checkpoint (a run still training counts)."""
    from train.checkpoint import load_task

    paths = {}
    for backbone in a.backbones:
        ckpt = _logs(a, backbone) / "train" / f"bench_{backbone}" / "checkpoints" / "last.ckpt"
        if not ckpt.is_file():
            print(f"{backbone}: no checkpoint yet ({ckpt})")
            continue
        task, _ = load_task(str(ckpt), expected_family="maskrcnn")
        paths[backbone] = _export_640(task, a, backbone)
    lat = _latencies(paths, a)
    rows = [[name, v["ms"], v["graph_detections"], v["MB"]] for name, v in lat.items()]
    print_table(f"Mask R-CNN runtime latency at 640x480 ({a.export_masks} masks, graph score_thresh "
                f"{a.graph_score_thresh or 'as trained'}), {a.threads} thread(s), "
                f"latest checkpoints; {machine()}", ["backbone", "ms @640", "graph dets", "MB"], rows)  # fmt: skip


def stage_report(a) -> None:
    from train.checkpoint import load_task

    summary, paths = {}, {}
    for backbone in a.backbones:
        out = _logs(a, backbone) / "train" / f"bench_{backbone}"
        bench = json.loads((out / "bench.json").read_text()) if (out / "bench.json").is_file() else None
        if bench is None:
            print(f"{backbone}: not trained yet; run --stage train")
            continue
        ckpt = bench["best_checkpoint"] or str(out / "checkpoints" / "last.ckpt")
        task, _ = load_task(ckpt, expected_family="maskrcnn")
        onnx_path = _logs(a, backbone) / "export" / f"bench_{backbone}.onnx"
        cmd = [sys.executable, "-m", "export", "experiment=maskrcnn_synth", f"run_name=bench_{backbone}",
               f"paths.log_dir={_logs(a, backbone)}", f"ckpt_path={ckpt}", f"export.path={onnx_path}",
               *_data_args(a), *_model_args(a, backbone)]  # fmt: skip
        _run(cmd, _logs(a, backbone) / f"export_{backbone}.log")
        onnx_metrics = onnx_map(onnx_path, a.data)
        if a.latency:
            paths[backbone] = _export_640(task, a, backbone)
        m = bench["metrics"]
        summary[backbone] = {
            "segm_mAP": m.get("test/segm_mAP"), "segm_mAP50": m.get("test/segm_mAP50"),
            "bbox_mAP": m.get("test/bbox_mAP"), "onnx_segm_mAP": onnx_metrics["segm_mAP"],
            "onnx_bbox_mAP": onnx_metrics["bbox_mAP"], "latency_ms_640": float("nan"), "onnx_MB": float("nan"),
            "train_wall_s": bench["wall_s"],
        }  # fmt: skip
    for name, v in (_latencies(paths, a) if paths else {}).items():
        summary[name].update(latency_ms_640=v["ms"], onnx_MB=v["MB"])
    rows = [[name, *row.values()] for name, row in summary.items()]
    print_table(
        f"Mask R-CNN on synthetic indoor rooms ({a.width}x{a.height}, {a.epochs} epochs, batch {a.batch}); "
        f"runtime latency at 640x480 ({a.export_masks} masks, graph score_thresh {a.graph_score_thresh or 'as trained'}, "
        f"models timed in turn), {a.threads} thread(s); {machine()}",
        [
            "backbone",
            "segm mAP",
            "segm mAP50",
            "bbox mAP",
            "ONNX segm mAP",
            "ONNX bbox mAP",
            "ms @640",
            "MB",
            "train s",
        ],  # fmt: skip
        rows,
    )
    ref = summary.get(REFERENCE)
    for backbone, row in summary.items():
        if ref and backbone != REFERENCE:
            ratio_map = row["segm_mAP"] / max(ref["segm_mAP"], 1e-9)
            ratio_ms = row["latency_ms_640"] / ref["latency_ms_640"]
            print(f"{backbone}: segm mAP {ratio_map:.0%} of {REFERENCE} (goal >= 90%), "
                  f"latency {ratio_ms:.2f}x (goal <= 0.33x)")  # fmt: skip
    (Path(a.logs) / "compare.json").write_text(
        json.dumps({"machine": machine(), "args": vars(a), "rows": summary}, indent=2)
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--stage", choices=["data", "train", "report", "latency", "speed", "heldout", "all"], default="all"
    )
    p.add_argument(
        "--backbones", nargs="+", help=f"backbones or named variants ({', '.join(VARIANTS)})",
        default=["mobilenet_v3_large_fpn", "mobileone_s0_fpn", REFERENCE],
    )  # fmt: skip
    p.add_argument("--data", default=str(ROOT / "data" / "bench" / "indoor_160"))
    p.add_argument("--logs", default=str(ROOT / "logs" / "bench_maskrcnn"))
    p.add_argument(
        "--reference-logs", default=None,
        help=f"run folder root of {REFERENCE} when not --logs (e.g. lite runs of another epoch count)",
    )  # fmt: skip
    p.add_argument("--rooms", type=int, default=8)
    p.add_argument(
        "--data-seed", type=int, default=0,
        help="--stage data: the generator's seed (another seed = other rooms, e.g. a held-out set)",
    )  # fmt: skip
    p.add_argument("--seconds", type=float, default=8.0)
    p.add_argument("--width", type=int, default=160)
    p.add_argument("--height", type=int, default=120)
    p.add_argument("--anchors", default="[16,32,64,128,256]")
    p.add_argument("--proposals", type=int, default=200)
    p.add_argument("--roi-batch", type=int, default=128)
    p.add_argument("--warmup", type=int, default=50)
    p.add_argument("--epochs", type=int, default=6)
    p.add_argument("--batch", type=int, default=4)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--retrain", action="store_true")
    p.add_argument(
        "--export-masks", choices=["roi", "image"], default="roi",
        help="masks of the timed graph: roi = pasted by the runtime for kept detections; image = in-graph (torchvision)",
    )  # fmt: skip
    p.add_argument(
        "--no-latency", dest="latency", action="store_false", help="skip the 640x480 re-export timing"
    )
    p.add_argument(
        "--graph-score-thresh", type=float, default=None,
        help="timed graphs exported with export.inference.score_thresh (0.5 = the runtime's: same "
             "detections, the mask head only on the kept ones); default: as trained (0.05)",
    )  # fmt: skip
    p.add_argument(
        "--max-time", default="", help="equal wall budget DD:HH:MM:SS, trained in parallel (else --epochs)"
    )
    p.add_argument("--heldout", help="--stage heldout: a data folder of rooms no model saw")
    p.add_argument(
        "--graphs", nargs="*", default=[], metavar="NAME=ONNX",
        help="--stage heldout: more graphs to score beside the --backbones of --logs",
    )  # fmt: skip
    p.add_argument("--speed-steps", type=int, default=10, help="--stage speed: steps per round")
    p.add_argument("--speed-rounds", type=int, default=3, help="--stage speed: rounds per model")
    a = p.parse_args()
    if a.stage in ("data", "all"):
        stage_data(a)
    if a.stage in ("train", "all"):
        stage_train(a)
    if a.stage in ("report", "all"):
        stage_report(a)
    if a.stage == "latency":
        stage_latency(a)
    if a.stage == "speed":
        stage_speed(a)
    if a.stage == "heldout":
        if not a.heldout:
            raise SystemExit(
                "--stage heldout needs --heldout <data folder> (write one with --stage data --data-seed 1)"
            )
        stage_heldout(a)


if __name__ == "__main__":
    main()
