"""SegMap data: augmentations, the synthetic segment generator, depth-image segments."""
