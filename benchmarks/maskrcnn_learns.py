"""Does Mask R-CNN-lite learn? Fit a small net to a few synthetic indoor frames and score them (COCO mAP).

    python benchmarks/maskrcnn_learns.py [--frames 8] [--steps 300] [--max-minutes 10]

A sanity check of the training path (losses, targets, schedule, evaluation) that fits a CPU in
minutes: it measures memorisation of the training frames, not generalisation. Uses the benchmark
data of `maskrcnn_compare.py` (generated if missing) and the same code as `python -m train`:
`datasets.instseg` batches, `MaskRCNNLite`, SGD with warm-up, `coco_map` on the same frames.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from datasets.instseg.coco_eval import coco_map, encode_masks, predictions_to_coco  # noqa: E402
from datasets.instseg.datamodule import InstanceSegDataModule  # noqa: E402
from models.maskrcnn_lite import MaskRCNNLite  # noqa: E402


def evaluate(net, images, targets, n_classes):
    net.eval()
    results, anns, ims = [], [], []
    with torch.no_grad():
        outs = net(images)
    for img, t, o in zip(images, targets, outs):
        iid = int(t["image_id"])
        o = {k: v.numpy() for k, v in o.items()}
        results += predictions_to_coco(
            iid, o["boxes"], o["labels"], o["scores"], o["masks"], range(1, n_classes + 1)
        )
        for rle, b, lab, area in zip(
            encode_masks(t["masks"].numpy()), t["boxes"].numpy(), t["labels"].numpy(), t["area"].numpy()
        ):
            x1, y1, x2, y2 = (float(v) for v in b)
            anns.append({"image_id": iid, "category_id": int(lab), "bbox": [x1, y1, x2 - x1, y2 - y1],
                         "segmentation": rle, "area": float(area), "iscrowd": 0})  # fmt: skip
        ims.append({"id": iid, "height": img.shape[1], "width": img.shape[2]})
    gt = {
        "images": ims,
        "annotations": anns,
        "categories": [{"id": k + 1, "name": str(k)} for k in range(n_classes)],
    }
    net.train()
    return coco_map(gt, results)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", default=str(ROOT / "data" / "bench" / "indoor_160" / "annotations.json"))
    p.add_argument("--frames", type=int, default=8)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--max-minutes", type=float, default=10.0)
    p.add_argument("--lr", type=float, default=0.02)
    p.add_argument("--backbone", default="mobileone_s0_fpn")
    a = p.parse_args()
    torch.manual_seed(0)
    dm = InstanceSegDataModule(annotations=a.data, num_workers=0, synthesize_if_missing=True,
                               synth=dict(rooms=8, width=160, height=120, fx=96.5, fy=96.5, mapping_seconds=8.0,
                                          min_mask_pixels=20))  # fmt: skip
    dm.setup()
    ds = dm.dataset("train")
    images, targets = ds.__getitems__(list(range(0, len(ds), max(len(ds) // a.frames, 1)))[: a.frames])
    n = len(dm.class_names)
    net = MaskRCNNLite(class_names=dm.class_names, backbone=a.backbone, min_size=120, max_size=160,
                       anchor_sizes=(16, 32, 64, 128, 256), rpn_post_nms_top_n_train=200, box_batch_size_per_image=128)  # fmt: skip
    params = [q for q in net.parameters() if q.requires_grad]
    opt = torch.optim.SGD(params, lr=a.lr, momentum=0.9, weight_decay=5e-4)
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda s: min(1.0, 0.001 + s / 50))
    before = evaluate(net, images, targets, n)
    start, step, losses = time.perf_counter(), 0, []
    tg = [{k: t[k] for k in ("boxes", "labels", "masks")} for t in targets]
    while step < a.steps and time.perf_counter() - start < 60 * a.max_minutes:
        idx = np.random.default_rng(step).choice(len(images), 2, replace=False)
        loss_dict = net([images[i] for i in idx], [tg[i] for i in idx])
        loss = sum(loss_dict.values())
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(params, 10.0)
        opt.step()
        sched.step()
        losses.append([float(loss.detach()), float(loss_dict["loss_mask"].detach())])
        step += 1
    wall = time.perf_counter() - start
    after = evaluate(net, images, targets, n)
    first, last = np.mean(losses[:10], 0), np.mean(losses[-10:], 0)
    print_table(
        f"Mask R-CNN-lite ({a.backbone}) fitting {len(images)} synthetic 160x120 frames: {step} steps of batch 2 "
        f"in {wall:.0f} s; {machine()}",
        ["", "loss", "loss_mask", "bbox mAP50", "segm mAP50", "segm mAP"],
        [
            [
                "before / first 10 steps",
                first[0],
                first[1],
                before["bbox_mAP50"],
                before["segm_mAP50"],
                before["segm_mAP"],
            ],
            [
                "after / last 10 steps",
                last[0],
                last[1],
                after["bbox_mAP50"],
                after["segm_mAP50"],
                after["segm_mAP"],
            ],
        ],  # fmt: skip
    )


if __name__ == "__main__":
    main()
