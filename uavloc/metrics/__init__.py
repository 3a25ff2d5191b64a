"""Evaluation metrics shared by training-time evaluation, benchmarks and the runtime."""
