"""numba, when installed and not disabled with ``UAVLOC_NO_NUMBA=1``: the project's kernels
(``localization.kernels``, ``segments.preprocess_kernels``) compile with it, else their numpy
paths run."""

from __future__ import annotations

import os

try:
    if os.environ.get("UAVLOC_NO_NUMBA"):
        raise ImportError("disabled by UAVLOC_NO_NUMBA")
    import numba

    HAVE_NUMBA = True
except ImportError:  # pragma: no cover - depends on the install
    numba = None
    HAVE_NUMBA = False

__all__ = ["HAVE_NUMBA", "numba"]
