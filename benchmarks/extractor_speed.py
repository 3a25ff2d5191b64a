"""PiLoT extractor latency alone (onnxruntime, CPU): float vs int8 copies, per size and thread count.

    python benchmarks/extractor_speed.py --model logs/export/pilot128/pilot128.onnx \
        logs/export/pilot128/pilot128_int8.onnx [--sizes 256x192 256x256 512x512] [--threads 1 2] \
        [--images data/synth/synthcity6_test/sequences]

Median of 10 runs after 3 warm-ups on a real frame (the first image found under ``--images``), one
image per run, through ``uavloc.localization.extractor.FeatureExtractor``. For a second model the
table adds its per-level feature cosine to the first one on the same frame.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.localization.extractor import FeatureExtractor  # noqa: E402
from uavloc.quantize import calibration_images, feature_agreement  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", nargs="+", required=True, help="first = the reference for the cosine")
    parser.add_argument("--sizes", nargs="+", default=["256x192", "256x256", "512x512"])
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--images", default=str(ROOT / "data/synth/synthcity6_test/sequences"))
    parser.add_argument("--runs", type=int, default=10)
    args = parser.parse_args()
    frame = calibration_images([args.images], width=512, count=1)[0]
    import cv2

    rows = []
    for size in args.sizes:
        w, h = (int(v) for v in size.split("x"))
        image = np.ascontiguousarray(cv2.resize(frame, (w, h), interpolation=cv2.INTER_AREA))
        for path in args.model:
            agreement = feature_agreement(args.model[0], path, [image])
            cos = [agreement[name] for name in sorted(agreement) if name.startswith("features")]
            for threads in args.threads:
                ex = FeatureExtractor(path, intra_op_threads=threads)
                for _ in range(3):
                    ex([image])
                times = []
                for _ in range(args.runs):
                    t = time.perf_counter()
                    ex([image])
                    times.append(time.perf_counter() - t)
                rows.append([size, Path(path).name, threads, 1e3 * float(np.median(times)),
                             " / ".join(f"{c:.3f}" for c in cos)])  # fmt: skip
    print_table(
        f"PiLoT extractor alone ({machine()})",
        [
            "image",
            "model",
            "threads",
            "ms / image",
            "feature cosine to the first model (coarse / mid / fine)",
        ],
        rows,
    )


if __name__ == "__main__":
    main()
