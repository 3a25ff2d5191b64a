"""Where an exported Mask R-CNN spends its onnxruntime CPU time: kernel time per module of the graph.

    python benchmarks/maskrcnn_profile.py logs/bench_maskrcnn/export/bench_mobileone_s1_fpn_640.onnx [more.onnx]

One real 640x480 TUM colour frame, ``--runs`` profiled runs after a warm-up, onnxruntime's
profiler. Node names from the TorchScript exporter carry the module path
(``/detector/backbone/fpn/...``): kernel time is summed per ``--depth`` path components after
``detector``. Nodes
without a module path (the exporter's ``Loop`` of torchvision's in-graph mask paste and the
``Concat`` of its results, NMS, shape ops) are listed by op type.
"""

from __future__ import annotations

import argparse
import collections
import json
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine  # noqa: E402


def graph_input(path: Path, image: np.ndarray, shrink: bool) -> np.ndarray:
    """The [1, 3, H, W] float input the runtime gives the graph: shrunk to its test size first when
    ``shrink`` (as `InstanceSegmenter` does by default), else the whole frame."""
    from uavloc.instseg.segmenter import InstanceSegmenter

    small, _ = InstanceSegmenter(path, resize_outside=shrink)._shrunk(image)
    return np.ascontiguousarray(small.transpose(2, 0, 1)[None])


def profile(
    path: Path, image: np.ndarray, runs: int, threads: int, depth: int, shrink: bool = True
) -> tuple[dict[str, float], int]:
    """Per-group kernel ms per run, and the graph's detection count on the image."""
    import onnxruntime as ort

    options = ort.SessionOptions()
    options.intra_op_num_threads = threads
    x = graph_input(path, image, shrink)
    with tempfile.TemporaryDirectory() as tmp:
        options.enable_profiling = True
        options.profile_file_prefix = os.path.join(tmp, "prof")
        session = ort.InferenceSession(str(path), options, providers=["CPUExecutionProvider"])
        n_det = len(session.run(["scores"], {"image": x})[0])  # the warm-up, dropped below
        for _ in range(runs):
            session.run(None, {"image": x})
        events = json.loads(Path(session.end_profiling()).read_text())
    groups: collections.Counter = collections.Counter()
    runs_seen = [e for e in events if e.get("cat") == "Session" and e["name"] == "model_run"]
    start_run = runs_seen[1]["ts"] if len(runs_seen) > 1 else 0  # skip the warm-up's kernels
    for e in events:
        if e.get("cat") != "Node" or not e["name"].endswith("_kernel_time") or e["ts"] < start_run:
            continue
        name = e["name"][: -len("_kernel_time")].removeprefix("fused ")  # onnxruntime's fused nodes
        parts = [p for p in name.split("/") if p]
        parts = parts[1:] if parts[:1] == ["detector"] else parts  # the roi graph's names lack it
        key = "/".join(parts[:depth]) if name.startswith("/") else f"op:{e['args'].get('op_name', '?')}"
        groups[key] += e["dur"] / 1000.0
    return {k: v / runs for k, v in groups.most_common()}, n_det


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("models", nargs="+", type=Path)
    p.add_argument(
        "--image", type=Path, default=ROOT.parent / "shared" / "data" / "rgbd_frames" / "TUM_color.png"
    )
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--depth", type=int, default=2, help="module path components per group")
    p.add_argument("--top", type=int, default=14)
    p.add_argument(
        "--in-graph-resize",
        action="store_true",
        help="feed the whole frame (the graph resizes inside) instead of the runtime's shrunk image",
    )
    a = p.parse_args()
    from uavloc.instseg.rgbd_io import read_rgb

    image = read_rgb(a.image)
    print(f"onnxruntime kernel time per run, {a.image.name} {image.shape[1]}x{image.shape[0]}, "
          f"{a.threads} thread(s), {'in-graph resize' if a.in_graph_resize else 'shrunk by the runtime'}; {machine()}")  # fmt: skip
    for path in a.models:
        groups, n_det = profile(path, image, a.runs, a.threads, a.depth, shrink=not a.in_graph_resize)
        total = sum(groups.values())
        print(f"\n{path.name}: {total:.1f} ms of kernels, {n_det} detections out of the graph")
        for key, ms in list(groups.items())[: a.top]:
            print(f"  {ms:8.1f} ms  {ms / total:5.1%}  {key}")


if __name__ == "__main__":
    main()
