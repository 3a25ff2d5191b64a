"""Input validation shared by the geometry modules: one-line ValueErrors that name the argument."""

from __future__ import annotations

import numpy as np


def as_float_array(x: object, name: str, last: tuple[int, ...] = (), min_ndim: int = 0) -> np.ndarray:
    """Return ``x`` as a float64 array whose trailing dims equal ``last``, or raise a one-line ValueError.

    ``min_ndim`` counts the dims before ``last`` (e.g. 1 for a list of points).
    """
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a numeric array, got {type(x).__name__}: {exc}") from None
    k = len(last)
    if arr.ndim < k + min_ndim or (k and tuple(arr.shape[arr.ndim - k :]) != tuple(last)):
        want = "(" + ", ".join(["..."] + [str(d) for d in last]) + ")" if k else "an array"
        raise ValueError(
            f"{name} must have shape {want}, got {arr.shape}; put the {'x'.join(map(str, last)) or 'scalar'} "
            "components on the last axis"
        )
    return arr


def check_finite(arr: np.ndarray, name: str) -> np.ndarray:
    """Raise a one-line ValueError if ``arr`` holds NaN or inf."""
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got NaN or inf; clean or mask the input first")
    return arr
