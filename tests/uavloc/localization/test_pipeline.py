"""Reading a flight for the tracker: damaged frames become flagged rows, target files are validated."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from uavloc.errors import DataError
from uavloc.geometry import LocalFrame
from uavloc.localization.pipeline import TargetObservations, read_target_file, sequence_frames
from uavloc.sequence import Sequence, find_sequences


def test_corrupt_and_missing_frames_are_flagged_not_fatal(tiny_world_root, tmp_path):
    src = find_sequences(tiny_world_root)[0]
    seq_dir = tmp_path / src.name
    shutil.copytree(src, seq_dir)
    seq = Sequence.open(seq_dir)
    (seq.image_path(seq.names[1])).write_bytes(b"not an image")
    seq.image_path(seq.names[2]).unlink()
    with pytest.raises(DataError, match="missing image"):
        Sequence.open(seq_dir)  # training refuses a damaged sequence ...
    flight = Sequence.open(seq_dir, check_files=False)  # ... the runtime flies over it
    frames = sequence_frames(flight, TargetObservations(), fps=10.0)  # decoded on use, not here
    read = [f.read() for f in frames]
    assert [image is None for image, _ in read] == [False, True, True]
    assert "unreadable" in read[1][1] and "image unreadable or missing" in read[2][1]
    assert read[0][0].shape == (96, 128, 3) and read[0][1] == ""


def test_target_file_layouts_and_errors(tmp_path):
    frame = LocalFrame.from_deg(47.0, 8.0, 500.0)
    path = tmp_path / "targets.txt"
    path.write_text(
        "# name id u v\na.png 3 10.5 20 8.0001 47.0002 510\na.png 4 1 2\nb.png 3 11 21 8 47 500 0\n"
    )
    obs = read_target_file(path, frame)
    assert obs.ids["a.png"].tolist() == [3, 4] and "b.png" not in obs.ids  # invisible rows are skipped
    np.testing.assert_allclose(obs.uv["a.png"], [[10.5, 20], [1, 2]])
    assert np.all(np.isfinite(obs.truth_enu["a.png"][0])) and np.all(np.isnan(obs.truth_enu["a.png"][1]))
    np.testing.assert_allclose(obs.truth_enu["a.png"][0, 2], 10.0, atol=0.01)
    path.write_text("a.png 3 ten 20\n")
    with pytest.raises(DataError, match=r"targets.txt:1: .*numbers"):
        read_target_file(path, frame)
    with pytest.raises(DataError, match="missing target file"):
        read_target_file(tmp_path / "nope.txt", frame)


def test_render_device_reaches_the_render_process(tiny_world_root, monkeypatch):
    import uavloc.localization.pipeline as pipeline
    from uavloc.localization.extractor import GreyExtractor

    seen = {}

    def factory(sequence, map_path=None, near_m=1.0, far_m=20000.0, device_index=None):
        seen["device_index"] = device_index
        raise DataError("stop here (test)")

    monkeypatch.setattr(pipeline, "make_process_renderer_factory", factory)
    seq = find_sequences(tiny_world_root)[0]
    with pytest.raises(DataError, match="stop here"):
        pipeline.localize_sequence(GreyExtractor(), seq, render_device=3, plots=False)
    assert seen == {"device_index": 3}
