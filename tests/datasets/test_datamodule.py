"""Group splits, the epoch-seeded sampler, identities from matches, and train/runtime grid identity."""

from __future__ import annotations

import numpy as np
import pytest

from datasets.datamodule import split_groups
from datasets.samplers import EpochSampler, split_keys
from datasets.segmap.datamodule import SegmentDataModule, identities
from uavloc.errors import ConfigError, DataError
from uavloc.segments.segmappy_io import SegmentSet


def test_split_groups_is_disjoint_complete_and_deterministic():
    groups = np.repeat(np.arange(40), 5)
    a = split_groups(groups, (0.6, 0.2, 0.2), seed=1)
    b = split_groups(groups[::-1], (0.6, 0.2, 0.2), seed=1)  # order of the items does not matter
    assert all(np.array_equal(a[k], b[k]) for k in a)
    union = np.concatenate(list(a.values()))
    assert sorted(union) == list(range(40)) and len(set(union)) == 40
    assert (len(a["train"]), len(a["val"]), len(a["test"])) == (24, 8, 8)
    assert not np.array_equal(split_groups(groups, (0.6, 0.2, 0.2), seed=2)["test"], a["test"])
    with pytest.raises(ConfigError, match="split_fractions"):
        split_groups(groups, (0.5, 0.2, 0.2))


def test_epoch_sampler_shards_evenly_and_reshuffles_by_epoch():
    n = 23
    ranks = [EpochSampler(n, shuffle=True, seed=5, num_replicas=2, rank=r) for r in range(2)]
    for s in ranks:
        s.set_epoch(3)
    keys = [np.array(list(s)) for s in ranks]
    assert len(keys[0]) == len(keys[1]) == 12
    epoch, index = split_keys(np.concatenate(keys), n)
    assert np.all(epoch == 3) and set(index) == set(range(n))  # every item, one padded repeat
    again = EpochSampler(n, shuffle=True, seed=5, num_replicas=2, rank=0)
    again.set_epoch(3)
    assert list(again) == list(keys[0])
    again.set_epoch(4)
    assert list(split_keys(np.array(list(again)), n)[1]) != list(split_keys(keys[0], n)[1])
    ordered = EpochSampler(n, shuffle=False, num_replicas=1, rank=0)
    assert list(ordered) == list(range(n))


def test_identities_merge_matched_segment_ids():
    seg = SegmentSet.from_list(
        [np.zeros((3, 3))] * 6,
        segment_ids=np.array([5, 5, 7, 8, 9, 9]),
        duplicate_ids=np.array([0, 1, 0, 0, 0, 1]),
        matches=[np.array([7, 9]), np.array([9, 8])],
    )
    assert identities(seg).tolist() == [5, 5, 7, 7, 7, 7]
    assert identities(seg, use_matches=False).tolist() == [5, 5, 7, 8, 9, 9]


def test_datamodule_splits_by_identity_and_counts_classes(tiny_segment_root):
    dm = SegmentDataModule(
        root=str(tiny_segment_root), batch_size=8, num_workers=0, split_fractions=(0.5, 0.25, 0.25)
    )
    dm.setup()
    ids = {name: set(dm._identity[dm._split[name]]) for name in ("train", "val", "test")}
    assert ids["train"] and ids["val"] and ids["test"]
    assert (
        not (ids["train"] & ids["val"])
        and not (ids["train"] & ids["test"])
        and not (ids["val"] & ids["test"])
    )
    assert dm.num_classes == len(ids["train"])
    assert dm.model_overrides() == {"net.n_classes": dm.num_classes, "net.voxels": [32, 32, 16]}
    batch = next(iter(dm.train_dataloader()))
    assert batch["voxels"].shape == (8, 1, 32, 32, 16) and batch["target"].max() < dm.num_classes
    test_batch = next(iter(dm.test_dataloader()))
    assert "eigen" in test_batch and "target" not in test_batch


def test_training_batches_equal_the_runtime_grids(tiny_segment_root, tmp_path):
    """Without augmentation, the training pipeline and the runtime voxelise identically."""
    import torch

    from export import export_onnx
    from models import create_model
    from uavloc.segments.descriptor import SegmentDescriber

    dm = SegmentDataModule(root=str(tiny_segment_root), voxels=(16, 16, 8), center="mean", num_workers=0)
    dataset = dm.dataset("test")
    batch = dataset.__getitems__(list(range(len(dataset))))
    net = create_model("segmap_cnn", n_classes=3, voxels=(16, 16, 8), conv_channels=(4, 4, 4), dense_units=8)
    path, _ = export_onnx(net.eval(), tmp_path / "m.onnx", dynamo=False)
    describer = SegmentDescriber(path)
    subset = dm._segments.select(dataset.observations)
    grids, scales = describer.prepare(subset.points, subset.offsets)
    np.testing.assert_array_equal(grids, batch["voxels"].numpy())
    np.testing.assert_array_equal(scales, batch["scales"].numpy())
    with torch.no_grad():
        want = net.describe(batch["voxels"], batch["scales"]).numpy()
    np.testing.assert_allclose(describer.describe(subset), want, rtol=1e-4, atol=1e-5)


def test_augmentation_is_a_function_of_seed_epoch_and_index(tiny_segment_root):
    dm = SegmentDataModule(root=str(tiny_segment_root), augment={"drop_max": 0.2}, num_workers=0, seed=3)
    dataset = dm.dataset("train")
    n = len(dataset)
    same = [dataset.__getitems__([1, 2, 3])["voxels"] for _ in range(2)]
    assert np.array_equal(same[0], same[1])
    other_epoch = dataset.__getitems__([n + 1, n + 2, n + 3])["voxels"]
    assert not np.array_equal(same[0], other_epoch)


def test_missing_folder_is_a_one_line_error(tmp_path):
    dm = SegmentDataModule(root=str(tmp_path / "nothing"))
    with pytest.raises(DataError, match="python -m datasets.synth segments --out"):
        dm.setup()
