"""Compatibility alias: the sequence reader lives in the runtime, ``uavloc.sequence.reader``."""

from uavloc.sequence.reader import Sequence, TargetRecord, find_sequences, read_intrinsics, read_poses

__all__ = ["Sequence", "TargetRecord", "find_sequences", "read_intrinsics", "read_poses"]
