"""PTZ control (papers/001 section 3.7): azimuth/elevation/distance to a triangulated target, the zoom
scale from the fixed cameras' boxes with the undershoot factor, and a PTZ camera simulator (command
latency, slew rate, zoom limits) that measures the success rate (target fully inside the PTZ frame).
"""

from .commands import PTZCommand, PTZMount, azimuth_elevation_distance, command_for_target, zoom_scale
from .simulator import PTZCameraSim, PTZLimits, success_rate
from .zoom_control import PTZZoomModel

__all__ = [
    "PTZCameraSim", "PTZCommand", "PTZLimits", "PTZMount", "PTZZoomModel", "azimuth_elevation_distance", "command_for_target",
    "success_rate", "zoom_scale",
]  # fmt: skip
