"""Instance segmentation in the runtime: RGB-D sequence I/O, the ONNX Mask R-CNN, `uavloc segment`."""
