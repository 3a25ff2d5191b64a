"""Our detector vs Ultralytics YOLOv8n, both from scratch on the same Halmstad frames, same size and epochs,
both scored by the same pycocotools code (``uavloc.detect.evaluate``) on the same held-out clips.

    python benchmarks/detect_vs_ultralytics.py --modality IR --images-per-split 320 --epochs 4 \
        --ultralytics-python /tmp/ultra_venv/bin/python

Ultralytics runs in its own environment (``--ultralytics-python``) through ``_ultralytics_driver.py``;
nothing here imports it. Ours trains with ``python -m train experiment=detect_halmstad`` (P3-P5, the
YOLOv8n shape, so that its ONNX latency equals YOLOv8n's; ``--p2`` adds the stride-4 level), exports
with ``python -m export`` and is run through ``uavloc.detect.Detector``. Both predict at conf 0.001,
NMS IoU 0.7, 300 boxes (COCO protocol). Each model is scored twice, each through its own runtime
(ours ``Detector``, Ultralytics its ``predict``): one class per box (the JSON's ``metrics``) and
multi-label, every class over the threshold, as YOLO validators score mAP (``metrics_multi_label``).
``metrics_same_decode``: Ultralytics' ONNX through our square letterbox and ``uavloc.detect.decode``, one
class per box, which shows how much its scores depend on its own (rectangular) letterbox. With
``--skip-ours --skip-ultralytics`` an earlier run is re-scored (our ONNX, Ultralytics' weights; its
multi-label boxes are predicted then if missing). Results: a table on stdout and a JSON under logs/bench/.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import onnxruntime as ort

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import machine, print_table  # noqa: E402
from benchmarks.detect_latency import onnx_latency_ms  # noqa: E402
from uavloc.io_atomic import write_text_atomic  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BUCKETS = ("tiny", "small", "medium", "large", "coco_small")


def ultralytics_onnx_detections(
    session: ort.InferenceSession, image: np.ndarray, size: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Ultralytics' exported ONNX (output [1, 4 + C, A]: xywh px, class probabilities) through our
    square letterbox and ``uavloc.detect.decode``, one class per box."""
    from uavloc.detect import decode
    from uavloc.detect.preprocess import letterbox, to_nchw_float

    padded, lb = letterbox(image, size, 32, auto=False, pad_value=114)
    out = session.run(None, {session.get_inputs()[0].name: to_nchw_float([padded])})[0][0].T  # [A, 4 + C]
    xy, wh = out[:, :2], out[:, 2:4]
    boxes = np.concatenate([xy - wh / 2, xy + wh / 2], 1)
    b, s, c = decode(boxes, out[:, 4:], 0.001, 0.7, 300)
    return lb.boxes_to_image(b), s, c


def _predict_ultralytics(args: argparse.Namespace, bench: Path, ultra_json: Path, env: dict) -> None:
    """Re-score an earlier Ultralytics run: its weights predict the test list again, both protocols."""
    weights = json.loads(ultra_json.read_text())["best"]
    driver_args = {
        "weights": weights, "test_list": str(bench / "test.txt"), "image_size": args.image_size, "out": str(ultra_json)
    }  # fmt: skip
    _run(
        [
            args.ultralytics_python,
            str(REPO / "benchmarks" / "_ultralytics_driver.py"),
            json.dumps(driver_args),
        ],
        {**env, "YOLO_OFFLINE": "1", "YOLO_CONFIG_DIR": str(_ultralytics_config(bench))},
    )


def _ultralytics_config(bench: Path) -> Path:
    """Ultralytics' config folder, with a local TTF font as its ``Arial.ttf`` (it would download one)."""
    config_dir = bench / "ultralytics_config"
    config_dir.mkdir(exist_ok=True)
    font = next(Path("/usr/share/fonts").rglob("*.ttf"), None)
    if font is not None and not (config_dir / "Arial.ttf").is_file():
        shutil.copy(font, config_dir / "Arial.ttf")
    return config_dir


def _run(cmd: list[str], env: dict | None = None) -> float:
    print("+", " ".join(cmd), flush=True)
    start = time.perf_counter()
    subprocess.run(cmd, cwd=REPO, check=True, env={**os.environ, **(env or {})})
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--modality", default="IR", choices=["IR", "V"])
    p.add_argument("--frame-step", type=int, default=5)
    p.add_argument("--images-per-split", type=int, default=320)
    p.add_argument("--epochs", type=int, default=4)
    p.add_argument("--close-mosaic", type=int, default=1)
    p.add_argument("--image-size", type=int, default=320)
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--p2", action="store_true", help="our model with the stride-4 level")
    p.add_argument("--ultralytics-python", help="python of the environment with ultralytics installed")
    p.add_argument("--skip-ours", action="store_true", help="reuse an existing run of ours")
    p.add_argument("--skip-ultralytics", action="store_true", help="reuse an existing Ultralytics result")
    p.add_argument("--threads", type=int, default=1, help="onnxruntime threads for latency")
    p.add_argument("--tag", default="", help="suffix of the run and output folder names")
    p.add_argument(
        "--ultralytics-no-val", action="store_true", help="skip Ultralytics' per-epoch val (last weights)"
    )
    p.add_argument(
        "--width", type=float, default=None, help="width multiple of both models (default: n = 0.25)"
    )
    p.add_argument(
        "--ours-run", default=None, help="run name of ours (default bench_ours_<modality>[_p2]<tag>)"
    )
    p.add_argument("--ours-overrides", nargs="*", default=[], help="extra key=value for our training run")
    p.add_argument(
        "--seed", type=int, default=None,
        help="training seed of both runs (default: ours the config's 42, Ultralytics its 0)",
    )  # fmt: skip
    args = p.parse_args()

    from datasets.detect.datamodule import DetectDataModule
    from datasets.detect.records import read_image_rgb
    from uavloc.detect import Detector
    from uavloc.detect.evaluate import coco_map

    name = args.ours_run or f"bench_ours_{args.modality}" + ("_p2" if args.p2 else "") + args.tag
    root = REPO / "data" / "halmstad" / f"{args.modality}_step{args.frame_step}"
    bench = REPO / "logs" / "bench" / f"detect_vs_ultralytics_{args.modality}{args.tag}"
    bench.mkdir(parents=True, exist_ok=True)
    common = [
        "experiment=detect_halmstad", f"run_name={name}", f"data.source.modality={args.modality}",
        f"data.source.frame_step={args.frame_step}", f"data.max_images_per_split={args.images_per_split}",
        f"data.image_size={args.image_size}",
    ]  # fmt: skip
    env = {"OMP_NUM_THREADS": "1"}  # faster than 2 contended threads on the shared CPU
    # A re-scored run keeps the training time and arguments its first run recorded.
    previous = (
        json.loads((bench / "results.json").read_text()) if (bench / "results.json").is_file() else None
    )
    previous = previous if args.skip_ours else None
    ours_train_s = previous["results"]["ours"].get("train_seconds") if previous else None
    if not args.skip_ours:
        ours_train_s = _run(
            [sys.executable, "-m", "train", *common, f"model.net.p2={str(args.p2).lower()}",
             f"trainer.max_epochs={args.epochs}", f"data.augment.close_mosaic={args.close_mosaic}",
             f"data.batch_size={args.batch}", f"data.num_workers={args.workers}", "model.warmup_epochs=0.5",
             "model.warmup_min_steps=10", "overwrite=true", "test=false", "callbacks.progress_bar=null",
             *([f"model.net.width_multiple={args.width}"] if args.width else []),
             *([f"seed={args.seed}"] if args.seed is not None else []), *args.ours_overrides],
            env,
        )  # fmt: skip

    # The exact frames our run used, as Ultralytics list files.
    dm = DetectDataModule(str(root), image_size=args.image_size, max_images_per_split=args.images_per_split)
    splits = {s: dm.records(s) for s in ("train", "val", "test")}
    for s, rs in splits.items():
        (bench / f"{s}.txt").write_text("".join(f"{r.image}\n" for r in rs))
    names = dm.class_names
    (bench / "data.yaml").write_text(
        f"path: {root}\ntrain: {bench / 'train.txt'}\nval: {bench / 'val.txt'}\ntest: {bench / 'test.txt'}\n"
        + "names:\n"
        + "".join(f"  {i}: {n}\n" for i, n in enumerate(names))
    )
    ultra_json = bench / "ultralytics.json"
    if args.ultralytics_python and not args.skip_ultralytics:
        config_dir = _ultralytics_config(bench)
        driver_args = {
            "data": str(bench / "data.yaml"), "epochs": args.epochs, "image_size": args.image_size, "batch": args.batch,
            "workers": args.workers, "project": str(bench / "ultralytics_runs"), "close_mosaic": args.close_mosaic,
            "test_list": str(bench / "test.txt"), "out": str(ultra_json), "width": args.width,
            "val": not args.ultralytics_no_val, "seed": 0 if args.seed is None else args.seed,
        }  # fmt: skip
        _run(
            [
                args.ultralytics_python,
                str(REPO / "benchmarks" / "_ultralytics_driver.py"),
                json.dumps(driver_args),
            ],
            {**env, "YOLO_OFFLINE": "1", "YOLO_CONFIG_DIR": str(config_dir)},
        )

    ours_onnx = REPO / "logs" / "export" / name / f"{name}.onnx"
    if not (args.skip_ours and ours_onnx.is_file()):
        _run([sys.executable, "-m", "export", *common, "ckpt_path=best"], env)

    # Ground truth and predictions on the held-out clips, scored by the same code.
    test = splits["test"]
    image_ids = {str(r.image): i + 1 for i, r in enumerate(test)}
    gt = np.array(
        [[image_ids[str(r.image)], c, *b] for r in test for b, c in zip(r.boxes, r.classes)]
    ).reshape(-1, 6)

    def score(rows: list) -> dict:
        metrics = coco_map(gt, np.array(rows).reshape(-1, 7), image_ids.values(), names)
        metrics.pop("_pr_curves", None)
        return metrics

    images = {str(r.image): read_image_rgb(r.image) for r in test}
    ours = {}
    detector = Detector(
        ours_onnx, conf_threshold=0.001, iou_threshold=0.7, max_detections=300, threads=args.threads
    )
    for multi in (False, True):
        detector.multi_label = multi  # one session, both decodes
        rows = []
        for path, image in images.items():
            d = detector.detect(image)
            rows += [[image_ids[path], c, *b, s] for b, s, c in zip(d.boxes_xyxy, d.scores, d.classes)]
        ours[multi] = score(rows)
    results = {
        "ours": {
            "metrics": ours[False],
            "metrics_multi_label": ours[True],
            "latency_ms": onnx_latency_ms(ours_onnx, args.image_size, args.threads, 50),
            "train_seconds": ours_train_s,
        }
    }
    if ultra_json.is_file() and args.ultralytics_python:
        if "predictions_multi_label" not in json.loads(ultra_json.read_text()):
            _predict_ultralytics(args, bench, ultra_json, env)
    if ultra_json.is_file():
        u = json.loads(ultra_json.read_text())

        def ultra_rows(key: str) -> list:
            return [
                [image_ids[q["image"]], q["class"], *q["box"], q["score"]]
                for q in u.get(key, [])
                if q["image"] in image_ids
            ]

        options = ort.SessionOptions()
        options.intra_op_num_threads = args.threads
        session = ort.InferenceSession(u["onnx"], options, providers=["CPUExecutionProvider"])
        same_rows = []
        for path, image in images.items():
            b, s, c = ultralytics_onnx_detections(session, image, args.image_size)
            same_rows += [[image_ids[path], ci, *bi, si] for bi, si, ci in zip(b, s, c)]
        results["ultralytics_yolov8n"] = {
            "metrics": score(ultra_rows("predictions")),
            **(
                {"metrics_multi_label": score(ultra_rows("predictions_multi_label"))}
                if "predictions_multi_label" in u
                else {}
            ),
            "metrics_same_decode": score(same_rows),
            "latency_ms": onnx_latency_ms(u["onnx"], args.image_size, args.threads, 50),
            "train_seconds": u["train_seconds"],
        }
    table = []
    protocols = {
        "metrics": "one class per box",
        "metrics_same_decode": "one class per box, our decode",
        "metrics_multi_label": "multi-label",
    }
    for label, res in results.items():
        per_epoch = res["train_seconds"] / args.epochs if res["train_seconds"] else float("nan")
        for key in (k for k in protocols if k in res):
            m = res[key]
            table.append(
                [
                    label,
                    protocols[key],
                    m["mAP50"],
                    m["mAP50_95"],
                    *[m.get(f"mAP50_95/size_{b}", float("nan")) for b in BUCKETS],
                    res["latency_ms"],
                    per_epoch,
                ]
            )
    print_table(
        f"Halmstad {args.modality}, held-out clips ({len(test)} frames, {len(gt)} targets), {args.epochs} epochs on "
        f"{len(splits['train'])} frames at {args.image_size} px from scratch ({machine()})",
        [
            "model",
            "scoring",
            "mAP50",
            "mAP50-95",
            *[f"mAP50-95 {b}" for b in BUCKETS],
            f"ONNX ms ({args.threads} thr)",
            "train s/epoch",
        ],
        table,
    )

    def no_nan(metrics: dict) -> dict:
        return {m: (None if isinstance(x, float) and np.isnan(x) else x) for m, x in metrics.items()}

    clean = {
        k: {f: (no_nan(x) if f.startswith("metrics") else x) for f, x in v.items()}
        for k, v in results.items()
    }
    write_text_atomic(
        bench / "results.json",
        json.dumps(
            {
                "args": vars(args),
                **({"first_run_args": previous.get("first_run_args", previous["args"])} if previous else {}),
                "machine": machine(),
                "results": clean,
            },
            indent=2,
        ),
    )
    print(f"-> {bench / 'results.json'}")


if __name__ == "__main__":
    main()
