"""The package's layers point one way (pyproject.toml's import-linter contract, checked by make lint).

The contract is run here on the package as it is, and on a copy with one upward import added on
purpose (the model importing the command line), which it must refuse by name.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from helpers import REPO

LINT_IMPORTS = Path(sys.executable).with_name("lint-imports")


def _lint(root: Path) -> subprocess.CompletedProcess:
    env = {"PYTHONPATH": str(root), "PATH": "/usr/bin:/bin"}
    return subprocess.run([str(LINT_IMPORTS), "--config", str(root / "pyproject.toml"), "--no-cache"],
                          capture_output=True, text=True, cwd=root, env=env)  # fmt: skip


def _copy(tmp_path: Path) -> Path:
    root = tmp_path / "copy"
    shutil.copytree(REPO / "emulator", root / "emulator", ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(REPO / "pyproject.toml", root / "pyproject.toml")
    return root


def test_the_layers_are_kept(tmp_path):
    result = _lint(_copy(tmp_path))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "1 kept, 0 broken" in result.stdout


def test_an_upward_import_breaks_the_contract(tmp_path):
    root = _copy(tmp_path)
    units = root / "emulator" / "model" / "units.py"
    units.write_text(units.read_text() + "\nfrom emulator.cli import main  # upward, on purpose\n")
    result = _lint(root)
    assert result.returncode != 0
    assert "BROKEN" in result.stdout and "emulator.model.units -> emulator.cli.main" in result.stdout
