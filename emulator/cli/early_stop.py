"""SIGTERM during start-up: remembered from the first moment the command runs, never fatal there.

``emulator run`` stopped while it still imports, compiles or claims its
address exits as it would later: status 0, its summary, a complete log. The
handler is installed when the ``emulator.cli`` package is imported (the
command's first step); commands that do not handle SIGTERM themselves get the
default action back, and act on a signal that came meanwhile.
"""

from __future__ import annotations

import os
import signal

_received: list[int] = []


def _remember(signum: int, _frame: object) -> None:
    _received.append(signum)


def install() -> None:
    signal.signal(signal.SIGTERM, _remember)


def received() -> bool:
    """Has a SIGTERM come since :func:`install`?"""
    return bool(_received)


def release() -> None:
    """The default action of SIGTERM again (and now, if one came meanwhile)."""
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if _received:
        os.kill(os.getpid(), signal.SIGTERM)
