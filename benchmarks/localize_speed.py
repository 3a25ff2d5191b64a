"""End-to-end speed of the runtime tracker (render process | reference, query, solve threads), per stage.

    python benchmarks/localize_speed.py --model logs/export/<run>/<run>.onnx \
        --sequence data/synth/square512/sequences/<seq> [--widths 256 512] [--frames 60] \
        [--reference-every 1 6] [--query-workers 2] [--render-in-thread]

Reports frames/s over the whole flight (``fps``: start-up, cold-start frame included) and once
running (``steady fps``: first pose out to last), and the median per-stage times: render and
reference features (over rendered references only), query features, JNGO, target lifting, and how
long the solver waited for its inputs. Per-stage times overlap (threads) and include contention.
The issue's goal on this CPU: >= 15 fps at 256x256 and >= 5 fps at 512x512; the paper reports 25+
fps on a Jetson Orin (GPU). Accuracy of the same run is printed too (it depends on the model).
``--query-workers 0 --render-in-thread --reference-every 1`` is the pipeline before the speed work.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.localization.extractor import FeatureExtractor  # noqa: E402
from uavloc.localization.flight import FlightConfig  # noqa: E402
from uavloc.localization.pipeline import localize_sequence  # noqa: E402

STAGES = ("render_ms", "extract_ref_ms", "extract_query_ms", "lm_ms", "targets_ms", "wait_ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True)
    parser.add_argument("--sequence", required=True)
    parser.add_argument("--widths", type=int, nargs="+", default=[256, 512])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--threads", type=int, default=None, help="onnxruntime intra-op threads")
    parser.add_argument("--n-anchors", type=int, default=None)
    parser.add_argument(
        "--reference-every", type=int, nargs="+", default=[1], help="FlightConfig values to time"
    )
    parser.add_argument(
        "--query-workers", type=int, default=2, help="query-feature threads (0 = in the solver)"
    )
    parser.add_argument(
        "--render-in-thread", action="store_true", help="render in a thread, not a child process"
    )
    args = parser.parse_args()
    extractor = FeatureExtractor(args.model, intra_op_threads=args.threads)
    rows = []
    for width, every in [(w, e) for w in args.widths for e in args.reference_every]:
        localizer = {} if args.n_anchors is None else {"n_anchors": args.n_anchors}
        result = localize_sequence(
            extractor, args.sequence, width=width, max_frames=args.frames, localizer=localizer, plots=False,
            flight=FlightConfig(reference_every=every, query_workers=args.query_workers),
            render_process=not args.render_in_thread,
        )  # fmt: skip
        m = result.metrics
        t = m["median_timings_ms"]
        rows.append([f"{result.camera.width}x{result.camera.height}", every, m["references_rendered"], m["frames"], m["fps"], m["steady_fps"],
                     *[t.get(k, float("nan")) for k in STAGES], m.get("median_translation_m", float("nan")),
                     m["completeness"]])  # fmt: skip
    print_table(
        f"Runtime tracker, dual thread ({machine()}); {Path(args.sequence).name}",
        [
            "image",
            "reference every",
            "frames rendered",
            "frames",
            "fps",
            "steady fps",
            "render ms",
            "ref features ms",
            "query features ms",
            "JNGO ms",
            "targets ms",
            "wait for render ms",
            "median t err (m)",
            "completeness",
        ],  # fmt: skip
        rows,
    )


if __name__ == "__main__":
    main()
