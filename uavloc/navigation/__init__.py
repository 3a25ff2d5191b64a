"""Segment-based navigation in a prior map (papers/002 Sec. 3.7-3.11): error-state EKF fusing the
200 Hz IMU with 30 Hz visual updates, global/local segment maps, descriptor matching and PnP."""
