"""The rules of direction of DESIGN.md: the runtime imports no torch and nothing of the training side,
the wheel holds only ``uavloc``, and our ``datasets`` package never shadows a third-party one outside the repo."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tests.conftest import REPO_ROOT

TRAINING_SIDE = ("torch", "pytorch_lightning", "lightning", "hydra", "models", "train", "datasets", "export")


def _python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, timeout=120)


def test_every_runtime_module_imports_without_the_training_side():
    code = (
        "import importlib, pkgutil, sys, uavloc\n"
        "names = [m.name for m in pkgutil.walk_packages(uavloc.__path__, 'uavloc.') if not m.name.endswith('__main__')]\n"
        "for name in names: importlib.import_module(name)\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {TRAINING_SIDE!r})\n"
        "print(len(names), bad)"
    )
    out = _python(code, REPO_ROOT)
    assert out.returncode == 0, out.stderr
    count, bad = out.stdout.strip().split(" ", 1)
    assert int(count) > 10 and bad == "[]", f"the runtime imported {bad}"


def test_wheel_packages_are_only_uavloc():
    from setuptools import find_packages

    packages = find_packages(where=str(REPO_ROOT), include=["uavloc*"])
    assert packages and all(p == "uavloc" or p.startswith("uavloc.") for p in packages)
    text = (REPO_ROOT / "pyproject.toml").read_text()
    assert 'include = ["uavloc*"]' in text
    dependencies = text.split("dependencies = [", 1)[1].split("]", 1)[0]
    assert "torch" not in dependencies  # the runtime wheel's own dependencies


def test_datasets_resolves_to_ours_only_inside_the_repo(tmp_path):
    inside = _python("import datasets; print(datasets.__file__)", REPO_ROOT)
    assert inside.returncode == 0 and Path(inside.stdout.strip()).parent == REPO_ROOT / "datasets"
    outside = _python(
        "import importlib.util; spec = importlib.util.find_spec('datasets'); print(spec.origin if spec else None)",
        tmp_path,
    )
    assert outside.returncode == 0, outside.stderr
    assert str(REPO_ROOT) not in outside.stdout, f"our datasets leaks outside the repo: {outside.stdout}"
    # The installed runtime itself works from anywhere.
    runtime = _python("import uavloc.model, uavloc.geometry; print('ok')", tmp_path)
    assert runtime.returncode == 0 and runtime.stdout.strip() == "ok", runtime.stderr
