"""uavloc.geometry exports what it documents (the no-torch rule is checked for all of uavloc in tests/test_layout.py)."""

from __future__ import annotations


def test_public_api_is_exported():
    import uavloc.geometry as g

    missing = [name for name in g.__all__ if not hasattr(g, name)]
    assert not missing
