"""The package type-checks: mypy with the configuration in pyproject.toml ([tool.mypy]) finds nothing."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_mypy_finds_nothing():
    if importlib.util.find_spec("mypy") is None:
        pytest.skip("mypy is not installed (it comes with the test extra)")
    # No arguments: the files to check are `packages` in [tool.mypy]. The cache goes in the
    # repository's .mypy_cache as for a manual run, so repeat runs are fast.
    p = subprocess.run([sys.executable, "-m", "mypy"], cwd=ROOT, capture_output=True, text=True)
    assert p.returncode == 0, f"mypy exited {p.returncode}:\n{p.stdout}{p.stderr}"
