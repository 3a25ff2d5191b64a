"""One LightningModule per model family, all built on ``BaseTask``."""

from train.tasks.base import BaseTask

__all__ = ["BaseTask"]
