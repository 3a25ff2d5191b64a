"""Frame reading for the runtime CLIs (uavloc.detect.video): image folders, videos, and what is refused."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from uavloc.detect.video import iter_frames
from uavloc.errors import DataError, MissingFileError


def _write_images(folder, n: int) -> list[np.ndarray]:
    folder.mkdir()
    rng = np.random.default_rng(0)
    frames = [rng.integers(0, 255, (24, 32, 3), dtype=np.uint8) for _ in range(n)]
    for i, frame in enumerate(frames):
        cv2.imwrite(str(folder / f"frame_{i:03d}.png"), cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    return frames


def test_an_image_folder_is_read_in_name_order_as_rgb(tmp_path):
    frames = _write_images(tmp_path / "images", 3)
    got = list(iter_frames([tmp_path / "images"]))
    assert [n for n, _, _ in got] == [1, 2, 3]
    assert [name for _, name, _ in got] == ["frame_000.png", "frame_001.png", "frame_002.png"]
    for (_, _, image), want in zip(got, frames):
        np.testing.assert_array_equal(image, want)  # PNG is lossless: RGB, not OpenCV's BGR
    assert len(list(iter_frames([tmp_path / "images"], max_frames=2))) == 2


def test_a_missing_folder_is_not_called_a_video(tmp_path):
    with pytest.raises(MissingFileError, match="no such file or folder; pass a video file, an image folder"):
        next(iter_frames([tmp_path / "no_such_folder"]))
    with pytest.raises(MissingFileError, match="no such video file"):
        next(iter_frames([tmp_path / "flight.mp4"]))
    with pytest.raises(DataError, match="no such image"):
        next(iter_frames([tmp_path / "frame.png"]))
