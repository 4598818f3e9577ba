"""How the package's functions are compiled: one decorator, so that every one gets the same options.

This module is the bottom layer of the package: it imports nothing of ``emulator``, so that the
model, the solver, the sensors and the testers can all compile through it.

The options are numba's: cached on disk, and numpy's error model. numba's default model checks
every float division for a zero divisor, to raise ZeroDivisionError from compiled code; in the frame
loop those checks never fire (the parameters are validated positive; a non-finite step is refused
by the step control like any failed one) and cost about a tenth of a wet ABS stop
(docs/solver.md).

The cache: numba checks a cached function against its own file only, so a function compiled
before one of its callees in another file changed (or a module-level array it froze in as a
constant) stays cached, stale. Importing this module therefore keys numba's cache folder
(``NUMBA_CACHE_DIR``, inherited by the package's child processes) on :func:`compiled_sources`:
every module that compiles through :func:`kernel`, found by reading the package's sources, and
every module of the package those import, transitively. An edit of any of them starts from a clean
cache; an edit elsewhere (the command line, the scenarios) keeps it. :data:`COMPILED_MODULES`
records, as they are decorated, the modules that really compiled through here, so that a test can
check that the key covers each of them.
"""

from __future__ import annotations

import hashlib
import os
import re
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: numba's options for every compiled function of the package.
OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy"}

#: The modules whose functions were compiled through :func:`kernel` in this process (module names).
COMPILED_MODULES: set[str] = set()

#: The package's root folder (this file's).
PACKAGE = Path(__file__).resolve().parent

#: A source line that compiles through this module: the decorator, bare or called, or numba itself.
_COMPILES = re.compile(r"^\s*@kernel\b|^\s*from numba import .*\bnjit\b|\bnumba\.njit\b", re.MULTILINE)

#: An import of the package: ``from emulator.a.b import x, y`` or ``import emulator.a.b``.
_IMPORT = re.compile(
    r"^\s*(?:from\s+(emulator(?:\.\w+)*)\s+import\s+(\([^)]*\)|[^\n#]+)|import\s+(emulator(?:\.\w+)*))",
    re.MULTILINE,
)


def kernel(fn: Callable[..., Any] | None = None, **extra: Any) -> Any:
    """``@kernel``, or ``@kernel(inline="always")`` with further numba options: njit with OPTIONS."""
    from numba import njit  # here, not at the top: importing this module must not import numba

    decorate = njit(**(OPTIONS | extra))

    def record(f: Callable[..., Any]) -> Any:
        COMPILED_MODULES.add(f.__module__)
        return decorate(f)

    return record if fn is None else record(fn)


def _module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def compiled_sources(root: Path = PACKAGE) -> list[Path]:
    """The sources numba's cache depends on: the modules under ``root`` that compile, and every module
    under ``root`` that they import, transitively (with the packages those sit in), sorted.

    Read as text, not imported: the key must be known before the first function is compiled."""
    texts = {path: path.read_text(encoding="utf-8") for path in sorted(root.rglob("*.py"))}
    by_name = {_module_name(path, root): path for path in texts}
    pending = [path for path, text in texts.items() if _COMPILES.search(text) and path.name != "kernel.py"]
    found: set[Path] = {root / "kernel.py"} if (root / "kernel.py").exists() else set()
    while pending:
        path = pending.pop()
        if path in found:
            continue
        found.add(path)
        for match in _IMPORT.finditer(texts[path]):
            base = match.group(1) or match.group(3)
            names = [base, *(f"{base}.{n}" for n in re.findall(r"\w+", match.group(2) or ""))]
            for name in names:
                parts = name.split(".")
                for i in range(1, len(parts) + 1):  # the module and the packages it sits in
                    module = by_name.get(".".join(parts[:i]))
                    if module is not None and module not in found:
                        pending.append(module)
    return sorted(found)


def _numba_cache_dir() -> Path:
    """A cache folder of numba's keyed on the source of every compiled module and of what they import.

    numba checks a cached function against its own file only: a function compiled
    before one of its callees in another file changed stays cached, stale (seen here:
    the frame integrator ran a superseded brake valve). Keying the folder on those
    sources (:func:`compiled_sources`) makes any such edit start from a
    clean cache.
    """
    key = cache_key(PACKAGE)
    base = os.environ.get("NUMBA_CACHE_DIR")
    if base:
        inherited = Path(base)
        if re.fullmatch(r"numba-[0-9a-f]{16}", inherited.name):
            # ours, inherited by a child process: its sibling for these sources (the same
            # folder unless a source changed since the parent started)
            return inherited.parent / key
        return inherited / key  # the user's folder
    candidates = (
        PACKAGE / "__pycache__",
        Path.home() / ".cache" / "air-brake-ecu",
        Path(tempfile.gettempdir()) / f"air-brake-ecu-{os.getuid()}",
    )
    for folder in candidates:
        if _writable(folder / key):
            return folder / key
    return candidates[-1] / key  # numba will say it cannot cache there


def cache_key(root: Path) -> str:
    """``numba-`` and 16 hex digits of the hash of the compiled sources under ``root`` (names and bytes)."""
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


def cache_folder() -> Path:
    """numba's cache folder of this process (``NUMBA_CACHE_DIR``, as this module set or found it)."""
    return Path(os.environ["NUMBA_CACHE_DIR"])


def compiled_model_cached() -> bool:
    """Whether numba's cache folder holds the integrator compiled (its index file is there).

    False on a fresh machine or after an edit of a compiled module: the first run then
    compiles for a minute or two, which the command line says before it starts."""
    folder = Path(os.environ.get("NUMBA_CACHE_DIR", _numba_cache_dir()))
    return any(folder.glob("solver_*/rodas.advance-*.nbi"))


def _configure_numba_cache() -> None:
    os.environ["NUMBA_CACHE_DIR"] = str(_numba_cache_dir())
    if "numba" in sys.modules:  # imported before us: make it read the variable again
        from numba.core import config

        config.reload_config()


_configure_numba_cache()
