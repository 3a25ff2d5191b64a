"""SegMap descriptor vs the eigenvalue baseline on segments never seen in training.

    python benchmarks/segmap_quality.py --model logs/export/demo/demo.onnx [--real-only|--synth-only]

Synthetic: the test split of the data the model was trained on (rebuilt from the training config
stored in the ONNX file), every observation described by the runtime (onnxruntime, no torch).
Real: segments cut from the real TUM RGB-D and NYU depth frames in ../shared/data/rgbd_frames by
the plane-removal + Euclidean-clustering segmenter; each real segment is re-observed 6 times by
partial cuts, point drop, rotation about z and 5 mm noise (the real frames are single views), and
both descriptors are scored on the same re-observations.

"AUC gain" is CNN/eigen - 1; "error-area reduction" is 1 - (1-AUC_cnn)/(1-AUC_eigen), which stays
meaningful when the baseline's AUC is already high.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from benchmarks._common import machine, print_table  # noqa: E402
from uavloc.metrics.retrieval import pair_roc_auc, retrieval_topk, standardize  # noqa: E402
from uavloc.model import read_metadata  # noqa: E402
from uavloc.segments.descriptor import SegmentDescriber  # noqa: E402
from uavloc.segments.eigen_features import eigen_features  # noqa: E402
from uavloc.segments.segmappy_io import SegmentSet  # noqa: E402


def score(
    name: str, describer: SegmentDescriber, segments: SegmentSet, ids: np.ndarray
) -> list[list[object]]:
    """Rows (data, descriptor, AUC, 1-AUC, top-1, top-5) for the CNN and the eigenvalue features, plus gains."""
    cnn = describer.describe(segments)
    eigen = standardize(
        np.nan_to_num(eigen_features(segments.points, segments.seg_index(), segments.n_segments))
    )
    rows, aucs = [], {}
    for label, emb in (("SegMap CNN (ONNX)", cnn), ("eigenvalue features", eigen)):
        auc = pair_roc_auc(emb, ids)
        topk = retrieval_topk(emb, ids, (1, 5))
        aucs[label] = auc
        rows.append([name, label, auc, 1 - auc, topk[1], topk[5]])
    a, b = aucs["SegMap CNN (ONNX)"], aucs["eigenvalue features"]
    rows.append(
        [
            name,
            f"AUC gain {a / b - 1:+.1%}, error-area reduction {1 - (1 - a) / (1 - b):+.1%}",
            "",
            "",
            "",
            "",
        ]
    )
    return rows


def synthetic_test_split(config: dict) -> tuple[SegmentSet, np.ndarray, str]:
    """The test observations of the run's own data (same root, fractions and seed as training)."""
    from datasets.segmap.datamodule import SegmentDataModule

    data = config["data"]
    dm = SegmentDataModule(
        root=data["root"],
        synthesize_if_missing=data.get("synthesize_if_missing", False),
        synth=data.get("synth"),
        min_observations=data.get("min_observations", 2),
        use_matches=data.get("use_matches", True),
        split_fractions=data.get("split_fractions", (0.7, 0.15, 0.15)),
        split_seed=data.get("split_seed", 0),
        num_workers=0,
    )
    dm.setup()
    observations = dm._split["test"]
    return dm._segments.select(observations), dm._identity[observations], data["root"]


def real_reobserved(views: int = 6, seed: int = 0) -> tuple[SegmentSet, np.ndarray, str]:
    """Segments of the real TUM + NYU frames, each re-observed ``views`` times."""
    from datasets.segmap.augment import AugmentConfig, augment_batch
    from datasets.segmap.rgbd import NYU_DEPTH_K, TUM_K, read_depth_png, read_nyu_depth, segment_depth_image

    frames = ROOT.parent / "shared" / "data" / "rgbd_frames"
    clouds = []
    for depth, K in (
        (read_depth_png(frames / "TUM_depth.png"), TUM_K),
        (read_nyu_depth(frames / "NYU_depth.pgm"), NYU_DEPTH_K),
    ):
        seg, _ = segment_depth_image(depth, K)
        # Camera frame (x right, y down, z forward) -> gravity-aligned (x right, y forward, z up).
        clouds.append(
            SegmentSet(seg.points[:, [0, 2, 1]] * [1, 1, -1], seg.offsets, seg.segment_ids, seg.duplicate_ids)
        )
    points = [p for c in clouds for p in c.segments()]
    rng = np.random.default_rng(seed)
    config = AugmentConfig(
        drop_min=0.0, drop_max=0.3, cut_min=0.1, cut_max=0.4, cut_probability=0.7, jitter_sigma_m=0.005
    )
    repeated = [p for p in points for _ in range(views)]
    flat = np.concatenate(repeated)
    index = np.repeat(np.arange(len(repeated)), [len(p) for p in repeated])
    flat, index = augment_batch(flat, index, rng, config, len(repeated))
    counts = np.bincount(index, minlength=len(repeated))
    ids = np.repeat(np.arange(len(points)), views)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    order = np.argsort(index, kind="stable")
    seg = SegmentSet(flat[order], offsets, ids, np.tile(np.arange(views), len(points)))
    return seg, ids, f"{len(points)} real segments (TUM + NYU) x {views} re-observations"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", required=True, help="segmap .onnx from python -m export")
    parser.add_argument("--synth-only", action="store_true")
    parser.add_argument("--real-only", action="store_true")
    args = parser.parse_args()
    describer = SegmentDescriber(args.model)
    config = yaml.safe_load(read_metadata(args.model).config_yaml or "{}") or {}
    rows = []
    if not args.real_only:
        segments, ids, root = synthetic_test_split(config)
        rows += score(
            f"synthetic test split ({len(np.unique(ids))} unseen segments, {len(ids)} obs.)",
            describer,
            segments,
            ids,
        )
        print(f"synthetic data: {root}")
    if not args.synth_only:
        segments, ids, what = real_reobserved()
        rows += score(what, describer, segments, ids)
    print_table(
        f"SegMap descriptor quality on unseen segments ({Path(args.model).name}; {machine()})",
        ["data", "descriptor", "ROC AUC", "1 - AUC", "top-1", "top-5"],
        rows,
    )


if __name__ == "__main__":
    main()
