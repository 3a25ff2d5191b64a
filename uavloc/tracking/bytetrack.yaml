# ByteTrack defaults (uavloc.tracking.ByteTrackConfig); Ultralytics bytetrack.yaml thresholds.
kind: bytetrack
track_high_thresh: 0.25
track_low_thresh: 0.1
new_track_thresh: 0.25
track_buffer: 30
match_thresh: 0.8
second_match_thresh: 0.5
unconfirmed_match_thresh: 0.7
fuse_score: true
frame_rate: 30.0
size_floor_px: 4.0
