"""Geo-localization sequences on disk (PiLoT/UAVD4L pose format + manifest): read, validate, convert poses.

The runtime reads flights with it; the training side (``datasets.geoloc``) writes and serves them.
"""

from uavloc.sequence.manifest import make_manifest, read_manifest, validate_manifest
from uavloc.sequence.poses import T_cw_to_pilot_pose, pilot_pose_to_T_cw
from uavloc.sequence.reader import Sequence, TargetRecord, find_sequences

__all__ = [
    "Sequence",
    "TargetRecord",
    "find_sequences",
    "make_manifest",
    "read_manifest",
    "validate_manifest",
    "T_cw_to_pilot_pose",
    "pilot_pose_to_T_cw",
]
