"""Where numba's cache goes: one folder per state of the compiled sources, never nested."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import emulator
from emulator import kernel


def test_a_child_process_uses_the_folder_it_inherits_or_its_sibling(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    own = kernel._numba_cache_dir()
    assert re.fullmatch(r"numba-[0-9a-f]{16}", own.name)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(own))  # inherited, sources unchanged: the same folder
    assert kernel._numba_cache_dir() == own
    stale = own.parent / "numba-0123456789abcdef"  # inherited from a parent that saw other sources
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(stale))
    assert kernel._numba_cache_dir() == own


def test_a_users_folder_gets_the_keyed_folder_inside(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    folder = kernel._numba_cache_dir()
    assert folder.parent == tmp_path / "mine" and re.fullmatch(r"numba-[0-9a-f]{16}", folder.name)


PROBE = """
from emulator.bus.sensors import positive_part
from emulator.kernel import kernel


@kernel
def probe(v: float) -> float:
    return positive_part(v)
"""


def _probe(package_root, cache) -> tuple[str, float]:
    """In a fresh interpreter on the copy at ``package_root``: the cache folder and probe(-1.0)."""
    code = (
        "from emulator import kernel; from emulator.testers.probe import probe; "
        "print(kernel._numba_cache_dir()); print(probe(-1.0))"
    )
    env = {**os.environ, "PYTHONPATH": str(package_root), "NUMBA_CACHE_DIR": str(cache)}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True, cwd=package_root
    ).stdout.split()
    return out[0], float(out[1])


def test_an_edit_of_a_callee_in_another_file_recompiles_its_cached_caller(tmp_path):
    """numba checks a cached function against its own file only: a caller cached before its callee in
    another file changed would run the old callee. The key covers the callee's file, so it changes."""
    root = tmp_path / "copy"
    shutil.copytree(
        Path(emulator.__file__).parent, root / "emulator", ignore=shutil.ignore_patterns("__pycache__")
    )
    (root / "emulator" / "testers" / "probe.py").write_text(PROBE)
    cache = tmp_path / "cache"
    folder_before, before = _probe(root, cache)
    assert before == 0.0
    assert any(Path(folder_before).rglob("probe.probe-*.nbi"))  # the caller really was cached
    sensors = root / "emulator" / "bus" / "sensors.py"
    source = sensors.read_text()
    old = "return v if v > 0.0 else 0.0"
    assert old in source
    sensors.write_text(source.replace(old, "return v if v > 0.0 else -5.0"))
    folder_after, after = _probe(root, cache)
    assert folder_after != folder_before
    assert after == -5.0
