"""``uavloc evaluate``'s folder walk (uavloc.localization.report): what it refuses before loading a model."""

from __future__ import annotations

import pytest

from uavloc.errors import DataError, MissingFileError
from uavloc.localization.report import evaluate_folder


def test_a_missing_root_is_named_as_missing_not_as_empty(tmp_path):
    with pytest.raises(MissingFileError, match="--root .*no_such_root: no such folder"):
        evaluate_folder(tmp_path / "model.onnx", tmp_path / "no_such_root", tmp_path / "out")


def test_a_match_that_selects_nothing_is_named(tmp_path):
    root = tmp_path / "flights"
    root.mkdir()
    with pytest.raises(DataError, match="no sequences found .* whose name contains 'iowa'"):
        evaluate_folder(tmp_path / "model.onnx", root, tmp_path / "out", match="iowa")
