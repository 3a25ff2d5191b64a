"""Synthetic data generators: `python -m datasets.synth <kind> ...`."""
