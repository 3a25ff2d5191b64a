"""Checkpoint writes that are atomic on the checkpoint's own filesystem.

Lightning's default writer stages the file in the system temp folder and then moves it, which is a
copy (not a rename) whenever logs live on another filesystem: a crash mid-copy leaves a truncated
``last.ckpt``. Here the temporary file sits beside the target and ``os.replace`` swaps it in.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import torch
from lightning_fabric.utilities.types import _PATH
from pytorch_lightning.plugins.io import TorchCheckpointIO

from uavloc.io_atomic import atomic_write


class AtomicCheckpointIO(TorchCheckpointIO):
    """``TorchCheckpointIO`` whose ``save_checkpoint`` is temp-file-plus-rename in the same folder."""

    def save_checkpoint(
        self, checkpoint: dict[str, Any], path: _PATH, storage_options: Any | None = None
    ) -> None:
        if storage_options is not None:
            raise TypeError(f"{type(self).__name__} takes no storage_options, got {storage_options!r}")
        path = Path(os.fspath(path))
        with atomic_write(path, "wb") as handle:
            torch.save(checkpoint, handle)
