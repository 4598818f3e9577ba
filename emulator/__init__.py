"""Virtual air-brake ECU / valve emulator on CAN."""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from pathlib import Path

__version__ = "0.1.0"


def _numba_cache_dir() -> Path:
    """A cache folder of numba's keyed on the source of every compiled module and of what they import.

    numba checks a cached function against its own file only: a function compiled
    before one of its callees in another file changed stays cached, stale (seen here:
    the frame integrator ran a superseded brake valve). Keying the folder on those
    sources (:func:`emulator.kernel.compiled_sources`) makes any such edit start from a
    clean cache.
    """
    here = Path(__file__).resolve().parent
    key = cache_key(here)
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        inherited = Path(base)
        if re.fullmatch(r"numba-[0-9a-f]{16}", inherited.name):
            # ours, inherited by a child process: its sibling for these sources (the same
            # folder unless a source changed since the parent started)
            return inherited.parent / key
        return inherited / key  # the user's folder
    candidates = (
        here / "__pycache__",
        Path.home() / ".cache" / "air-brake-ecu",
        Path(tempfile.gettempdir()) / f"air-brake-ecu-{os.getuid()}",
    )
    for folder in candidates:
        if _writable(folder / key):
            return folder / key
    return candidates[-1] / key  # numba will say it cannot cache there


def cache_key(root: Path) -> str:
    """``numba-`` and 16 hex digits of the hash of the compiled sources under ``root`` (names and bytes)."""
    from emulator.kernel import compiled_sources

    digest = hashlib.sha256()
    for path in compiled_sources(root):
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    return f"numba-{digest.hexdigest()[:16]}"


def _writable(folder: Path) -> bool:
    """Whether files can be created in ``folder`` (made if missing).

    Tried, not asked: ``os.access`` says yes to root on a read-only mount, such as the
    host's files seen from a virtme-ng guest.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            return True
    except OSError:
        return False


def compiled_model_cached() -> bool:
    """Whether numba's cache folder holds the integrator compiled (its index file is there).

    False on a fresh machine or after an edit of a compiled module: the first run then
    compiles for a minute or two, which the command line says before it starts."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR", _numba_cache_dir()))
    return any(folder.glob("solver_*/rodas.advance-*.nbi"))


def _configure_numba_cache() -> None:
    os.environ["NUMBA_CACHE_DIR"] = str(_numba_cache_dir())
    import sys

    if "numba" in sys.modules:  # imported before us: make it read the variable again
        from numba.core import config

        config.reload_config()


_configure_numba_cache()
