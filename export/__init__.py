"""ONNX export of every model family, with a parity check in onnxruntime; ``python -m export``."""

from export.onnx_export import ExportParityError, check_parity, export_onnx

__all__ = ["ExportParityError", "check_parity", "export_onnx"]
