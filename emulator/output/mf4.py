"""ASAM MDF4 logs through python-can, whose MF4 reader and writer need asammdf: imported when used.

python-can imports asammdf (about 0.7 s here, half of ``emulator``'s start-up) whenever ``can``
is imported, only to have its MF4 classes ready. The command line hides asammdf from that import
(:func:`defer`, before anything imports python-can), and whatever opens an ``.mf4`` log calls
:func:`enable` first, which imports asammdf and has python-can's MF4 module read it again. Python's
own rule does the hiding: a name mapped to None in ``sys.modules`` raises ImportError on import,
which python-can takes as "asammdf is not installed".
"""

from __future__ import annotations

import importlib
import importlib.util
import sys

_hidden = False


def defer() -> None:
    """Hide asammdf from the imports to come, if neither python-can nor asammdf is imported yet."""
    global _hidden
    if "can" not in sys.modules and "asammdf" not in sys.modules:
        sys.modules["asammdf"] = None  # type: ignore[assignment]
        _hidden = True


def undefer() -> None:
    """Stop hiding asammdf (python-can's MF4 module stays as it was imported until :func:`enable`)."""
    global _hidden
    if _hidden and sys.modules.get("asammdf", 0) is None:
        del sys.modules["asammdf"]
    _hidden = False


def enable() -> bool:
    """Make python-can's MF4 reader and writer work; False if asammdf is not installed."""
    undefer()
    if importlib.util.find_spec("asammdf") is None:
        return False
    module = sys.modules.get("can.io.mf4")
    if module is not None and getattr(module, "asammdf", None) is None:
        importlib.reload(module)  # its classes, held elsewhere too, read the module's names again
    return True
