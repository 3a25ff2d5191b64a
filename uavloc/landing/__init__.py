"""Landing pose at run time (LandNet, papers/004): ONNX LandNet -> camera pose -> aircraft pose -> WGS84.

from uavloc.landing import LandingEstimator
est = LandingEstimator("landnet.onnx", "calibration.json")
poses = est.estimate(images)          # list of RGB uint8 HxWx3
"""

from uavloc.landing.calibration import Calibration, read_calibration
from uavloc.landing.estimator import LandingEstimate, LandingEstimator
from uavloc.landing.runway import Runway

__all__ = ["Calibration", "LandingEstimate", "LandingEstimator", "Runway", "read_calibration"]
