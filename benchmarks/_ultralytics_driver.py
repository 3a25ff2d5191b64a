"""Run by the Ultralytics benchmark environment only (never imported by the project): train YOLOv8n from
scratch, predict the test images at COCO settings, export ONNX. Arguments: one JSON object (argv[1]).

Predictions are written twice, both through Ultralytics' own ``predict`` (its letterbox, its NMS): one
class per box (``predictions``) and multi-label (``predictions_multi_label``: its NMS with
``multi_label=True``, what its own validator scores mAP with). With ``"weights"`` in the arguments it
only adds the multi-label boxes of those weights to ``out`` (re-scoring an earlier run).

Offline by construction: YOLO_OFFLINE=1, the model built from the packaged ``yolov8n.yaml``
(``pretrained=False``), ``amp=False``, ``plots=False``; a TTF font copied to ``$YOLO_CONFIG_DIR/Arial.ttf``.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("YOLO_OFFLINE", "1")


def _write_atomic(path: Path, text: str) -> None:
    """Temp file + rename (this environment cannot import the project's ``uavloc.io_atomic``)."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def predict(weights: str, test_list: str, image_size: int, multi_label: bool) -> list[dict]:
    """Every test image's boxes at conf 0.001, IoU 0.7, 300 per image."""
    from ultralytics import YOLO
    from ultralytics.utils import ops

    trained = YOLO(weights)
    plain = ops.non_max_suppression
    if multi_label:  # its predictor passes no multi_label; its validator passes True
        ops.non_max_suppression = lambda *a, **k: plain(*a, **{"multi_label": True, **k})
    preds = []
    try:
        for line in Path(test_list).read_text().splitlines():
            image = line.strip()
            if not image:
                continue
            r = trained.predict(
                image, imgsz=image_size, conf=0.001, iou=0.7, max_det=300, verbose=False, device="cpu"
            )[0]
            b = r.boxes
            for xyxy, c, s in zip(b.xyxy.tolist(), b.cls.tolist(), b.conf.tolist()):
                preds.append({"image": image, "class": int(c), "box": xyxy, "score": float(s)})
    finally:
        ops.non_max_suppression = plain
    return preds


def main() -> None:
    args = json.loads(sys.argv[1])
    import numpy as np

    if not hasattr(np, "trapz"):  # numpy 2 removed it; Ultralytics 8.3.40's AP integration calls it
        setattr(np, "trapz", np.trapezoid)  # noqa: B010
    from ultralytics import YOLO

    if args.get("weights"):  # re-score: add the multi-label boxes (the one-class ones are already there)
        out = json.loads(Path(args["out"]).read_text())
        out["predictions_multi_label"] = predict(args["weights"], args["test_list"], args["image_size"], True)
        _write_atomic(Path(args["out"]), json.dumps(out))
        return
    model_yaml = "yolov8n.yaml"
    if args.get("width"):  # YOLOv8n depth with another width (the same shape as ours at that width)
        import yaml
        from ultralytics.utils import ROOT

        spec = yaml.safe_load((ROOT / "cfg" / "models" / "v8" / "yolov8.yaml").read_text())
        spec["scales"] = {"n": [0.33, float(args["width"]), 1024]}
        Path(args["project"]).mkdir(parents=True, exist_ok=True)
        model_yaml = str(Path(args["project"]) / "yolov8n.yaml")  # the 'n' in the name selects the scale
        Path(model_yaml).write_text(yaml.safe_dump(spec))
    model = YOLO(model_yaml)
    start = time.perf_counter()
    model.train(
        data=args["data"], epochs=args["epochs"], imgsz=args["image_size"], batch=args["batch"],
        workers=args["workers"], pretrained=False, amp=False, plots=False, device="cpu",
        project=args["project"], name="train", exist_ok=True, close_mosaic=args["close_mosaic"], seed=int(args.get("seed", 0)),
        optimizer=args.get("optimizer", "auto"), val=bool(args.get("val", True)), verbose=False,
    )  # fmt: skip
    train_s = time.perf_counter() - start
    best = Path(model.trainer.best if Path(model.trainer.best).is_file() else model.trainer.last)
    preds = predict(str(best), args["test_list"], args["image_size"], multi_label=False)
    preds_multi = predict(str(best), args["test_list"], args["image_size"], multi_label=True)
    trained = YOLO(str(best))
    # opset 18: torch 2.14's exporter writes 18 and cannot down-convert Split to 17.
    onnx_path = trained.export(
        format="onnx", imgsz=args["image_size"], dynamic=False, simplify=False, opset=18
    )
    out = {
        "train_seconds": train_s,
        "epochs": args["epochs"],
        "best": str(best),
        "onnx": str(onnx_path),
        "predictions": preds,
        "predictions_multi_label": preds_multi,
    }
    _write_atomic(Path(args["out"]), json.dumps(out))


if __name__ == "__main__":
    main()
