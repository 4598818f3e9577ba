"""Where numba's cache goes: one folder per state of the compiled sources, never nested."""

from __future__ import annotations

import re

import emulator


def test_a_child_process_uses_the_folder_it_inherits_or_its_sibling(monkeypatch, tmp_path):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path))
    own = emulator._numba_cache_dir()
    assert re.fullmatch(r"numba-[0-9a-f]{16}", own.name)
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(own))  # inherited, sources unchanged: the same folder
    assert emulator._numba_cache_dir() == own
    stale = own.parent / "numba-0123456789abcdef"  # inherited from a parent that saw other sources
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(stale))
    assert emulator._numba_cache_dir() == own


def test_a_users_folder_gets_the_keyed_folder_inside(monkeypatch, tmp_path):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "mine"))
    folder = emulator._numba_cache_dir()
    assert folder.parent == tmp_path / "mine" and re.fullmatch(r"numba-[0-9a-f]{16}", folder.name)
