"""One headless EGL renderer for the whole test session (Mesa llvmpipe on CPU machines)."""

from __future__ import annotations

import pytest

from uavloc.render import Renderer


@pytest.fixture(scope="session")
def renderer():
    with Renderer(64, 48) as r:
        yield r
