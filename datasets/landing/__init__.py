"""Landing sequences for LandNet: the geo-localization layout + aircraft poses.csv and calibration.json."""
