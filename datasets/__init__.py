"""Readers of real on-disk formats, synthetic generators writing those formats, and LightningDataModules.

Training-side package: import it from the repository root only (it is not installed).
"""
