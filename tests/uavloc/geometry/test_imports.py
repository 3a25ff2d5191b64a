"""uavloc.geometry is runtime code: importing it must not pull in torch (DESIGN.md, rules of direction)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]


def test_geometry_imports_without_torch():
    code = "import sys, uavloc.geometry; bad = [m for m in ('torch', 'models', 'train') if m in sys.modules]; print(bad)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]", f"importing uavloc.geometry loaded {out.stdout.strip()}"


def test_public_api_is_exported():
    import uavloc.geometry as g

    missing = [name for name in g.__all__ if not hasattr(g, name)]
    assert not missing
