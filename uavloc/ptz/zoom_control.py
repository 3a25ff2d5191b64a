"""From a zoom *scale* to the PTZ's own zoom command, with the principal-point drift corrected.

Zoom calibration (papers/001 sections 3.5, 4.2) gives ``f(Z)`` and ``cx(Z), cy(Z)`` as fitted curves
(:func:`uavloc.stereo.zoom.fit_zoom_curve`). The wanted scale ``S = f / f0`` (``f0 = f(Z_min)``) maps
to the command ``Z = f^-1(S f0)``; the principal point moving off the image centre at that zoom
shifts where the optical axis lands, which a pan/tilt offset ``atan((c(Z) - centre) / f(Z))`` undoes
(the paper's "horizontal correction").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavloc.stereo.zoom import ZoomFit

__all__ = ["PTZZoomModel"]


@dataclass(frozen=True)
class PTZZoomModel:
    """Fitted focal length (px) and optional principal point (px) vs zoom command, for a W x H stream."""

    focal: ZoomFit
    width: int
    height: int
    cx: ZoomFit | None = None
    cy: ZoomFit | None = None

    @property
    def f0(self) -> float:
        return float(self.focal(self.focal.z_range[0]))

    @property
    def max_scale(self) -> float:
        return float(self.focal(self.focal.z_range[1])) / self.f0

    def zoom_for_scale(self, scale: float) -> float:
        """The zoom command whose focal length is ``scale * f0`` (clipped to the calibrated range)."""
        return float(self.focal.inverse(np.clip(scale, 1.0, self.max_scale) * self.f0))

    def pointing_correction(self, zoom: float) -> tuple[float, float]:
        """(d_pan, d_tilt) radians to add so the target lands on the image centre at this zoom.

        A principal point right of the centre means the optical axis images right of the centre, so
        the target (on the axis) appears there: pan further right, i.e. a *negative* azimuth change
        in the PTZ base frame (y to the left); likewise tilt up for a principal point below centre.
        """
        f = float(self.focal(zoom))
        dx = 0.0 if self.cx is None else float(self.cx(zoom)) - (self.width - 1) / 2
        dy = 0.0 if self.cy is None else float(self.cy(zoom)) - (self.height - 1) / 2
        return -float(np.arctan2(dx, f)), float(np.arctan2(dy, f))
