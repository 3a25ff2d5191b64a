"""uavloc: the runtime for GNSS-free UAV localisation models.

numpy, scipy, OpenCV and onnxruntime only; nothing here imports torch or the training side.
"""

__version__ = "0.1.0"
