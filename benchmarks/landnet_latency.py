"""Parameters and CPU inference latency of LandNet per Table 5 embedding size, the ablations and PoseNet.

    nice -n 10 .venv/bin/python benchmarks/landnet_latency.py --size 224 224 --threads 1 [--onnx]

Times the PyTorch forward (eval, no grad, batch 1, median of ``--repeats`` after warm-up) and, with
``--onnx``, the exported graph in onnxruntime (the runtime path of `uavloc landing`).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from benchmarks._common import machine, print_table  # noqa: E402
from models.landnet import LandNet  # noqa: E402
from models.posenet import PoseNet  # noqa: E402


def variants(size: tuple[int, int]) -> dict[str, torch.nn.Module]:
    return {
        "LandNet 384/6 (Table 5)": LandNet(image_size=size, embed_dim=384, num_heads=6),
        "LandNet 576/9 (Table 5)": LandNet(image_size=size, embed_dim=576, num_heads=9),
        "LandNet 768/12 (Table 5, paper)": LandNet(image_size=size, embed_dim=768, num_heads=12),
        "LandNet 768/12 w/o FIB": LandNet(image_size=size, embed_dim=768, num_heads=12, fib=False),
        "LandNet 768/12 w/o ACFB": LandNet(image_size=size, embed_dim=768, num_heads=12, acfb=False),
        "PoseNet ResNet-34": PoseNet(image_size=size, backbone="resnet34"),
        "PoseNet ResNet-18": PoseNet(image_size=size, backbone="resnet18"),
    }


def median_ms(fn, repeats: int) -> float:
    fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=(224, 224), metavar=("H", "W"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=10)
    ap.add_argument(
        "--onnx", action="store_true", help="also export (TorchScript exporter) and time onnxruntime"
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    size = tuple(args.size)
    rows = []
    for name, net in variants(size).items():
        net.eval()
        x = torch.randn(1, 3, *size)
        with torch.no_grad():
            t_torch = median_ms(lambda net=net, x=x: net(x), args.repeats)
        row = [name, sum(p.numel() for p in net.parameters()) / 1e6, t_torch]
        if args.onnx:
            import onnxruntime as ort

            from export.onnx_export import export_onnx

            with tempfile.TemporaryDirectory() as tmp:
                path, _ = export_onnx(net, Path(tmp) / "m.onnx", dynamo=False)
                opts = ort.SessionOptions()
                opts.intra_op_num_threads = args.threads
                sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
                xn = x.numpy()
                row.append(median_ms(lambda s=sess, xn=xn: s.run(None, {"image": xn}), args.repeats))
        rows.append(row)
    header = ["model", "params (M)", "torch ms"] + (["onnxruntime ms"] if args.onnx else [])
    print_table(
        f"LandNet latency, batch 1, {size[0]}x{size[1]}, {args.threads} thread(s); {machine()}", header, rows
    )


if __name__ == "__main__":
    main()
