"""Small-target detection at run time (numpy + onnxruntime, no torch).

Public API (consumed by ``uavloc.tracking``):

- :class:`Detections` boxes_xyxy float32 [N,4] pixels, scores float32 [N], classes int64 [N]
- :class:`Detector` ``Detector(onnx_path).detect(image_rgb) -> Detections`` (+ ``detect_batch``, tiling)
- :class:`TileConfig` sliced inference settings
- :func:`nms`, :func:`batched_nms`, :func:`box_iou` numpy NMS
- :class:`MotWriter`, :func:`write_mot`, :func:`read_mot` MOT CSV I/O
"""

from uavloc.detect.detector import Detector, decode
from uavloc.detect.mot import MotTable, MotWriter, read_mot, write_mot
from uavloc.detect.nms import batched_nms, box_iou, nms
from uavloc.detect.tiling import TileConfig, tile_origins
from uavloc.detect.types import Detections

__all__ = [
    "Detections",
    "Detector",
    "MotTable",
    "MotWriter",
    "TileConfig",
    "batched_nms",
    "box_iou",
    "decode",
    "nms",
    "read_mot",
    "tile_origins",
    "write_mot",
]
